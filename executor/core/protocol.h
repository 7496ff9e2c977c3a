/*
 * protocol.h -- the CAN frame protocol between the executor and the three joint
 * controllers: pure encoding and decoding (spec SYSTEM.md "CAN"; issue 6 "CAN protocol").
 *
 * The protocol is defined, with the same numbers, in executor/protocol/vsa.dbc
 * (machine-readable; tests decode our frames with cantools against it) and
 * explained in executor/protocol/PROTOCOL.md (state machine, timing, bus load).
 *
 * Portable C11: no allocation, no OS calls, no libm, no stdio. Every function is
 * constant time, reentrant and thread-safe (no global state). Frames are plain
 * structs whose layout the caller copies to and from its CAN driver.
 *
 * Channel order used throughout the executor: phi1..phi3 are the primary joint
 * angles of joints 1..3, phi4..phi6 the VSA actuator positions of joints 1..3, so
 * joint j (0-based) carries channels j (primary) and j+3 (VSA).
 *
 * Angles on the wire are WRAPPED to [-pi, pi): a joint that turns k*2pi per cycle
 * never overflows a field. The receiver unwraps to the representative nearest a
 * reference it already has (vsa_proto_unwrap_near): the firmware relative to its
 * current target, the executor relative to its last command.
 */
#ifndef VSA_PROTOCOL_H
#define VSA_PROTOCOL_H

#include <stdint.h>
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ---- identifiers (11-bit standard IDs) ---------------------------------- */
#define VSA_PROTO_NUM_JOINTS   3u
#define VSA_PROTO_ID_SYNC      0x080u          /* executor -> all, DLC 2 */
#define VSA_PROTO_ID_CMD_BASE  0x101u          /* executor -> joint j: 0x101 + j, DLC 8 */
#define VSA_PROTO_ID_FB_BASE   0x181u          /* joint j -> executor: 0x181 + j, DLC 8 */
#define VSA_PROTO_ID_HB_BASE   0x701u          /* joint j -> all: 0x701 + j, DLC 2 */
#define VSA_PROTO_ID_CMD(j)    (VSA_PROTO_ID_CMD_BASE + (uint32_t)(j))
#define VSA_PROTO_ID_FB(j)     (VSA_PROTO_ID_FB_BASE + (uint32_t)(j))
#define VSA_PROTO_ID_HB(j)     (VSA_PROTO_ID_HB_BASE + (uint32_t)(j))

#define VSA_PROTO_DLC_SYNC 2u
#define VSA_PROTO_DLC_CMD  8u
#define VSA_PROTO_DLC_FB   8u
#define VSA_PROTO_DLC_HB   2u

/* ---- scales (must equal the DBC factors) -------------------------------- */
#define VSA_PROTO_POS_BITS   22
/* 2*pi / 2^22 rad = 1.498e-6 rad per count */
#define VSA_PROTO_POS_SCALE  1.4980281131690111e-06
#define VSA_PROTO_VEL_BITS   10
#define VSA_PROTO_VEL_SCALE  0.02                /* rad/s per count, range [-10.24, 10.22] */
#define VSA_PROTO_VEL_MAX    (511 * VSA_PROTO_VEL_SCALE)
#define VSA_PROTO_VEL_MIN    (-512 * VSA_PROTO_VEL_SCALE)
#define VSA_PROTO_PI         3.14159265358979323846
#define VSA_PROTO_TWO_PI     6.28318530717958647692

/* ---- default rates (PROTOCOL.md "Bus load") ----------------------------- */
#define VSA_PROTO_DEFAULT_CMD_HZ   500u   /* SYNC + 3 CMD + 3 FB per command period */
#define VSA_PROTO_DEFAULT_HB_HZ    10u    /* each joint's heartbeat */
#define VSA_PROTO_DEFAULT_BITRATE  1000000u
/* A joint controller that saw no SYNC for this many command periods goes to FAULT
 * with VSA_PROTO_FAULT_CMD_TIMEOUT (PROTOCOL.md "State machine"). */
#define VSA_PROTO_CMD_TIMEOUT_PERIODS 10u

/* ---- joint controller states (FB.state, HB.state) ----------------------- */
typedef enum {
    VSA_PROTO_JS_BOOT     = 0, /* just powered; feedback sent, commands ignored */
    VSA_PROTO_JS_DISABLED = 1, /* feedback sent, actuators hold still (brake) */
    VSA_PROTO_JS_ENABLED  = 2, /* following the commands applied at each SYNC */
    VSA_PROTO_JS_FAULT    = 3  /* latched; actuators hold still; needs RESET then ENABLE */
} vsa_proto_joint_state;

/* ---- per-joint requests in SYNC (2 bits per joint) ---------------------- */
typedef enum {
    VSA_PROTO_REQ_DISABLE = 0, /* go to / stay DISABLED (from ENABLED) */
    VSA_PROTO_REQ_ENABLE  = 1, /* DISABLED -> ENABLED (needs a fresh CMD in this SYNC window) */
    VSA_PROTO_REQ_RESET   = 2, /* FAULT -> DISABLED if the cause has gone */
    VSA_PROTO_REQ_NONE    = 3  /* keep the current state */
} vsa_proto_req;

/* ---- joint fault bits (FB.faults, 8 bits) ------------------------------- */
#define VSA_PROTO_FAULT_FLAG         0x01u /* controller's own fault (drive, temperature) */
#define VSA_PROTO_FAULT_POS_LIMIT    0x02u /* a command beyond the actuator's position limit (clamped) */
#define VSA_PROTO_FAULT_SPEED_LIMIT  0x04u /* commanded speed beyond the actuator's limit (rate-limited) */
#define VSA_PROTO_FAULT_FOLLOWING    0x08u /* |target - position| beyond the following-error limit (stuck) */
#define VSA_PROTO_FAULT_CMD_TIMEOUT  0x10u /* no SYNC for VSA_PROTO_CMD_TIMEOUT_PERIODS periods */
#define VSA_PROTO_FAULT_STALE_CMD    0x20u /* a SYNC arrived without a fresh CMD (last target kept) */
#define VSA_PROTO_FAULT_BAD_FRAME    0x40u /* a frame with our ID and a wrong DLC was received */
/* Bits that latch the controller in FAULT (the others are warnings). */
#define VSA_PROTO_FAULT_LATCHING (VSA_PROTO_FAULT_FLAG | VSA_PROTO_FAULT_FOLLOWING | VSA_PROTO_FAULT_CMD_TIMEOUT)

/* ---- frames and messages ------------------------------------------------ */
/* One classic CAN frame, 11-bit ID. Same field meaning as Linux `struct can_frame`. */
typedef struct {
    uint32_t id;      /* 11-bit identifier (no flags) */
    uint8_t  dlc;     /* 0..8 */
    uint8_t  data[8];
} vsa_proto_frame;

typedef struct {
    uint8_t seq;                          /* increments by one per command period, wraps */
    uint8_t req[VSA_PROTO_NUM_JOINTS];    /* vsa_proto_req per joint */
} vsa_proto_sync;

typedef struct {
    double pos[2];   /* [0] primary, [1] VSA actuator; rad, any value (wrapped on the wire) */
    double vel[2];   /* feed-forward speeds, rad/s; saturated to [VEL_MIN, VEL_MAX] */
} vsa_proto_cmd;

typedef struct {
    double  pos[2];    /* measured, rad, wrapped to [-pi, pi) after decoding */
    uint8_t seq_echo;  /* seq of the SYNC at which pos was sampled */
    uint8_t state;     /* vsa_proto_joint_state (4 bits) */
    uint8_t faults;    /* VSA_PROTO_FAULT_* */
} vsa_proto_fb;

typedef struct {
    uint8_t state;     /* vsa_proto_joint_state */
    uint8_t counter;   /* increments per heartbeat, wraps */
} vsa_proto_hb;

/* What a received identifier is. */
typedef enum {
    VSA_PROTO_KIND_UNKNOWN = 0,
    VSA_PROTO_KIND_SYNC,
    VSA_PROTO_KIND_CMD,
    VSA_PROTO_KIND_FB,
    VSA_PROTO_KIND_HB
} vsa_proto_kind;

/* Return codes. */
#define VSA_PROTO_OK          0
#define VSA_PROTO_E_ID       -1  /* frame ID is not the expected kind (or joint out of range) */
#define VSA_PROTO_E_DLC      -2  /* wrong data length */
#define VSA_PROTO_E_VALUE    -3  /* non-finite or absurd (|x| > 1e9) input; field encoded as 0 */
#define VSA_PROTO_E_FIELD    -4  /* a decoded field is out of its range (e.g. state > 3) */
/* Positive flags returned by vsa_proto_encode_cmd (OR-ed): */
#define VSA_PROTO_SAT_VEL     1  /* a speed was saturated */

/* ---- functions ---------------------------------------------------------- */

/* Classify an 11-bit identifier; *joint (if non-NULL) receives 0..2 for CMD/FB/HB.
 * Constant time. Never fails: unknown IDs give VSA_PROTO_KIND_UNKNOWN. */
vsa_proto_kind vsa_proto_classify(uint32_t id, unsigned *joint);

/* Wrap x to [-pi, pi). Requires |x| <= 1e9 and finite (returns 0.0 otherwise). */
double vsa_proto_wrap(double x);

/* The representative of `wrapped` modulo 2*pi nearest to `ref`
 * (ref + wrap(wrapped - ref)). Requires both finite and |.| <= 1e9 (else returns ref). */
double vsa_proto_unwrap_near(double wrapped, double ref);

/* (now - echo) modulo 256: how many command periods old a feedback is. */
static inline unsigned vsa_proto_seq_age(uint8_t now, uint8_t echo)
{
    return (unsigned)(uint8_t)(now - echo);
}

/* Encoders. Each fills *out completely (id, dlc, all 8 data bytes, unused = 0).
 * sync: returns VSA_PROTO_E_FIELD if a req is > 3 (encoded as REQ_NONE), else OK.
 * cmd: joint 0..2 else E_ID (out untouched); E_VALUE if any input is non-finite
 *      (that field encoded as 0); otherwise OK or VSA_PROTO_SAT_VEL.
 * fb:  joint 0..2 else E_ID; E_VALUE as for cmd; state > 15 gives E_FIELD (encoded 15).
 * hb:  joint 0..2 else E_ID. */
int vsa_proto_encode_sync(const vsa_proto_sync *in, vsa_proto_frame *out);
int vsa_proto_encode_cmd(unsigned joint, const vsa_proto_cmd *in, vsa_proto_frame *out);
int vsa_proto_encode_fb(unsigned joint, const vsa_proto_fb *in, vsa_proto_frame *out);
int vsa_proto_encode_hb(unsigned joint, const vsa_proto_hb *in, vsa_proto_frame *out);

/* Decoders. Check the ID kind (E_ID) and DLC (E_DLC, message untouched); *joint
 * receives 0..2. fb/hb: a state > VSA_PROTO_JS_FAULT gives E_FIELD (message filled).
 * sync: always OK for a correct id/dlc (req values are 0..3 by construction). */
int vsa_proto_decode_sync(const vsa_proto_frame *in, vsa_proto_sync *out);
int vsa_proto_decode_cmd(const vsa_proto_frame *in, unsigned *joint, vsa_proto_cmd *out);
int vsa_proto_decode_fb(const vsa_proto_frame *in, unsigned *joint, vsa_proto_fb *out);
int vsa_proto_decode_hb(const vsa_proto_frame *in, unsigned *joint, vsa_proto_hb *out);

/* Worst-case length on the wire of a standard-ID data frame with `dlc` bytes,
 * including bit stuffing and the 3-bit interframe space: 55 + 10 * dlc bits. */
static inline uint32_t vsa_proto_frame_bits(uint8_t dlc) { return 55u + 10u * (uint32_t)dlc; }

/* Worst-case bus load (fraction of `bitrate`) of the protocol with SYNC, 3 CMD
 * and 3 FB frames at cmd_hz and 3 heartbeats at hb_hz. Returns -1.0 if bitrate == 0.
 * Default configuration: vsa_proto_bus_load(500, 10, 1000000) = 0.44475. */
double vsa_proto_bus_load(uint32_t cmd_hz, uint32_t hb_hz, uint32_t bitrate);

#ifdef __cplusplus
}
#endif
#endif /* VSA_PROTOCOL_H */
