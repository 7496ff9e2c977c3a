/*
 * co_frame.h -- CANopen frames (CiA 301 communication profile): identifiers,
 * the codecs of NMT, SYNC, heartbeat, EMCY and SDO frames, little-endian
 * access, and a fixed transmit queue. PDO payloads are in co_pdo.h, the SDO
 * state machines in co_sdo.h.
 *
 * Spec: CiA 301 v4.2 sections 7.2.2 (SDO), 7.2.5 (SYNC), 7.2.7 (EMCY),
 * 7.2.8 (NMT, heartbeat); executor/protocol/PROTOCOL.md for how we use them.
 *
 * Portable C11: no allocation, no OS calls, no stdio. Every function is constant
 * time and reentrant (no global state). A decoder never reads beyond dlc bytes
 * of a frame and never reads dlc > 8.
 */
#ifndef CO_FRAME_H
#define CO_FRAME_H

#include <stddef.h>
#include <stdint.h>

#include "co_config.h"

#ifdef __cplusplus
extern "C" {
#endif

/* One classic CAN data frame with an 11-bit identifier. */
typedef struct {
    uint32_t id;      /* 11-bit identifier, no flags */
    uint8_t  dlc;     /* 0..8 */
    uint8_t  data[8];
} co_frame;

/* ---- predefined connection set (CiA 301 7.3.5), node id 1..127 ---------- */
#define CO_ID_NMT        0x000u
#define CO_ID_SYNC       0x080u
#define CO_ID_EMCY(n)    (0x080u + (uint32_t)(n))
#define CO_ID_TPDO(k, n) (0x180u + 0x100u * (uint32_t)(k) + (uint32_t)(n)) /* k = 0..3 */
#define CO_ID_RPDO(k, n) (0x200u + 0x100u * (uint32_t)(k) + (uint32_t)(n))
#define CO_ID_SDO_TX(n)  (0x580u + (uint32_t)(n))   /* server -> client */
#define CO_ID_SDO_RX(n)  (0x600u + (uint32_t)(n))   /* client -> server */
#define CO_ID_HB(n)      (0x700u + (uint32_t)(n))

/* What an identifier is in the predefined connection set. */
typedef enum {
    CO_KIND_UNKNOWN = 0,
    CO_KIND_NMT,      /* 0x000 */
    CO_KIND_SYNC,     /* 0x080 */
    CO_KIND_EMCY,     /* 0x081..0x0FF */
    CO_KIND_TPDO,     /* 0x181.., 0x281.., 0x381.., 0x481.. (pdo = 0..3) */
    CO_KIND_RPDO,     /* 0x201.., 0x301.., 0x401.., 0x501.. */
    CO_KIND_SDO_TX,   /* 0x581..0x5FF */
    CO_KIND_SDO_RX,   /* 0x601..0x67F */
    CO_KIND_HB        /* 0x701..0x77F */
} co_kind;

/* Classify an identifier; *node receives 1..127 (0 for NMT/SYNC/unknown) and
 * *pdo 0..3 for TPDO/RPDO (0 otherwise); either pointer may be NULL. Node id 0
 * in a per-node range (0x080 is SYNC, 0x180, 0x700, ...) is UNKNOWN except SYNC.
 * Never fails. */
co_kind co_classify(uint32_t id, uint8_t *node, uint8_t *pdo);

/* ---- little-endian access ------------------------------------------------ */
static inline uint16_t co_get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static inline uint32_t co_get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static inline void co_put_u16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static inline void co_put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); p[2] = (uint8_t)(v >> 16); p[3] = (uint8_t)(v >> 24);
}

/* Return codes of the decoders. */
#define CO_OK      0
#define CO_E_ID   -1   /* the identifier is not of the expected kind */
#define CO_E_DLC  -2   /* wrong data length for the kind */
#define CO_E_VALUE -3  /* a field holds a value the protocol does not define */

/* ---- NMT (CiA 301 7.2.8.3.1): 0x000, DLC 2: command specifier, node (0 = all) */
#define CO_NMT_CS_START      0x01u
#define CO_NMT_CS_STOP       0x02u
#define CO_NMT_CS_PREOP      0x80u
#define CO_NMT_CS_RESET_NODE 0x81u
#define CO_NMT_CS_RESET_COMM 0x82u

/* NMT states as a node reports them in its heartbeat. */
#define CO_NMT_BOOTUP  0x00u   /* boot-up message (initialisation finished) */
#define CO_NMT_STOPPED 0x04u
#define CO_NMT_OPERATIONAL 0x05u
#define CO_NMT_PREOP   0x7Fu

/* Encode an NMT command for node (0 = all nodes, else 1..127). */
void co_nmt_encode(uint8_t cs, uint8_t node, co_frame *out);
/* Decode: CO_E_ID, CO_E_DLC (not 2), CO_E_VALUE (unknown command specifier or
 * node > 127: fields still written), else CO_OK. */
int co_nmt_decode(const co_frame *in, uint8_t *cs, uint8_t *node);

/* ---- SYNC (7.2.5): 0x080, DLC 0 (no counter, our default) or 1 (counter 1..240) */
void co_sync_encode(uint8_t counter, co_frame *out);  /* counter 0: DLC 0 */
/* CO_E_ID, CO_E_DLC (> 1), CO_E_VALUE (counter 0 or > 240); *counter = 0 for DLC 0. */
int co_sync_decode(const co_frame *in, uint8_t *counter);

/* ---- heartbeat (7.2.8.3.2): 0x700 + node, DLC 1: NMT state (bit 7 reserved) */
void co_hb_encode(uint8_t node, uint8_t state, co_frame *out);
/* CO_E_ID, CO_E_DLC (not 1), CO_E_VALUE (state not BOOTUP/STOPPED/OPERATIONAL/
 * PREOP; *state still written), else CO_OK. */
int co_hb_decode(const co_frame *in, uint8_t *node, uint8_t *state);

/* ---- EMCY (7.2.7): 0x080 + node, DLC 8: error code (u16), error register
 * 0x1001 (u8), 5 manufacturer bytes. Our drives put the axis (0 or 1) in mfr[0]. */
typedef struct {
    uint16_t code;      /* CiA 301/402 error code; 0x0000 = error reset (no error) */
    uint8_t  reg;       /* error register 0x1001 */
    uint8_t  mfr[5];    /* manufacturer-specific */
} co_emcy;
void co_emcy_encode(uint8_t node, const co_emcy *in, co_frame *out);
/* CO_E_ID, CO_E_DLC (not 8), else CO_OK. */
int co_emcy_decode(const co_frame *in, uint8_t *node, co_emcy *out);

/* ---- SDO (7.2.4.3): command byte and the fields of each frame ------------ */
typedef enum {
    CO_SDO_INVALID = 0,
    /* client -> server */
    CO_SDO_REQ_DOWNLOAD_INIT,   /* expedited: data in d[4..7]; segmented: size */
    CO_SDO_REQ_DOWNLOAD_SEG,
    CO_SDO_REQ_UPLOAD_INIT,
    CO_SDO_REQ_UPLOAD_SEG,
    /* server -> client */
    CO_SDO_RSP_DOWNLOAD_INIT,
    CO_SDO_RSP_DOWNLOAD_SEG,
    CO_SDO_RSP_UPLOAD_INIT,
    CO_SDO_RSP_UPLOAD_SEG,
    /* both ways */
    CO_SDO_ABORT,
    CO_SDO_BLOCK                /* block transfer command: we answer with an abort */
} co_sdo_cmd;

typedef struct {
    co_sdo_cmd cmd;
    uint16_t index;      /* initiate and abort frames */
    uint8_t  sub;
    uint8_t  expedited;  /* initiate: e bit */
    uint8_t  size_ind;   /* initiate: s bit */
    uint8_t  toggle;     /* segments: t bit */
    uint8_t  last;       /* segments: c bit (no more segments) */
    uint8_t  len;        /* data bytes carried: expedited 1..4 (4 if size not indicated), segment 0..7 */
    uint32_t size;       /* segmented initiate with s = 1: total size; abort: abort code */
    uint8_t  data[7];
} co_sdo_msg;

/* Decode the 8 bytes of an SDO frame. `from_client` selects the direction
 * (client request on 0x600 + n, or server response on 0x580 + n): the command
 * specifiers mean different things each way. Returns CO_E_DLC when dlc != 8
 * (CiA 301 SDO frames are always 8 bytes), CO_E_VALUE for a command byte the
 * protocol does not define (out->cmd = CO_SDO_INVALID), else CO_OK. Does not
 * check the identifier (the caller routed the frame). */
int co_sdo_decode(const co_frame *in, int from_client, co_sdo_msg *out);
/* Encode `m` into an 8-byte frame with identifier `id` (unused bytes 0).
 * Returns CO_E_VALUE for an INVALID cmd or a length out of range for the
 * command (nothing sensible to send; frame still filled with zeros). */
int co_sdo_encode(uint32_t id, const co_sdo_msg *m, co_frame *out);

/* ---- worst-case frame length --------------------------------------------- */
/* Worst-case length on the wire of an 11-bit data frame with dlc bytes,
 * including bit stuffing and the 3-bit interframe space: 55 + 10 * dlc bits
 * (PROTOCOL.md "Bus load"). */
static inline uint32_t co_frame_bits(uint8_t dlc) { return 55u + 10u * (uint32_t)dlc; }

/* ---- transmit queue ------------------------------------------------------ */
/* A FIFO of frames the library asks the caller to send; the caller drains it
 * with co_txq_pop after each call. Full: the frame is dropped and counted. */
typedef struct {
    co_frame f[CO_TXQ_LEN];
    uint32_t head, len;
    uint32_t dropped;   /* frames lost because the queue was full (only goes up) */
} co_txq;
void co_txq_init(co_txq *q);
/* Append a copy of *f; returns 0, or -1 (counted in dropped) when full. */
int co_txq_push(co_txq *q, const co_frame *f);
/* Remove the oldest frame into *f; returns 1, or 0 when empty. */
int co_txq_pop(co_txq *q, co_frame *f);

#ifdef __cplusplus
}
#endif
#endif /* CO_FRAME_H */
