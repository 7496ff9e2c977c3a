/*
 * vsa_table.h -- the lookup table: binary format constants and the zero-copy
 * reader/validator.
 *
 * Spec: shared/spec/SYSTEM.md "Lookup table"; byte-by-byte layout in
 * executor/TABLE_FORMAT.md (the constants below are the normative offsets).
 *
 * A table holds the six actuator channels phi1..phi6 (phi1..3 primary joint
 * angles, phi4..6 VSA actuator positions, all in rad) as a periodic C1 cubic
 * Hermite interpolant over the phase u in [0,1): n knots at phases u_i (Q0.32
 * fixed point, u_0 = 0, strictly increasing), each with a quantised position
 * and a quantised slope dphi/du per channel. The segment after the last knot
 * closes the cycle onto knot 0 shifted by 2*pi*k (k = the channel's winding,
 * whole turns per cycle), so the command stays continuous from cycle to cycle.
 *
 * The reader never copies or allocates: vsa_table keeps a pointer into the
 * caller's buffer, which must stay alive and unchanged while the table is used.
 * All multi-byte fields are little-endian and read bytewise, so the buffer needs
 * no alignment and the code is endian-independent.
 *
 * Thread safety: vsa_table_open() writes only *table and *diag; a validated
 * vsa_table is read-only and may be shared between threads.
 */
#ifndef VSA_TABLE_H
#define VSA_TABLE_H

#include <stddef.h>
#include <stdint.h>

#include "vsa_config.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- Format constants (version 1) ------------------------------------- */
#define VSA_TABLE_MAGIC "VSATABLE"          /* 8 bytes, no terminator in the file */
#define VSA_TABLE_VERSION 1u
#define VSA_TABLE_FILE_HEADER_SIZE 64u      /* fixed part */
#define VSA_TABLE_CHANNEL_DESC_SIZE 64u     /* one per channel */
#define VSA_TABLE_HEADER_SIZE (VSA_TABLE_FILE_HEADER_SIZE + VSA_NUM_CHANNELS * VSA_TABLE_CHANNEL_DESC_SIZE) /* 448 */
#define VSA_TABLE_KNOT_RECORD_SIZE (8u * VSA_NUM_CHANNELS) /* int32 pos[6], int32 slope[6] = 48 */
#define VSA_TABLE_BYTES_PER_KNOT (4u + VSA_TABLE_KNOT_RECORD_SIZE) /* phase + record = 52 */
#define VSA_TABLE_CRC_SIZE 4u
/* File size for n knots. */
#define VSA_TABLE_FILE_SIZE(n) (VSA_TABLE_HEADER_SIZE + VSA_TABLE_BYTES_PER_KNOT * (uint32_t)(n) + VSA_TABLE_CRC_SIZE)
#define VSA_TABLE_MAX_FILE_SIZE VSA_TABLE_FILE_SIZE(VSA_MAX_KNOTS)

/* Fixed header offsets. */
#define VSA_TOFF_MAGIC 0u
#define VSA_TOFF_VERSION 8u         /* u16 */
#define VSA_TOFF_HEADER_SIZE 10u    /* u16 */
#define VSA_TOFF_CHANNEL_COUNT 12u  /* u16 */
#define VSA_TOFF_INTERP 14u         /* u16 */
#define VSA_TOFF_KNOT_COUNT 16u     /* u32 */
#define VSA_TOFF_FILE_SIZE 20u      /* u32 */
#define VSA_TOFF_FLAGS 24u          /* u32, must be 0 */
#define VSA_TOFF_RESERVED 28u       /* u32, must be 0 */
#define VSA_TOFF_TASK_HASH 32u      /* u64 */
#define VSA_TOFF_COST 40u           /* f64 */
#define VSA_TOFF_TOLERANCE 48u      /* f64, rad */
#define VSA_TOFF_MAX_ERROR 56u      /* f64, rad */
/* Channel descriptor c starts at VSA_TABLE_FILE_HEADER_SIZE + 64 c. */
#define VSA_COFF_NAME 0u            /* char[8], "phi1".."phi6", NUL padded */
#define VSA_COFF_KIND 8u            /* u8, vsa_channel_kind */
#define VSA_COFF_UNIT 9u            /* u8, vsa_unit */
#define VSA_COFF_JOINT 10u          /* u8, 1..3 */
#define VSA_COFF_RESERVED 11u       /* u8, must be 0 */
#define VSA_COFF_WINDING 12u        /* i32, whole turns per cycle */
#define VSA_COFF_POS_SCALE 16u      /* f64, rad per LSB of a knot position */
#define VSA_COFF_SLOPE_SCALE 24u    /* f64, rad per unit phase per LSB of a knot slope */
#define VSA_COFF_POS_MIN 32u        /* f64, rad */
#define VSA_COFF_POS_MAX 40u        /* f64, rad */
#define VSA_COFF_MAX_SLOPE 48u      /* f64, max |dphi/du| of the interpolant, rad per unit phase */
#define VSA_COFF_MAX_ERROR 56u      /* f64, achieved max error against the path, rad */

typedef enum {
    VSA_INTERP_HERMITE_C1_PERIODIC = 1 /* cubic Hermite, C1, periodic with winding */
} vsa_interp_kind;

typedef enum {
    VSA_CHANNEL_PRIMARY_ANGLE = 1, /* phi1..3: primary joint angle */
    VSA_CHANNEL_VSA_POSITION = 2   /* phi4..6: VSA actuator position, phi_c = ln(qc/c0)/xi */
} vsa_channel_kind;

typedef enum { VSA_UNIT_RAD = 1 } vsa_unit;

/* Every way a table can be refused; vsa_table_strerror() gives the message. */
typedef enum {
    VSA_TABLE_OK = 0,
    VSA_TABLE_ERR_NULL,          /* table or buffer pointer is NULL */
    VSA_TABLE_ERR_TRUNCATED,     /* buffer shorter than the header or than file_size */
    VSA_TABLE_ERR_MAGIC,         /* first 8 bytes are not "VSATABLE" */
    VSA_TABLE_ERR_VERSION,       /* format version not supported */
    VSA_TABLE_ERR_HEADER_SIZE,   /* header_size differs from 448 */
    VSA_TABLE_ERR_CHANNEL_COUNT, /* channel_count differs from 6 */
    VSA_TABLE_ERR_INTERP_KIND,   /* unknown interpolation kind */
    VSA_TABLE_ERR_KNOT_COUNT,    /* knot_count outside [VSA_MIN_KNOTS, VSA_MAX_KNOTS] */
    VSA_TABLE_ERR_FILE_SIZE,     /* file_size field disagrees with knot_count */
    VSA_TABLE_ERR_TRAILING,      /* buffer longer than file_size */
    VSA_TABLE_ERR_CRC,           /* CRC-32 over the file does not match */
    VSA_TABLE_ERR_RESERVED,      /* a reserved field or flag is not zero */
    VSA_TABLE_ERR_HEADER_VALUE,  /* cost, tolerance or max_error NaN, infinite or out of range */
    VSA_TABLE_ERR_CHANNEL_META,  /* channel name, kind, unit or joint not as specified */
    VSA_TABLE_ERR_WINDING,       /* |winding| > VSA_MAX_WINDING */
    VSA_TABLE_ERR_SCALE,         /* a quantisation scale NaN, <= 0 or too coarse */
    VSA_TABLE_ERR_LIMITS,        /* position limits NaN, absurd, or min >= max */
    VSA_TABLE_ERR_SPEED,         /* max |dphi/du| NaN, negative or absurd; or channel max_error bad */
    VSA_TABLE_ERR_KNOT_PHASE,    /* u_0 != 0 or phases not strictly increasing */
    VSA_TABLE_ERR_KNOT_POSITION, /* a knot position outside the channel's limits */
    VSA_TABLE_ERR_KNOT_SLOPE,    /* a knot slope beyond the channel's max |dphi/du| */
    VSA_TABLE_STATUS_COUNT
} vsa_table_status;

/* Where validation failed, for messages that name the field.
 * offset: byte offset of the offending field (or of the first missing byte for
 * TRUNCATED); channel, knot: index or -1 when not applicable. */
typedef struct {
    vsa_table_status status;
    uint32_t offset;
    int32_t channel;
    int32_t knot;
} vsa_table_diag;

/* Decoded per-channel metadata. */
typedef struct {
    char name[9];          /* NUL-terminated copy of the name field */
    uint8_t kind;          /* vsa_channel_kind */
    uint8_t unit;          /* vsa_unit */
    uint8_t joint;         /* 1..VSA_NUM_JOINTS */
    int32_t winding;       /* k: phi(u+1) = phi(u) + 2*pi*k */
    double pos_scale;      /* rad per LSB (the position resolution) */
    double slope_scale;    /* rad per unit phase per LSB */
    double pos_min, pos_max;
    double max_abs_slope;  /* max |dphi/du| over the cycle, rad per unit phase */
    double max_error;      /* achieved max error against the path, rad */
} vsa_channel_info;

/* A validated table: decoded header plus pointers into the caller's buffer.
 * Treat as read-only; fill only with vsa_table_open(). */
typedef struct {
    const uint8_t *buf;    /* the caller's buffer (not owned) */
    uint32_t size;         /* file size in bytes */
    uint32_t knot_count;
    uint16_t version;
    uint16_t interp;
    uint64_t task_hash;
    double cost;
    double tolerance;
    double max_error;
    uint32_t crc;
    vsa_channel_info ch[VSA_NUM_CHANNELS];
    const uint8_t *phases; /* knot_count little-endian u32, Q0.32 */
    const uint8_t *knots;  /* knot_count records of VSA_TABLE_KNOT_RECORD_SIZE bytes */
    /* index[c]: the segment holding phase c * 2^(32 - VSA_INDEX_BITS) */
    uint16_t index[(1u << VSA_INDEX_BITS) + 1u];
} vsa_table;

/* Validate `len` bytes at `buf` as a table and, on success, fill *table.
 *
 * Checks, in this order (the first failure is returned): buffer length against
 * each field before reading it (TRUNCATED), magic, version, header_size,
 * channel_count, interp kind, knot_count against the compile-time maxima,
 * file_size against knot_count, the buffer length against file_size (TRUNCATED
 * or TRAILING), the CRC-32 of the whole file, reserved fields, header values,
 * every channel descriptor, and every knot (phase order, positions within
 * limits, slopes within max |dphi/du|). All floating-point fields must be
 * finite. Because the structural fields are checked before the CRC, a corrupt
 * length field gives a specific code rather than a misplaced CRC read; any
 * other single-bit corruption gives VSA_TABLE_ERR_CRC.
 *
 * Requires: table != NULL; buf != NULL (unless the NULL is to be reported).
 * diag may be NULL. The buffer must outlive every use of *table.
 * Returns VSA_TABLE_OK, or the specific error; on error *table is zeroed, so a
 * refused table cannot be evaluated by accident.
 * Complexity: linear in len (CRC, knot checks, building the cell index); no
 * allocation; never reads outside [buf, buf+len). */
vsa_table_status vsa_table_open(vsa_table *table, const void *buf, size_t len, vsa_table_diag *diag);

/* A static English message for a status ("table truncated", ...). Never NULL;
 * out-of-range values give "unknown table status". Constant time. */
const char *vsa_table_strerror(vsa_table_status status);

/* Short identifier for a status ("ERR_CRC"), for logs and tests. Never NULL. */
const char *vsa_table_status_name(vsa_table_status status);

/* Knot i's phase as Q0.32 (u = phase / 2^32). Requires a validated table and
 * i < knot_count (else returns 0). Constant time. */
uint32_t vsa_table_knot_phase(const vsa_table *table, uint32_t i);

/* Knot i's stored position (rad) and slope dphi/du (rad per unit phase) on
 * channel c, dequantised. Requires a validated table, i < knot_count and
 * c < VSA_NUM_CHANNELS (else both outputs are 0). Outputs may be NULL.
 * Constant time. */
void vsa_table_knot(const vsa_table *table, uint32_t i, uint32_t c, double *pos, double *slope);

/* Little-endian field helpers shared with the writer and the tools. */
static inline uint16_t vsa_le16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static inline uint32_t vsa_le32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static inline uint64_t vsa_le64(const uint8_t *p)
{
    return (uint64_t)vsa_le32(p) | ((uint64_t)vsa_le32(p + 4) << 32);
}
/* Two's-complement reinterpretation, defined for every bit pattern. */
static inline int32_t vsa_le32s(const uint8_t *p)
{
    /* u - 2^32 * sign bit is within int32 range, so the conversion is defined */
    const uint32_t u = vsa_le32(p);
    return (int32_t)((int64_t)u - (int64_t)((uint64_t)(u >> 31) << 32));
}
double vsa_le_f64(const uint8_t *p); /* IEEE-754 binary64, little-endian */
void vsa_put_le16(uint8_t *p, uint16_t v);
void vsa_put_le32(uint8_t *p, uint32_t v);
void vsa_put_le64(uint8_t *p, uint64_t v);
void vsa_put_le_f64(uint8_t *p, double v);

#ifdef __cplusplus
}
#endif
#endif /* VSA_TABLE_H */
