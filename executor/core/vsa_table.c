/* vsa_table.c -- table reader/validator and the knot decoding rule; see
 * vsa_table.h and TABLE_FORMAT.md. */
#include "vsa_table.h"

#include "vsa_crc32.h"
#include "vsa_math.h"
#include "vsa_units.h"

float vsa_table_le_f32(const uint8_t *p) { return vsa_f32_from_bits(vsa_table_le32(p)); }

double vsa_table_le_f64(const uint8_t *p)
{
    vsa_pun64 x;
    x.u = vsa_table_le64(p);
    return x.d;
}

void vsa_table_put_le16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)(v >> 8);
}

void vsa_table_put_le32(uint8_t *p, uint32_t v)
{
    for (unsigned i = 0; i < 4u; i++) p[i] = (uint8_t)((v >> (8u * i)) & 0xFFu);
}

void vsa_table_put_le64(uint8_t *p, uint64_t v)
{
    for (unsigned i = 0; i < 8u; i++) p[i] = (uint8_t)((v >> (8u * i)) & 0xFFu);
}

void vsa_table_put_le_f32(uint8_t *p, float v) { vsa_table_put_le32(p, vsa_f32_bits(v)); }

void vsa_table_put_le_f64(uint8_t *p, double v)
{
    vsa_pun64 x;
    x.d = v;
    vsa_table_put_le64(p, x.u);
}

static const char *const status_msg[VSA_TABLE_STATUS_COUNT] = {
    [VSA_TABLE_OK] = "table valid",
    [VSA_TABLE_ERR_NULL] = "NULL table or buffer pointer",
    [VSA_TABLE_ERR_TRUNCATED] = "table truncated (buffer shorter than the header or than file_size)",
    [VSA_TABLE_ERR_MAGIC] = "not a lookup table (magic is not \"VSATABLE\")",
    [VSA_TABLE_ERR_VERSION] = "unsupported table format version",
    [VSA_TABLE_ERR_HEADER_SIZE] = "header_size is not 192",
    [VSA_TABLE_ERR_CHANNEL_COUNT] = "channel_count is not 6",
    [VSA_TABLE_ERR_INTERP_KIND] = "unknown interpolation kind",
    [VSA_TABLE_ERR_KNOT_COUNT] = "knot_count outside the supported range",
    [VSA_TABLE_ERR_FILE_SIZE] = "file_size disagrees with knot_count",
    [VSA_TABLE_ERR_TRAILING] = "trailing bytes after file_size",
    [VSA_TABLE_ERR_CRC] = "CRC-32 mismatch (table corrupt)",
    [VSA_TABLE_ERR_RESERVED] = "reserved field not zero",
    [VSA_TABLE_ERR_HEADER_VALUE] = "cost, tolerance or max_error NaN, infinite or out of range",
    [VSA_TABLE_ERR_CHANNEL_META] = "channel kind, unit or joint not as specified",
    [VSA_TABLE_ERR_WINDING] = "channel winding out of range",
    [VSA_TABLE_ERR_SCALE] = "slope shift out of range",
    [VSA_TABLE_ERR_LIMITS] = "position limits absurd or empty",
    [VSA_TABLE_ERR_SPEED] = "max |dphi/du| absurd or below the winding's, or channel max_error bad",
    [VSA_TABLE_ERR_KNOT_PHASE] = "knot phases do not start at 0 or do not strictly increase",
    [VSA_TABLE_ERR_KNOT_POSITION] = "knot position outside the channel's limits",
    [VSA_TABLE_ERR_KNOT_SLOPE] = "knot slope beyond the channel's max |dphi/du|",
    [VSA_TABLE_ERR_KNOT_CHAIN] = "knot positions do not meet a checkpoint or do not close the cycle",
    [VSA_TABLE_ERR_OLD_VERSION] = ("table format version 1 is no longer read: re-plan it (vsaplan plan) or "
                                   "rebuild it from its path.csv (vsatable build)"),
    [VSA_TABLE_ERR_SEGMENT] = "a segment moves more than 256 turns (beyond the evaluation's range)",
};

static const char *const status_id[VSA_TABLE_STATUS_COUNT] = {
    [VSA_TABLE_OK] = "OK",
    [VSA_TABLE_ERR_NULL] = "ERR_NULL",
    [VSA_TABLE_ERR_TRUNCATED] = "ERR_TRUNCATED",
    [VSA_TABLE_ERR_MAGIC] = "ERR_MAGIC",
    [VSA_TABLE_ERR_VERSION] = "ERR_VERSION",
    [VSA_TABLE_ERR_HEADER_SIZE] = "ERR_HEADER_SIZE",
    [VSA_TABLE_ERR_CHANNEL_COUNT] = "ERR_CHANNEL_COUNT",
    [VSA_TABLE_ERR_INTERP_KIND] = "ERR_INTERP_KIND",
    [VSA_TABLE_ERR_KNOT_COUNT] = "ERR_KNOT_COUNT",
    [VSA_TABLE_ERR_FILE_SIZE] = "ERR_FILE_SIZE",
    [VSA_TABLE_ERR_TRAILING] = "ERR_TRAILING",
    [VSA_TABLE_ERR_CRC] = "ERR_CRC",
    [VSA_TABLE_ERR_RESERVED] = "ERR_RESERVED",
    [VSA_TABLE_ERR_HEADER_VALUE] = "ERR_HEADER_VALUE",
    [VSA_TABLE_ERR_CHANNEL_META] = "ERR_CHANNEL_META",
    [VSA_TABLE_ERR_WINDING] = "ERR_WINDING",
    [VSA_TABLE_ERR_SCALE] = "ERR_SCALE",
    [VSA_TABLE_ERR_LIMITS] = "ERR_LIMITS",
    [VSA_TABLE_ERR_SPEED] = "ERR_SPEED",
    [VSA_TABLE_ERR_KNOT_PHASE] = "ERR_KNOT_PHASE",
    [VSA_TABLE_ERR_KNOT_POSITION] = "ERR_KNOT_POSITION",
    [VSA_TABLE_ERR_KNOT_SLOPE] = "ERR_KNOT_SLOPE",
    [VSA_TABLE_ERR_KNOT_CHAIN] = "ERR_KNOT_CHAIN",
    [VSA_TABLE_ERR_OLD_VERSION] = "ERR_OLD_VERSION",
    [VSA_TABLE_ERR_SEGMENT] = "ERR_SEGMENT",
};

const char *vsa_table_strerror(vsa_table_status status)
{
    if ((unsigned)status >= (unsigned)VSA_TABLE_STATUS_COUNT) return "unknown table status";
    return status_msg[status];
}

const char *vsa_table_status_name(vsa_table_status status)
{
    if ((unsigned)status >= (unsigned)VSA_TABLE_STATUS_COUNT) return "ERR_UNKNOWN";
    return status_id[status];
}

static const char *const channel_names[VSA_NUM_CHANNELS] = {"phi1", "phi2", "phi3", "phi4", "phi5", "phi6"};

const char *vsa_table_channel_name(unsigned c) { return (c < VSA_NUM_CHANNELS) ? channel_names[c] : "?"; }

/* ---- the decoding rule (TABLE_FORMAT.md "Knot values") ----------------- */

/* Q0.16 phase of knot i; i == n is the end of the cycle, 2^16. */
static uint32_t phase16(const vsa_table *t, uint32_t i)
{
    return (i >= t->knot_count) ? 0x10000u : (uint32_t)vsa_table_le16(t->phases + VSA_TABLE_PHASE_SIZE * i);
}

static const uint8_t *record(const vsa_table *t, uint32_t i)
{
    return t->knots + (size_t)i * VSA_TABLE_KNOT_RECORD_SIZE;
}

int64_t vsa_table_slope_counts(int32_t winding, int32_t stored, unsigned shift)
{
    return (int64_t)winding * VSA_POS_PER_TURN + (int64_t)stored * ((int64_t)1 << shift);
}

int64_t vsa_table_prediction(uint32_t h16, int64_t m0, int64_t m1)
{
    return vsa_floor_shift64((int64_t)h16 * (m0 + m1) + ((int64_t)1 << 16), 17u);
}

int32_t vsa_table_slope(const vsa_table *t, uint32_t i, unsigned c)
{
    const vsa_channel_info *ci = &t->ch[c];
    /* |s 2^e| <= 2^31 and |k 2^20| <= 2^24: clamped only before the reader's range check */
    const int64_t m = vsa_table_slope_counts(ci->winding, vsa_table_le16s(record(t, i) + 2u * c), ci->slope_shift);
    return (int32_t)(m > INT32_MAX ? INT32_MAX : (m < INT32_MIN ? INT32_MIN : m));
}

int64_t vsa_table_next_position(const vsa_table *t, uint32_t i, unsigned c, int64_t p)
{
    const uint32_t n = t->knot_count, j = (i + 1u < n) ? i + 1u : 0u;
    const int64_t pred = vsa_table_prediction(phase16(t, i + 1u) - phase16(t, i), vsa_table_slope(t, i, c),
                                              vsa_table_slope(t, j, c));
    return p + pred + vsa_table_le16s(record(t, i) + 2u * (VSA_NUM_CHANNELS + c));
}

static int64_t checkpoint(const vsa_table *t, uint32_t k, unsigned c)
{
    return vsa_table_le32s(t->checkpoints + (size_t)k * VSA_TABLE_CHECKPOINT_SIZE + 4u * c);
}

void vsa_table_segment_decode(const vsa_table *t, uint32_t i, const int32_t p[VSA_NUM_CHANNELS],
                              int32_t m0[VSA_NUM_CHANNELS], int32_t m1[VSA_NUM_CHANNELS],
                              int32_t p1[VSA_NUM_CHANNELS])
{
    const uint32_t n = t->knot_count, j = (i + 1u < n) ? i + 1u : 0u;
    const uint32_t h16 = phase16(t, i + 1u) - phase16(t, i);
    const uint8_t *ri = record(t, i), *rj = record(t, j);
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        const vsa_channel_info *ci = &t->ch[c];
        m0[c] = (int32_t)vsa_table_slope_counts(ci->winding, vsa_table_le16s(ri + 2u * c), ci->slope_shift);
        m1[c] = (int32_t)vsa_table_slope_counts(ci->winding, vsa_table_le16s(rj + 2u * c), ci->slope_shift);
        p1[c] = p[c] + (int32_t)vsa_table_prediction(h16, m0[c], m1[c]) + vsa_table_le16s(ri + 2u * (VSA_NUM_CHANNELS + c));
    }
}

void vsa_table_positions(const vsa_table *t, uint32_t i, int32_t p[VSA_NUM_CHANNELS])
{
    if (t == NULL || t->knots == NULL || i > t->knot_count) {
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) p[c] = 0;
        return;
    }
    /* the closing position is decoded from the last checkpoint like any other */
    const uint32_t k = (i == t->knot_count ? i - 1u : i) / VSA_TABLE_CHECKPOINT_KNOTS;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) p[c] = (int32_t)checkpoint(t, k, c);
    for (uint32_t j = k * VSA_TABLE_CHECKPOINT_KNOTS; j < i; j++) {
        int32_t m0[VSA_NUM_CHANNELS], m1[VSA_NUM_CHANNELS];
        vsa_table_segment_decode(t, j, p, m0, m1, p); /* validated: within the limits */
    }
}

uint32_t vsa_table_knot_phase(const vsa_table *t, uint32_t i)
{
    if (t == NULL || t->phases == NULL || i >= t->knot_count) return 0u;
    return phase16(t, i) << 16;
}

uint32_t vsa_table_segment_length(const vsa_table *t, uint32_t i)
{
    if (t == NULL || t->phases == NULL || i >= t->knot_count) return 0u;
    return (phase16(t, i + 1u) - phase16(t, i)) << 16; /* < 2^32: knot 0 is at 0 and n >= 4 */
}

/* ---- validation ------------------------------------------------------- */

static void zero_table(vsa_table *t)
{
    uint8_t *p = (uint8_t *)t;
    for (size_t i = 0; i < sizeof *t; i++) p[i] = 0u;
}

VSA_COLD static vsa_table_status fail_at(vsa_table *t, vsa_table_diag *diag, vsa_table_status s, uint32_t offset,
                                         int32_t channel, int32_t knot)
{
    if (t != NULL) zero_table(t);
    if (diag != NULL) {
        diag->status = s;
        diag->offset = offset;
        diag->channel = channel;
        diag->knot = knot;
    }
    return s;
}

/* The failures of the header, with no channel or knot to name: four arguments,
 * all in registers, at each of their many call sites (flash on the MCU). */
VSA_COLD static vsa_table_status fail(vsa_table *t, vsa_table_diag *diag, vsa_table_status s, uint32_t offset)
{
    return fail_at(t, diag, s, offset, -1, -1);
}

#define FAIL(s, off) return fail(t, diag, (s), (uint32_t)(off))
#define FAIL_CH(s, off, c) return fail_at(t, diag, (s), (uint32_t)(off), (int32_t)(c), -1)
#define FAIL_KN(s, off, c, k) return fail_at(t, diag, (s), (uint32_t)(off), (int32_t)(c), (int32_t)(k))

/* A binary32 field x with 0 <= x <= hi (lo_open: 0 < x); NaN fails every
 * comparison. One copy for its three fields (VSA_COLD). */
VSA_COLD static int f32_in(float x, int lo_open, float hi)
{
    return vsa_finite_f32(x) && (lo_open ? x > 0.0f : x >= 0.0f) && x <= hi;
}

/* The bits of 1e300, the largest |cost| accepted. */
#define COST_LIMIT_BITS UINT64_C(0x7E37E43C8800759C)

/* Channel descriptor c into *ci; returns OK or the status, *off the field. */
static vsa_table_status read_channel(const uint8_t *b, uint32_t c, vsa_channel_info *ci, uint32_t *off)
{
    const uint32_t o = VSA_TABLE_FILE_HEADER_SIZE + c * VSA_TABLE_CHANNEL_DESC_SIZE;
    const uint8_t *d = b + o;
    ci->kind = d[VSA_COFF_KIND];
    const uint8_t want_kind = (c < VSA_NUM_JOINTS) ? (uint8_t)VSA_CHANNEL_PRIMARY_ANGLE : (uint8_t)VSA_CHANNEL_VSA_POSITION;
    *off = o + VSA_COFF_KIND;
    if (ci->kind != want_kind) return VSA_TABLE_ERR_CHANNEL_META;
    ci->unit = d[VSA_COFF_UNIT];
    *off = o + VSA_COFF_UNIT;
    if (ci->unit != (uint8_t)VSA_UNIT_COUNT) return VSA_TABLE_ERR_CHANNEL_META;
    ci->joint = d[VSA_COFF_JOINT];
    *off = o + VSA_COFF_JOINT;
    if (ci->joint != (uint8_t)(c % VSA_NUM_JOINTS + 1u)) return VSA_TABLE_ERR_CHANNEL_META;
    ci->slope_shift = d[VSA_COFF_SLOPE_SHIFT];
    *off = o + VSA_COFF_SLOPE_SHIFT;
    if (ci->slope_shift > VSA_TABLE_MAX_SLOPE_SHIFT) return VSA_TABLE_ERR_SCALE;
    ci->winding = vsa_table_le16s(d + VSA_COFF_WINDING);
    *off = o + VSA_COFF_WINDING;
    if (ci->winding > VSA_MAX_WINDING || ci->winding < -VSA_MAX_WINDING) return VSA_TABLE_ERR_WINDING;
    *off = o + VSA_COFF_RESERVED;
    if (vsa_table_le16(d + VSA_COFF_RESERVED) != 0u) return VSA_TABLE_ERR_RESERVED;
    ci->lim_min = vsa_table_le32s(d + VSA_COFF_POS_MIN);
    ci->lim_max = vsa_table_le32s(d + VSA_COFF_POS_MAX);
    *off = o + VSA_COFF_POS_MIN;
    if (ci->lim_min < -VSA_MAX_ABS_POS_COUNTS || ci->lim_min > VSA_MAX_ABS_POS_COUNTS) return VSA_TABLE_ERR_LIMITS;
    *off = o + VSA_COFF_POS_MAX;
    if (ci->lim_max < -VSA_MAX_ABS_POS_COUNTS || ci->lim_max > VSA_MAX_ABS_POS_COUNTS || ci->lim_max <= ci->lim_min)
        return VSA_TABLE_ERR_LIMITS;
    ci->max_slope = vsa_table_le32(d + VSA_COFF_MAX_SLOPE);
    *off = o + VSA_COFF_MAX_SLOPE;
    if (ci->max_slope > VSA_MAX_SLOPE_COUNTS) return VSA_TABLE_ERR_SPEED;
    /* A winding channel must move: k turns per unit phase on average (mean value theorem). */
    if ((uint64_t)ci->max_slope < (uint64_t)vsa_abs64(ci->winding) * (uint64_t)VSA_POS_PER_TURN)
        return VSA_TABLE_ERR_SPEED;
    ci->max_error = vsa_table_le_f32(d + VSA_COFF_MAX_ERROR);
    *off = o + VSA_COFF_MAX_ERROR;
    if (!f32_in(ci->max_error, 0, 1.0f)) return VSA_TABLE_ERR_SPEED;
    return VSA_TABLE_OK;
}

vsa_table_status vsa_table_open(vsa_table *t, const void *buffer, size_t len, vsa_table_diag *diag)
{
    const uint8_t *b = (const uint8_t *)buffer;
    if (t == NULL || b == NULL) FAIL(VSA_TABLE_ERR_NULL, 0);

    /* Structural fields, each read only after the length covers it. */
    if (len < 8u) FAIL(VSA_TABLE_ERR_TRUNCATED, len);
    const char *magic = VSA_TABLE_MAGIC;
    for (unsigned i = 0; i < 8u; i++)
        if (b[i] != (uint8_t)magic[i]) FAIL(VSA_TABLE_ERR_MAGIC, VSA_TOFF_MAGIC);
    if (len < VSA_TOFF_VERSION + 2u) FAIL(VSA_TABLE_ERR_TRUNCATED, len);
    const uint16_t version = vsa_table_le16(b + VSA_TOFF_VERSION);
    if (version == 1u) FAIL(VSA_TABLE_ERR_OLD_VERSION, VSA_TOFF_VERSION);
    if (version != VSA_TABLE_VERSION) FAIL(VSA_TABLE_ERR_VERSION, VSA_TOFF_VERSION);
    if (len < VSA_TOFF_HEADER_SIZE + 2u) FAIL(VSA_TABLE_ERR_TRUNCATED, len);
    if (vsa_table_le16(b + VSA_TOFF_HEADER_SIZE) != VSA_TABLE_HEADER_SIZE)
        FAIL(VSA_TABLE_ERR_HEADER_SIZE, VSA_TOFF_HEADER_SIZE);
    if (len < VSA_TOFF_CHANNEL_COUNT + 2u) FAIL(VSA_TABLE_ERR_TRUNCATED, len);
    if (vsa_table_le16(b + VSA_TOFF_CHANNEL_COUNT) != VSA_NUM_CHANNELS)
        FAIL(VSA_TABLE_ERR_CHANNEL_COUNT, VSA_TOFF_CHANNEL_COUNT);
    if (len < VSA_TOFF_INTERP + 2u) FAIL(VSA_TABLE_ERR_TRUNCATED, len);
    if (vsa_table_le16(b + VSA_TOFF_INTERP) != (uint16_t)VSA_INTERP_HERMITE_C1_PERIODIC)
        FAIL(VSA_TABLE_ERR_INTERP_KIND, VSA_TOFF_INTERP);
    if (len < VSA_TOFF_KNOT_COUNT + 4u) FAIL(VSA_TABLE_ERR_TRUNCATED, len);
    const uint32_t n = vsa_table_le32(b + VSA_TOFF_KNOT_COUNT);
    if (n < VSA_MIN_KNOTS || n > VSA_MAX_KNOTS) FAIL(VSA_TABLE_ERR_KNOT_COUNT, VSA_TOFF_KNOT_COUNT);
    if (len < VSA_TOFF_FILE_SIZE + 4u) FAIL(VSA_TABLE_ERR_TRUNCATED, len);
    const uint32_t file_size = vsa_table_le32(b + VSA_TOFF_FILE_SIZE);
    if (file_size != VSA_TABLE_FILE_SIZE(n)) FAIL(VSA_TABLE_ERR_FILE_SIZE, VSA_TOFF_FILE_SIZE);
    if (len < file_size) FAIL(VSA_TABLE_ERR_TRUNCATED, len);
    if (len > file_size) FAIL(VSA_TABLE_ERR_TRAILING, file_size);

    /* Integrity of everything else. */
    const uint32_t body = file_size - VSA_TABLE_CRC_SIZE;
    const uint32_t crc = vsa_crc32(b, body);
    if (crc != vsa_table_le32(b + body)) FAIL(VSA_TABLE_ERR_CRC, body);

    /* Header values: range checks on bit patterns and binary32 only. */
    const uint64_t cost_bits = vsa_table_le64(b + VSA_TOFF_COST);
    if (!vsa_finite_f64_bits(cost_bits) || !vsa_f64_bits_abs_le(cost_bits, COST_LIMIT_BITS))
        FAIL(VSA_TABLE_ERR_HEADER_VALUE, VSA_TOFF_COST);
    const float tol = vsa_table_le_f32(b + VSA_TOFF_TOLERANCE), maxerr = vsa_table_le_f32(b + VSA_TOFF_MAX_ERROR);
    if (!f32_in(tol, 1, 1.0f)) FAIL(VSA_TABLE_ERR_HEADER_VALUE, VSA_TOFF_TOLERANCE);
    if (!f32_in(maxerr, 0, 1.0f)) FAIL(VSA_TABLE_ERR_HEADER_VALUE, VSA_TOFF_MAX_ERROR);

    vsa_table tmp;
    zero_table(&tmp);
    for (uint32_t c = 0; c < VSA_NUM_CHANNELS; c++) {
        uint32_t off = 0u;
        const vsa_table_status s = read_channel(b, c, &tmp.ch[c], &off);
        if (s != VSA_TABLE_OK) FAIL_CH(s, off, c);
    }
    tmp.buf = b;
    tmp.size = file_size;
    tmp.knot_count = n;
    tmp.phases = b + VSA_TABLE_PHASES_OFFSET;
    tmp.checkpoints = b + VSA_TABLE_CHECKPOINTS_OFFSET(n);
    tmp.knots = b + VSA_TABLE_KNOTS_OFFSET(n);

    for (uint32_t i = 0; i < n; i++) {
        const uint32_t u = phase16(&tmp, i);
        if ((i == 0u && u != 0u) || (i > 0u && u <= phase16(&tmp, i - 1u)))
            FAIL_KN(VSA_TABLE_ERR_KNOT_PHASE, VSA_TABLE_PHASES_OFFSET + VSA_TABLE_PHASE_SIZE * i, -1, i);
    }
    const uint32_t ko = VSA_TABLE_KNOTS_OFFSET(n);
    for (uint32_t i = 0; i < n; i++)
        for (uint32_t c = 0; c < VSA_NUM_CHANNELS; c++) {
            const int64_t m = vsa_abs64(vsa_table_slope(&tmp, i, c));
            if (m > (int64_t)tmp.ch[c].max_slope + ((int64_t)1 << tmp.ch[c].slope_shift))
                FAIL_KN(VSA_TABLE_ERR_KNOT_SLOPE, ko + VSA_TABLE_KNOT_RECORD_SIZE * i + 2u * c, c, i);
        }
    /* The position chain: from each checkpoint, every decoded P_i within the
     * limits, meeting the next checkpoint, and the last step closing onto
     * P_0 + k turns. In int32, which the checks already made prove enough:
     * every |M_i| <= max_slope + 2^slope_shift <= 2^30 + 2^16 (the slope
     * loop above), so h16 |M| (h16 <= 2^16) is a 32 x 32-bit product, and
     * once both are within 2^45 the prediction of vsa_table_prediction() is
     * within (2^46 + 2^16) / 2^17 <= 2^29 + 1; P_i is within the limits,
     * |P_i| <= 2^30 (read_channel), when P_i+1 is computed, so
     * |P_i+1| <= 2^30 + 2^29 + 1 + 2^15 < 2^31, and P_i+1 - P_i too; the
     * closing P_0 + k 2^20 with |k| <= VSA_MAX_WINDING <= 1000 (vsa_config.h)
     * is below 2^30 + 1000 2^20 < 2^31. */
    const uint32_t co = VSA_TABLE_CHECKPOINTS_OFFSET(n);
    for (uint32_t c = 0; c < VSA_NUM_CHANNELS; c++) {
        const vsa_channel_info *ci = &tmp.ch[c];
        const int32_t p0 = (int32_t)checkpoint(&tmp, 0u, c);
        int32_t p = p0;
        int32_t m_next = vsa_table_slope(&tmp, 0u, c); /* M_i, carried to the next segment */
        for (uint32_t i = 0; i < n; i++) {
            if (i % VSA_TABLE_CHECKPOINT_KNOTS == 0u) {
                const uint32_t k = i / VSA_TABLE_CHECKPOINT_KNOTS;
                if (checkpoint(&tmp, k, c) != p)
                    FAIL_KN(VSA_TABLE_ERR_KNOT_CHAIN, co + VSA_TABLE_CHECKPOINT_SIZE * k + 4u * c, c, i);
            }
            if (p < ci->lim_min || p > ci->lim_max) {
                /* the field that produced P_i: its checkpoint, or the residual before it */
                const uint32_t at = (i % VSA_TABLE_CHECKPOINT_KNOTS == 0u)
                                        ? co + VSA_TABLE_CHECKPOINT_SIZE * (i / VSA_TABLE_CHECKPOINT_KNOTS) + 4u * c
                                        : ko + VSA_TABLE_KNOT_RECORD_SIZE * (i - 1u) + 2u * (VSA_NUM_CHANNELS + c);
                FAIL_KN(VSA_TABLE_ERR_KNOT_POSITION, at, c, i);
            }
            /* vsa_table_next_position's rule, with the slopes read once each */
            const uint32_t h16 = phase16(&tmp, i + 1u) - phase16(&tmp, i);
            const int32_t m0 = m_next;
            m_next = vsa_table_slope(&tmp, (i + 1u < n) ? i + 1u : 0u, c);
            /* the range of the cursor's evaluation: |x| < 2^29 (vsa_interp.c) */
            const uint32_t seg_at = ko + VSA_TABLE_KNOT_RECORD_SIZE * i + 2u * (VSA_NUM_CHANNELS + c);
            if ((uint64_t)h16 * vsa_abs32u(m0) > (UINT64_C(1) << 45) ||
                (uint64_t)h16 * vsa_abs32u(m_next) > (UINT64_C(1) << 45))
                FAIL_KN(VSA_TABLE_ERR_SEGMENT, seg_at, c, i);
            const int32_t d = (int32_t)vsa_table_prediction(h16, m0, m_next) +
                              vsa_table_le16s(record(&tmp, i) + 2u * (VSA_NUM_CHANNELS + c));
            if (vsa_abs32u(d) > (UINT32_C(1) << 28)) FAIL_KN(VSA_TABLE_ERR_SEGMENT, seg_at, c, i);
            p += d;
        }
        if (p != p0 + ci->winding * (int32_t)VSA_POS_PER_TURN)
            FAIL_KN(VSA_TABLE_ERR_KNOT_CHAIN, ko + VSA_TABLE_KNOT_RECORD_SIZE * (n - 1u) + 2u * (VSA_NUM_CHANNELS + c),
                    c, n - 1u);
        /* the cycle's end, P_0 + k turns, is an in-cycle value too */
        if (p < ci->lim_min || p > ci->lim_max) FAIL_KN(VSA_TABLE_ERR_KNOT_POSITION, co + 4u * c, c, 0);
    }

    /* Uniform-cell index for the segment search (see VSA_INDEX_BITS). */
    {
        uint32_t seg = 0u;
        for (uint32_t cell = 0; cell <= (1u << VSA_INDEX_BITS); cell++) {
            const uint32_t start = cell << (16 - VSA_INDEX_BITS);
            while (seg + 1u < n && phase16(&tmp, seg + 1u) <= start) seg++;
            tmp.index[cell] = (uint16_t)(seg > 0xFFFFu ? 0xFFFFu : seg);
        }
    }
    tmp.version = VSA_TABLE_VERSION;
    tmp.interp = (uint16_t)VSA_INTERP_HERMITE_C1_PERIODIC;
    tmp.task_hash = vsa_table_le64(b + VSA_TOFF_TASK_HASH);
    tmp.cost = vsa_table_le_f64(b + VSA_TOFF_COST);
    tmp.tolerance = tol;
    tmp.max_error = maxerr;
    tmp.crc = crc;
#if VSA_DOUBLE_VIEW
    for (uint32_t c = 0; c < VSA_NUM_CHANNELS; c++) {
        vsa_channel_info *ci = &tmp.ch[c];
        ci->pos_min = (double)ci->lim_min * VSA_RAD_PER_COUNT;
        ci->pos_max = (double)ci->lim_max * VSA_RAD_PER_COUNT;
        ci->max_abs_slope = (double)ci->max_slope * VSA_RAD_PER_COUNT;
    }
#endif
    *t = tmp;
    if (diag != NULL) {
        diag->status = VSA_TABLE_OK;
        diag->offset = 0u;
        diag->channel = -1;
        diag->knot = -1;
    }
    return VSA_TABLE_OK;
}
