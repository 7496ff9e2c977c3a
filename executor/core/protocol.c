/*
 * protocol.c -- CAN frame encoding/decoding (see protocol.h, executor/protocol/vsa.dbc).
 * Portable C11, no allocation, no OS calls, no libm.
 * Bit layout: DBC "Intel" (little-endian) signals: the 8 data bytes form one
 * 64-bit little-endian integer, a signal with start bit s and length L occupies
 * bits s..s+L-1 of it.
 */
#include "protocol.h"

#define ABSURD 1e9

static int finite_sane(double x)
{
    /* NaN fails the first test; +-inf and huge values fail the range test. */
    return x == x && x <= ABSURD && x >= -ABSURD;
}

/* Round to nearest, ties away from zero; requires |x| <= 2^62. */
static int64_t round_i64(double x)
{
    return (int64_t)(x >= 0.0 ? x + 0.5 : x - 0.5);
}

double vsa_proto_wrap(double x)
{
    if (!finite_sane(x)) return 0.0;
    double k = (double)round_i64(x / VSA_PROTO_TWO_PI);
    double r = x - k * VSA_PROTO_TWO_PI;
    /* r is within [-pi, pi] up to rounding; fold the edges into [-pi, pi). */
    if (r >= VSA_PROTO_PI) r -= VSA_PROTO_TWO_PI;
    if (r < -VSA_PROTO_PI) r += VSA_PROTO_TWO_PI;
    return r;
}

double vsa_proto_unwrap_near(double wrapped, double ref)
{
    if (!finite_sane(wrapped) || !finite_sane(ref)) return ref;
    return ref + vsa_proto_wrap(wrapped - ref);
}

static uint64_t load_u64(const uint8_t d[8])
{
    uint64_t u = 0;
    for (int i = 7; i >= 0; --i) u = (u << 8) | d[i];
    return u;
}

static void store_u64(uint64_t u, uint8_t d[8])
{
    for (int i = 0; i < 8; ++i) { d[i] = (uint8_t)(u & 0xffu); u >>= 8; }
}

static uint64_t mask(unsigned len) { return len >= 64 ? ~(uint64_t)0 : (((uint64_t)1 << len) - 1u); }

static void put(uint64_t *u, unsigned start, unsigned len, uint64_t raw)
{
    *u &= ~(mask(len) << start);
    *u |= (raw & mask(len)) << start;
}

static uint64_t get_u(uint64_t u, unsigned start, unsigned len) { return (u >> start) & mask(len); }

static int64_t get_s(uint64_t u, unsigned start, unsigned len)
{
    uint64_t r = get_u(u, start, len);
    uint64_t sign = (uint64_t)1 << (len - 1);
    /* sign extension without implementation-defined shifts of negative values */
    return (r & sign) ? (int64_t)(r | ~mask(len)) : (int64_t)r;
}

/* Wrapped angle -> signed 22-bit count in [-2^21, 2^21). */
static uint64_t pos_raw(double x, int *rc)
{
    if (!finite_sane(x)) { *rc = VSA_PROTO_E_VALUE; return 0; }
    int64_t r = round_i64(vsa_proto_wrap(x) / VSA_PROTO_POS_SCALE);
    const int64_t half = (int64_t)1 << (VSA_PROTO_POS_BITS - 1);
    if (r >= half) r -= 2 * half;   /* +pi rounds up to the -pi code: same angle */
    if (r < -half) r += 2 * half;
    return (uint64_t)r;
}

static uint64_t vel_raw(double v, int *rc, int *sat)
{
    if (!finite_sane(v)) { *rc = VSA_PROTO_E_VALUE; return 0; }
    int64_t r = round_i64(v / VSA_PROTO_VEL_SCALE);
    const int64_t hi = ((int64_t)1 << (VSA_PROTO_VEL_BITS - 1)) - 1, lo = -hi - 1;
    if (r > hi) { r = hi; *sat = 1; }
    if (r < lo) { r = lo; *sat = 1; }
    return (uint64_t)r;
}

vsa_proto_kind vsa_proto_classify(uint32_t id, unsigned *joint)
{
    vsa_proto_kind k = VSA_PROTO_KIND_UNKNOWN;
    unsigned j = 0;
    if (id == VSA_PROTO_ID_SYNC) k = VSA_PROTO_KIND_SYNC;
    else if (id >= VSA_PROTO_ID_CMD_BASE && id < VSA_PROTO_ID_CMD_BASE + VSA_PROTO_NUM_JOINTS) {
        k = VSA_PROTO_KIND_CMD; j = id - VSA_PROTO_ID_CMD_BASE;
    } else if (id >= VSA_PROTO_ID_FB_BASE && id < VSA_PROTO_ID_FB_BASE + VSA_PROTO_NUM_JOINTS) {
        k = VSA_PROTO_KIND_FB; j = id - VSA_PROTO_ID_FB_BASE;
    } else if (id >= VSA_PROTO_ID_HB_BASE && id < VSA_PROTO_ID_HB_BASE + VSA_PROTO_NUM_JOINTS) {
        k = VSA_PROTO_KIND_HB; j = id - VSA_PROTO_ID_HB_BASE;
    }
    if (joint) *joint = j;
    return k;
}

static void frame_init(vsa_proto_frame *f, uint32_t id, uint8_t dlc)
{
    f->id = id; f->dlc = dlc;
    for (int i = 0; i < 8; ++i) f->data[i] = 0;
}

/* SYNC: seq 0|8, req_j1 8|2, req_j2 10|2, req_j3 12|2, bits 14..15 zero. */
int vsa_proto_encode_sync(const vsa_proto_sync *in, vsa_proto_frame *out)
{
    int rc = VSA_PROTO_OK;
    uint64_t u = 0;
    frame_init(out, VSA_PROTO_ID_SYNC, VSA_PROTO_DLC_SYNC);
    put(&u, 0, 8, in->seq);
    for (unsigned j = 0; j < VSA_PROTO_NUM_JOINTS; ++j) {
        uint8_t r = in->req[j];
        if (r > 3u) { r = VSA_PROTO_REQ_NONE; rc = VSA_PROTO_E_FIELD; }
        put(&u, 8u + 2u * j, 2, r);
    }
    store_u64(u, out->data);
    return rc;
}

/* CMD_Jn: pos_primary 0|22 s, pos_vsa 22|22 s, vel_primary 44|10 s, vel_vsa 54|10 s. */
int vsa_proto_encode_cmd(unsigned joint, const vsa_proto_cmd *in, vsa_proto_frame *out)
{
    if (joint >= VSA_PROTO_NUM_JOINTS) return VSA_PROTO_E_ID;
    int rc = VSA_PROTO_OK, sat = 0;
    uint64_t u = 0;
    frame_init(out, VSA_PROTO_ID_CMD(joint), VSA_PROTO_DLC_CMD);
    put(&u, 0, 22, pos_raw(in->pos[0], &rc));
    put(&u, 22, 22, pos_raw(in->pos[1], &rc));
    put(&u, 44, 10, vel_raw(in->vel[0], &rc, &sat));
    put(&u, 54, 10, vel_raw(in->vel[1], &rc, &sat));
    store_u64(u, out->data);
    if (rc != VSA_PROTO_OK) return rc;
    return sat ? VSA_PROTO_SAT_VEL : VSA_PROTO_OK;
}

/* FB_Jn: pos_primary 0|22 s, pos_vsa 22|22 s, seq_echo 44|8, state 52|4, faults 56|8. */
int vsa_proto_encode_fb(unsigned joint, const vsa_proto_fb *in, vsa_proto_frame *out)
{
    if (joint >= VSA_PROTO_NUM_JOINTS) return VSA_PROTO_E_ID;
    int rc = VSA_PROTO_OK;
    uint64_t u = 0;
    frame_init(out, VSA_PROTO_ID_FB(joint), VSA_PROTO_DLC_FB);
    put(&u, 0, 22, pos_raw(in->pos[0], &rc));
    put(&u, 22, 22, pos_raw(in->pos[1], &rc));
    put(&u, 44, 8, in->seq_echo);
    uint8_t st = in->state;
    if (st > 15u) { st = 15u; if (rc == VSA_PROTO_OK) rc = VSA_PROTO_E_FIELD; }
    put(&u, 52, 4, st);
    put(&u, 56, 8, in->faults);
    store_u64(u, out->data);
    return rc;
}

/* HB_Jn: state 0|8, counter 8|8. */
int vsa_proto_encode_hb(unsigned joint, const vsa_proto_hb *in, vsa_proto_frame *out)
{
    if (joint >= VSA_PROTO_NUM_JOINTS) return VSA_PROTO_E_ID;
    frame_init(out, VSA_PROTO_ID_HB(joint), VSA_PROTO_DLC_HB);
    out->data[0] = in->state;
    out->data[1] = in->counter;
    return VSA_PROTO_OK;
}

static int check(const vsa_proto_frame *in, vsa_proto_kind want, uint8_t dlc, unsigned *joint)
{
    unsigned j = 0;
    if (vsa_proto_classify(in->id, &j) != want) return VSA_PROTO_E_ID;
    if (in->dlc != dlc) return VSA_PROTO_E_DLC;
    if (joint) *joint = j;
    return VSA_PROTO_OK;
}

int vsa_proto_decode_sync(const vsa_proto_frame *in, vsa_proto_sync *out)
{
    int rc = check(in, VSA_PROTO_KIND_SYNC, VSA_PROTO_DLC_SYNC, 0);
    if (rc) return rc;
    uint64_t u = load_u64(in->data);
    out->seq = (uint8_t)get_u(u, 0, 8);
    for (unsigned j = 0; j < VSA_PROTO_NUM_JOINTS; ++j) out->req[j] = (uint8_t)get_u(u, 8u + 2u * j, 2);
    return VSA_PROTO_OK;
}

int vsa_proto_decode_cmd(const vsa_proto_frame *in, unsigned *joint, vsa_proto_cmd *out)
{
    int rc = check(in, VSA_PROTO_KIND_CMD, VSA_PROTO_DLC_CMD, joint);
    if (rc) return rc;
    uint64_t u = load_u64(in->data);
    out->pos[0] = (double)get_s(u, 0, 22) * VSA_PROTO_POS_SCALE;
    out->pos[1] = (double)get_s(u, 22, 22) * VSA_PROTO_POS_SCALE;
    out->vel[0] = (double)get_s(u, 44, 10) * VSA_PROTO_VEL_SCALE;
    out->vel[1] = (double)get_s(u, 54, 10) * VSA_PROTO_VEL_SCALE;
    return VSA_PROTO_OK;
}

int vsa_proto_decode_fb(const vsa_proto_frame *in, unsigned *joint, vsa_proto_fb *out)
{
    int rc = check(in, VSA_PROTO_KIND_FB, VSA_PROTO_DLC_FB, joint);
    if (rc) return rc;
    uint64_t u = load_u64(in->data);
    out->pos[0] = (double)get_s(u, 0, 22) * VSA_PROTO_POS_SCALE;
    out->pos[1] = (double)get_s(u, 22, 22) * VSA_PROTO_POS_SCALE;
    out->seq_echo = (uint8_t)get_u(u, 44, 8);
    out->state = (uint8_t)get_u(u, 52, 4);
    out->faults = (uint8_t)get_u(u, 56, 8);
    return out->state > VSA_PROTO_JS_FAULT ? VSA_PROTO_E_FIELD : VSA_PROTO_OK;
}

int vsa_proto_decode_hb(const vsa_proto_frame *in, unsigned *joint, vsa_proto_hb *out)
{
    int rc = check(in, VSA_PROTO_KIND_HB, VSA_PROTO_DLC_HB, joint);
    if (rc) return rc;
    out->state = in->data[0];
    out->counter = in->data[1];
    return out->state > VSA_PROTO_JS_FAULT ? VSA_PROTO_E_FIELD : VSA_PROTO_OK;
}

double vsa_proto_bus_load(uint32_t cmd_hz, uint32_t hb_hz, uint32_t bitrate)
{
    if (bitrate == 0) return -1.0;
    double per_cmd = (double)vsa_proto_frame_bits(VSA_PROTO_DLC_SYNC)
                   + VSA_PROTO_NUM_JOINTS * (double)vsa_proto_frame_bits(VSA_PROTO_DLC_CMD)
                   + VSA_PROTO_NUM_JOINTS * (double)vsa_proto_frame_bits(VSA_PROTO_DLC_FB);
    double per_hb = VSA_PROTO_NUM_JOINTS * (double)vsa_proto_frame_bits(VSA_PROTO_DLC_HB);
    return ((double)cmd_hz * per_cmd + (double)hb_hz * per_hb) / (double)bitrate;
}
