/*
 * vsa_table.h -- the lookup table: binary format constants, the zero-copy
 * reader/validator, and the decoding rule of the knot values.
 *
 * Spec: shared/spec/SYSTEM.md "Lookup table"; byte-by-byte layout in
 * executor/TABLE_FORMAT.md (format version 2; the constants below are the
 * normative offsets).
 *
 * A table holds the six actuator channels phi1..phi6 (phi1..3 primary joint
 * angles, phi4..6 VSA actuator positions) as a periodic C1 cubic Hermite
 * interpolant over the phase u in [0,1): n knots at phases u_i (Q0.16, u_0 = 0,
 * strictly increasing), each with a position P_i and a slope M_i = dphi/du per
 * channel. Positions are int32 counts of 2^-20 turn (executor/core/vsa_units.h,
 * the unit of the bus), slopes counts per unit phase. The segment after the
 * last knot closes the cycle onto knot 0 shifted by k turns (k = the channel's
 * winding), so the command stays continuous from cycle to cycle.
 *
 * The values are stored as compactly as the tolerance allows (TABLE_FORMAT.md,
 * "Knot values"): a slope is an int16 s with M = k 2^20 + s 2^e (e per
 * channel); a position is the int16 residual r_i of the trapezoid prediction
 *     P_{i+1} = P_i + round(h_i (M_i + M_{i+1}) / 2) + r_i
 * from the previous knot, with absolute positions (checkpoints) every
 * VSA_TABLE_CHECKPOINT_KNOTS knots, so any knot decodes in a bounded number of
 * steps. Integer arithmetic only: every reader decodes the same P_i exactly.
 *
 * The reader never copies or allocates: vsa_table keeps pointers into the
 * caller's buffer, which must stay alive and unchanged while the table is used.
 * All multi-byte fields are little-endian and read bytewise, so the buffer needs
 * no alignment and the code is endian-independent. No double arithmetic unless
 * VSA_DOUBLE_VIEW (vsa_config.h) asks for the double view of the limits.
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

/* ---- Format constants (version 2) ------------------------------------- */
#define VSA_TABLE_MAGIC "VSATABLE"          /* 8 bytes, no terminator in the file */
#define VSA_TABLE_VERSION 2u
#define VSA_TABLE_FILE_HEADER_SIZE 48u      /* fixed part */
#define VSA_TABLE_CHANNEL_DESC_SIZE 24u     /* one per channel */
#define VSA_TABLE_HEADER_SIZE (VSA_TABLE_FILE_HEADER_SIZE + VSA_NUM_CHANNELS * VSA_TABLE_CHANNEL_DESC_SIZE) /* 192 */
#define VSA_TABLE_PHASE_SIZE 2u             /* u16 Q0.16 per knot */
#define VSA_TABLE_CHECKPOINT_KNOTS 32u      /* an absolute position record every 32 knots */
#define VSA_TABLE_CHECKPOINT_SIZE (4u * VSA_NUM_CHANNELS) /* int32 P[6] = 24 */
#define VSA_TABLE_KNOT_RECORD_SIZE (4u * VSA_NUM_CHANNELS) /* int16 slope[6], int16 residual[6] = 24 */
#define VSA_TABLE_CRC_SIZE 4u
/* Number of checkpoints for n knots: knots 0, 32, 64, ... */
#define VSA_TABLE_CHECKPOINTS(n) (((uint32_t)(n) + VSA_TABLE_CHECKPOINT_KNOTS - 1u) / VSA_TABLE_CHECKPOINT_KNOTS)
/* Section offsets and the file size for n knots. */
#define VSA_TABLE_PHASES_OFFSET VSA_TABLE_HEADER_SIZE
#define VSA_TABLE_CHECKPOINTS_OFFSET(n) (VSA_TABLE_HEADER_SIZE + VSA_TABLE_PHASE_SIZE * (uint32_t)(n))
#define VSA_TABLE_KNOTS_OFFSET(n) \
    (VSA_TABLE_CHECKPOINTS_OFFSET(n) + VSA_TABLE_CHECKPOINT_SIZE * VSA_TABLE_CHECKPOINTS(n))
#define VSA_TABLE_FILE_SIZE(n) (VSA_TABLE_KNOTS_OFFSET(n) + VSA_TABLE_KNOT_RECORD_SIZE * (uint32_t)(n) + VSA_TABLE_CRC_SIZE)
#define VSA_TABLE_MAX_FILE_SIZE VSA_TABLE_FILE_SIZE(VSA_MAX_KNOTS)

/* Fixed header offsets. */
#define VSA_TOFF_MAGIC 0u
#define VSA_TOFF_VERSION 8u         /* u16 */
#define VSA_TOFF_HEADER_SIZE 10u    /* u16 */
#define VSA_TOFF_CHANNEL_COUNT 12u  /* u16 */
#define VSA_TOFF_INTERP 14u         /* u16 */
#define VSA_TOFF_KNOT_COUNT 16u     /* u32 */
#define VSA_TOFF_FILE_SIZE 20u      /* u32 */
#define VSA_TOFF_TASK_HASH 24u      /* u64 */
#define VSA_TOFF_COST 32u           /* f64 */
#define VSA_TOFF_TOLERANCE 40u      /* f32, rad */
#define VSA_TOFF_MAX_ERROR 44u      /* f32, rad */
/* Channel descriptor c starts at VSA_TABLE_FILE_HEADER_SIZE + 24 c. */
#define VSA_COFF_KIND 0u            /* u8, vsa_channel_kind */
#define VSA_COFF_UNIT 1u            /* u8, vsa_unit */
#define VSA_COFF_JOINT 2u           /* u8, 1..3 */
#define VSA_COFF_SLOPE_SHIFT 3u     /* u8, e: a stored slope s is k 2^20 + s 2^e counts per unit phase */
#define VSA_COFF_WINDING 4u         /* i16, whole turns per cycle */
#define VSA_COFF_RESERVED 6u        /* u16, must be 0 */
#define VSA_COFF_POS_MIN 8u         /* i32, counts */
#define VSA_COFF_POS_MAX 12u        /* i32, counts */
#define VSA_COFF_MAX_SLOPE 16u      /* u32, max |dphi/du| of the interpolant, counts per unit phase */
#define VSA_COFF_MAX_ERROR 20u      /* f32, achieved max error against the path, rad */
/* Largest slope shift e (int16 s 2^16 reaches 2^31). */
#define VSA_TABLE_MAX_SLOPE_SHIFT 16u

typedef enum {
    VSA_INTERP_HERMITE_C1_PERIODIC = 1 /* cubic Hermite, C1, periodic with winding */
} vsa_interp_kind;

typedef enum {
    VSA_CHANNEL_PRIMARY_ANGLE = 1, /* phi1..3: primary joint angle */
    VSA_CHANNEL_VSA_POSITION = 2   /* phi4..6: VSA actuator position, phi_c = ln(qc/c0)/xi */
} vsa_channel_kind;

/* Unit of the stored positions: counts of 2^-20 turn (vsa_units.h). Format
 * version 1 stored rad (unit 1). */
typedef enum { VSA_UNIT_COUNT = 2 } vsa_unit;

/* Every way a table can be refused; vsa_table_strerror() gives the message. */
typedef enum {
    VSA_TABLE_OK = 0,
    VSA_TABLE_ERR_NULL,          /* table or buffer pointer is NULL */
    VSA_TABLE_ERR_TRUNCATED,     /* buffer shorter than the header or than file_size */
    VSA_TABLE_ERR_MAGIC,         /* first 8 bytes are not "VSATABLE" */
    VSA_TABLE_ERR_VERSION,       /* format version not supported (neither 1 nor 2) */
    VSA_TABLE_ERR_HEADER_SIZE,   /* header_size differs from 192 */
    VSA_TABLE_ERR_CHANNEL_COUNT, /* channel_count differs from 6 */
    VSA_TABLE_ERR_INTERP_KIND,   /* unknown interpolation kind */
    VSA_TABLE_ERR_KNOT_COUNT,    /* knot_count outside [VSA_MIN_KNOTS, VSA_MAX_KNOTS] */
    VSA_TABLE_ERR_FILE_SIZE,     /* file_size field disagrees with knot_count */
    VSA_TABLE_ERR_TRAILING,      /* buffer longer than file_size */
    VSA_TABLE_ERR_CRC,           /* CRC-32 over the file does not match */
    VSA_TABLE_ERR_RESERVED,      /* a reserved field is not zero */
    VSA_TABLE_ERR_HEADER_VALUE,  /* cost, tolerance or max_error NaN, infinite or out of range */
    VSA_TABLE_ERR_CHANNEL_META,  /* channel kind, unit or joint not as specified */
    VSA_TABLE_ERR_WINDING,       /* |winding| > VSA_MAX_WINDING */
    VSA_TABLE_ERR_SCALE,         /* slope shift beyond VSA_TABLE_MAX_SLOPE_SHIFT */
    VSA_TABLE_ERR_LIMITS,        /* position limits absurd or min >= max */
    VSA_TABLE_ERR_SPEED,         /* max |dphi/du| absurd or below the winding's; or channel max_error bad */
    VSA_TABLE_ERR_KNOT_PHASE,    /* u_0 != 0 or phases not strictly increasing */
    VSA_TABLE_ERR_KNOT_POSITION, /* a knot position outside the channel's limits */
    VSA_TABLE_ERR_KNOT_SLOPE,    /* a knot slope beyond the channel's max |dphi/du| */
    VSA_TABLE_ERR_KNOT_CHAIN,    /* decoded positions miss a checkpoint or do not close the cycle */
    VSA_TABLE_ERR_OLD_VERSION,   /* format version 1: not read any more, re-plan or rebuild the table */
    VSA_TABLE_ERR_SEGMENT,       /* a segment moves more than 2^28 counts (256 turns), or h |M| > 2^29 */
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

/* Decoded per-channel metadata, converted once by vsa_table_open() into the
 * units the executor's loop compares in (counts, vsa_units.h). */
typedef struct {
    uint8_t kind;          /* vsa_channel_kind */
    uint8_t unit;          /* vsa_unit (VSA_UNIT_COUNT) */
    uint8_t joint;         /* 1..VSA_NUM_JOINTS */
    uint8_t slope_shift;   /* e: stored slope s means k 2^20 + s 2^e counts per unit phase */
    int32_t winding;       /* k: phi(u+1) = phi(u) + k turns (k 2^20 counts) */
    int32_t lim_min;       /* in-cycle position limits, counts; lim_min < lim_max */
    int32_t lim_max;
    uint32_t max_slope;    /* max |dphi/du| over the cycle, counts per unit phase (rounded up);
                              the shortest period channel c allows is max_slope / vmax_c */
    float max_error;       /* achieved max error against the path, rad */
#if VSA_DOUBLE_VIEW
    /* The same in rad, for host tools and a state machine that still computes in
     * double (VSA_DOUBLE_VIEW): lim_min/lim_max and max_slope times 2 pi / 2^20. */
    double pos_min, pos_max;
    double max_abs_slope;
#endif
} vsa_channel_info;

/* A validated table: decoded header plus pointers into the caller's buffer.
 * Treat as read-only; fill only with vsa_table_open(). */
typedef struct {
    const uint8_t *buf;         /* the caller's buffer (not owned) */
    uint32_t size;              /* file size in bytes */
    uint32_t knot_count;
    uint16_t version;
    uint16_t interp;
    uint64_t task_hash;
    double cost;                /* the planner's cost (bit copy of the f64 field; no arithmetic) */
    float tolerance;            /* rad */
    float max_error;            /* rad, all channels */
    uint32_t crc;
    vsa_channel_info ch[VSA_NUM_CHANNELS];
    const uint8_t *phases;      /* knot_count little-endian u16, Q0.16 */
    const uint8_t *checkpoints; /* VSA_TABLE_CHECKPOINTS(knot_count) records of int32 P[6] */
    const uint8_t *knots;       /* knot_count records of VSA_TABLE_KNOT_RECORD_SIZE bytes; NULL until validated */
    /* index[c]: the segment holding phase c * 2^(16 - VSA_INDEX_BITS) (Q0.16) */
    uint16_t index[(1u << VSA_INDEX_BITS) + 1u];
} vsa_table;

/* Validate `len` bytes at `buf` as a table and, on success, fill *table.
 *
 * Checks, in this order (the first failure is returned): buffer length against
 * each field before reading it (TRUNCATED), magic, version (1 gives
 * OLD_VERSION: such a table is never misread), header_size, channel_count,
 * interp kind, knot_count against the compile-time maxima, file_size against
 * knot_count, the buffer length against file_size (TRUNCATED or TRAILING), the
 * CRC-32 of the whole file, header values, every channel descriptor, the knot
 * phases, the slopes, and the position chain: every P_i decoded from the
 * checkpoints and residuals lies within the limits, each decoded chain meets
 * the next checkpoint, and the last residual closes the cycle onto P_0 + k turns
 * (KNOT_CHAIN), and no segment moves more than 2^28 counts or has a slope
 * times its length beyond 2^29 counts (SEGMENT: the range in which the
 * cursor's binary32 evaluation converts exactly, vsa_interp.c). Because the structural fields are checked before the CRC, a
 * corrupt length field gives a specific code rather than a misplaced CRC read;
 * any other single-bit corruption gives VSA_TABLE_ERR_CRC.
 *
 * Requires: table != NULL; buf != NULL (unless the NULL is to be reported).
 * diag may be NULL. The buffer must outlive every use of *table.
 * Returns VSA_TABLE_OK, or the specific error; on error *table is zeroed, so a
 * refused table cannot be evaluated by accident.
 * Complexity: linear in len (CRC, knot checks, building the cell index); no
 * allocation; never reads outside [buf, buf+len); integer and binary32
 * arithmetic only (plus the double view when VSA_DOUBLE_VIEW). */
vsa_table_status vsa_table_open(vsa_table *table, const void *buf, size_t len, vsa_table_diag *diag);

/* A static English message for a status ("table truncated", ...). Never NULL;
 * out-of-range values give "unknown table status". Constant time. */
const char *vsa_table_strerror(vsa_table_status status);

/* Short identifier for a status ("ERR_CRC"), for logs and tests. Never NULL. */
const char *vsa_table_status_name(vsa_table_status status);

/* Channel c's name, "phi1".."phi6" (the format implies it by position).
 * Never NULL; "?" when c is out of range. */
const char *vsa_table_channel_name(unsigned c);

/* Knot i's phase as Q0.32 (u = phase / 2^32; stored as Q0.16, so the low 16
 * bits are 0). The cycle's end u = 1 is not representable: use
 * vsa_table_segment_length() for the closing segment. Requires a validated
 * table and i < knot_count (else returns 0). Constant time. */
uint32_t vsa_table_knot_phase(const vsa_table *table, uint32_t i);

/* Length of segment i (from knot i to knot i + 1, the last one to u = 1) as
 * Q0.32; always > 0 for a validated table. i >= knot_count gives 0. */
uint32_t vsa_table_segment_length(const vsa_table *table, uint32_t i);

/* The decoding rule's two formulas (TABLE_FORMAT.md "Knot values"), shared
 * with the writer so that both sides compute the same integers:
 * a stored slope s of a channel with winding k and slope shift e means
 * k 2^20 + s 2^e counts per unit phase; the trapezoid prediction over a
 * segment of h16 units of 2^-16 cycle is round(h (m0 + m1) / 2), halves up,
 * i.e. floor((h16 (m0 + m1) + 2^16) / 2^17). Both exact in int64 for
 * |s| < 2^15, e <= 16, |k| <= 2^15, h16 <= 2^16, |m0|, |m1| < 2^40.
 * Constant time. */
int64_t vsa_table_slope_counts(int32_t winding, int32_t stored, unsigned shift);
int64_t vsa_table_prediction(uint32_t h16, int64_t m0, int64_t m1);

/* Slope M_i of channel c at knot i, counts per unit phase: k 2^20 + s 2^e.
 * |M_i| <= max_slope + 2^e < 2^31 for a validated table. Requires
 * i < knot_count, c < VSA_NUM_CHANNELS (not checked: the cursor calls it per
 * segment). Constant time. */
int32_t vsa_table_slope(const vsa_table *table, uint32_t i, unsigned c);

/* Position of channel c at knot i + 1 from its position p at knot i: the
 * decoding rule P_{i+1} = P_i + round(h_i (M_i + M_{i+1}) / 2) + r_i, integer
 * (round half up; h_i in Q0.16, M_n = M_0). For i = knot_count - 1 the result
 * is the closing position P_0 + k 2^20. int64 so that the reader can check the
 * range of data it has not validated yet. Requires i < knot_count,
 * c < VSA_NUM_CHANNELS. Constant time. */
int64_t vsa_table_next_position(const vsa_table *table, uint32_t i, unsigned c, int64_t p);

/* Segment i of a validated table, all channels at once: from the positions p
 * at knot i, the slopes m0 at knot i, m1 at knot i + 1 (M_n = M_0) and the
 * positions p1 at knot i + 1 (for the last segment the closing positions
 * P_0 + k turns), by the rule of vsa_table_next_position in int32 (a validated
 * table keeps every value far inside). Requires i < knot_count. The cursor
 * calls it once per segment it enters. Constant time. */
void vsa_table_segment_decode(const vsa_table *table, uint32_t i, const int32_t p[VSA_NUM_CHANNELS],
                              int32_t m0[VSA_NUM_CHANNELS], int32_t m1[VSA_NUM_CHANNELS],
                              int32_t p1[VSA_NUM_CHANNELS]);

/* Positions of all channels at knot i (counts, in-cycle), decoded from the
 * checkpoint at or before i: at most VSA_TABLE_CHECKPOINT_KNOTS - 1 steps.
 * i == knot_count gives the closing positions P_0 + k turns. Requires a
 * validated table and i <= knot_count (else p is all 0). */
void vsa_table_positions(const vsa_table *table, uint32_t i, int32_t p[VSA_NUM_CHANNELS]);

/* Little-endian field helpers shared with the writer and the tools. */
static inline uint16_t vsa_table_le16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static inline uint32_t vsa_table_le32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static inline uint64_t vsa_table_le64(const uint8_t *p)
{
    return (uint64_t)vsa_table_le32(p) | ((uint64_t)vsa_table_le32(p + 4) << 32);
}
/* Two's-complement reinterpretations, defined for every bit pattern. */
static inline int16_t vsa_table_le16s(const uint8_t *p)
{
    const uint16_t u = vsa_table_le16(p);
    return (int16_t)((int32_t)u - (int32_t)((uint32_t)(u >> 15) << 16));
}
static inline int32_t vsa_table_le32s(const uint8_t *p)
{
    /* u - 2^32 * sign bit is within int32 range, so the conversion is defined */
    const uint32_t u = vsa_table_le32(p);
    return (int32_t)((int64_t)u - (int64_t)((uint64_t)(u >> 31) << 32));
}
float vsa_table_le_f32(const uint8_t *p);  /* IEEE-754 binary32, little-endian (bit copy) */
double vsa_table_le_f64(const uint8_t *p); /* IEEE-754 binary64, little-endian (bit copy) */
void vsa_table_put_le16(uint8_t *p, uint16_t v);
void vsa_table_put_le32(uint8_t *p, uint32_t v);
void vsa_table_put_le64(uint8_t *p, uint64_t v);
void vsa_table_put_le_f32(uint8_t *p, float v);
void vsa_table_put_le_f64(uint8_t *p, double v);
/* The writers' old names (executor/host/table_writer.c), until it uses the
 * ones above. */
#define vsa_put_le16 vsa_table_put_le16
#define vsa_put_le32 vsa_table_put_le32
#define vsa_put_le64 vsa_table_put_le64
#define vsa_put_le_f32 vsa_table_put_le_f32
#define vsa_put_le_f64 vsa_table_put_le_f64

#ifdef __cplusplus
}
#endif
#endif /* VSA_TABLE_H */
