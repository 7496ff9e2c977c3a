/* vsa_table.c -- table reader/validator; see vsa_table.h and TABLE_FORMAT.md. */
#include "vsa_table.h"

#include "vsa_crc32.h"

/* Bit-exact conversions between uint64 and double without memcpy or unions.
 * Deviation (MISRA 19.2 style): a union is used for type punning; C11 defines
 * reading another member as reinterpreting the bytes (6.5.2.3 fn 95). */
typedef union {
    uint64_t u;
    double d;
} vsa_pun64;

double vsa_le_f64(const uint8_t *p)
{
    vsa_pun64 x;
    x.u = vsa_le64(p);
    return x.d;
}

void vsa_put_le16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)(v >> 8);
}

void vsa_put_le32(uint8_t *p, uint32_t v)
{
    for (unsigned i = 0; i < 4u; i++) p[i] = (uint8_t)((v >> (8u * i)) & 0xFFu);
}

void vsa_put_le64(uint8_t *p, uint64_t v)
{
    for (unsigned i = 0; i < 8u; i++) p[i] = (uint8_t)((v >> (8u * i)) & 0xFFu);
}

void vsa_put_le_f64(uint8_t *p, double v)
{
    vsa_pun64 x;
    x.d = v;
    vsa_put_le64(p, x.u);
}

/* Finite test on the bit pattern (no <math.h>, no FP exceptions): exponent
 * not all ones. */
static int is_finite(double d)
{
    vsa_pun64 x;
    x.d = d;
    return ((x.u >> 52) & 0x7FFu) != 0x7FFu;
}

static double fabs_(double d) { return d < 0.0 ? -d : d; }

static const char *const status_msg[VSA_TABLE_STATUS_COUNT] = {
    [VSA_TABLE_OK] = "table valid",
    [VSA_TABLE_ERR_NULL] = "NULL table or buffer pointer",
    [VSA_TABLE_ERR_TRUNCATED] = "table truncated (buffer shorter than the header or than file_size)",
    [VSA_TABLE_ERR_MAGIC] = "not a lookup table (magic is not \"VSATABLE\")",
    [VSA_TABLE_ERR_VERSION] = "unsupported table format version",
    [VSA_TABLE_ERR_HEADER_SIZE] = "header_size is not 448",
    [VSA_TABLE_ERR_CHANNEL_COUNT] = "channel_count is not 6",
    [VSA_TABLE_ERR_INTERP_KIND] = "unknown interpolation kind",
    [VSA_TABLE_ERR_KNOT_COUNT] = "knot_count outside the supported range",
    [VSA_TABLE_ERR_FILE_SIZE] = "file_size disagrees with knot_count",
    [VSA_TABLE_ERR_TRAILING] = "trailing bytes after file_size",
    [VSA_TABLE_ERR_CRC] = "CRC-32 mismatch (table corrupt)",
    [VSA_TABLE_ERR_RESERVED] = "reserved field or flag not zero",
    [VSA_TABLE_ERR_HEADER_VALUE] = "cost, tolerance or max_error NaN, infinite or out of range",
    [VSA_TABLE_ERR_CHANNEL_META] = "channel name, kind, unit or joint not as specified",
    [VSA_TABLE_ERR_WINDING] = "channel winding out of range",
    [VSA_TABLE_ERR_SCALE] = "quantisation scale NaN, not positive or too coarse",
    [VSA_TABLE_ERR_LIMITS] = "position limits NaN, absurd or empty",
    [VSA_TABLE_ERR_SPEED] = "max |dphi/du| or channel max_error NaN, negative or absurd",
    [VSA_TABLE_ERR_KNOT_PHASE] = "knot phases do not start at 0 or do not strictly increase",
    [VSA_TABLE_ERR_KNOT_POSITION] = "knot position outside the channel's limits",
    [VSA_TABLE_ERR_KNOT_SLOPE] = "knot slope beyond the channel's max |dphi/du|",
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

static void zero_table(vsa_table *t)
{
    uint8_t *p = (uint8_t *)t;
    for (size_t i = 0; i < sizeof *t; i++) p[i] = 0u;
}

static vsa_table_status fail(vsa_table *t, vsa_table_diag *diag, vsa_table_status s, uint32_t offset,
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

#define FAIL(s, off) return fail(t, diag, (s), (uint32_t)(off), -1, -1)
#define FAIL_CH(s, off, c) return fail(t, diag, (s), (uint32_t)(off), (int32_t)(c), -1)
#define FAIL_KN(s, off, c, k) return fail(t, diag, (s), (uint32_t)(off), (int32_t)(c), (int32_t)(k))

static const char *const channel_names[VSA_NUM_CHANNELS] = {"phi1", "phi2", "phi3", "phi4", "phi5", "phi6"};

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
    if (vsa_le16(b + VSA_TOFF_VERSION) != VSA_TABLE_VERSION) FAIL(VSA_TABLE_ERR_VERSION, VSA_TOFF_VERSION);
    if (len < VSA_TOFF_HEADER_SIZE + 2u) FAIL(VSA_TABLE_ERR_TRUNCATED, len);
    if (vsa_le16(b + VSA_TOFF_HEADER_SIZE) != VSA_TABLE_HEADER_SIZE)
        FAIL(VSA_TABLE_ERR_HEADER_SIZE, VSA_TOFF_HEADER_SIZE);
    if (len < VSA_TOFF_CHANNEL_COUNT + 2u) FAIL(VSA_TABLE_ERR_TRUNCATED, len);
    if (vsa_le16(b + VSA_TOFF_CHANNEL_COUNT) != VSA_NUM_CHANNELS)
        FAIL(VSA_TABLE_ERR_CHANNEL_COUNT, VSA_TOFF_CHANNEL_COUNT);
    if (len < VSA_TOFF_INTERP + 2u) FAIL(VSA_TABLE_ERR_TRUNCATED, len);
    if (vsa_le16(b + VSA_TOFF_INTERP) != (uint16_t)VSA_INTERP_HERMITE_C1_PERIODIC)
        FAIL(VSA_TABLE_ERR_INTERP_KIND, VSA_TOFF_INTERP);
    if (len < VSA_TOFF_KNOT_COUNT + 4u) FAIL(VSA_TABLE_ERR_TRUNCATED, len);
    uint32_t n = vsa_le32(b + VSA_TOFF_KNOT_COUNT);
    if (n < VSA_MIN_KNOTS || n > VSA_MAX_KNOTS) FAIL(VSA_TABLE_ERR_KNOT_COUNT, VSA_TOFF_KNOT_COUNT);
    if (len < VSA_TOFF_FILE_SIZE + 4u) FAIL(VSA_TABLE_ERR_TRUNCATED, len);
    uint32_t file_size = vsa_le32(b + VSA_TOFF_FILE_SIZE);
    if (file_size != VSA_TABLE_FILE_SIZE(n)) FAIL(VSA_TABLE_ERR_FILE_SIZE, VSA_TOFF_FILE_SIZE);
    if (len < file_size) FAIL(VSA_TABLE_ERR_TRUNCATED, len);
    if (len > file_size) FAIL(VSA_TABLE_ERR_TRAILING, file_size);

    /* Integrity of everything else. */
    uint32_t body = file_size - VSA_TABLE_CRC_SIZE;
    uint32_t crc = vsa_crc32(b, body);
    if (crc != vsa_le32(b + body)) FAIL(VSA_TABLE_ERR_CRC, body);

    /* Values. */
    if (vsa_le32(b + VSA_TOFF_FLAGS) != 0u) FAIL(VSA_TABLE_ERR_RESERVED, VSA_TOFF_FLAGS);
    if (vsa_le32(b + VSA_TOFF_RESERVED) != 0u) FAIL(VSA_TABLE_ERR_RESERVED, VSA_TOFF_RESERVED);
    double cost = vsa_le_f64(b + VSA_TOFF_COST);
    double tol = vsa_le_f64(b + VSA_TOFF_TOLERANCE);
    double maxerr = vsa_le_f64(b + VSA_TOFF_MAX_ERROR);
    if (!is_finite(cost) || fabs_(cost) > 1e300) FAIL(VSA_TABLE_ERR_HEADER_VALUE, VSA_TOFF_COST);
    if (!is_finite(tol) || !(tol > 0.0) || tol > 1.0) FAIL(VSA_TABLE_ERR_HEADER_VALUE, VSA_TOFF_TOLERANCE);
    if (!is_finite(maxerr) || !(maxerr >= 0.0) || maxerr > 1.0)
        FAIL(VSA_TABLE_ERR_HEADER_VALUE, VSA_TOFF_MAX_ERROR);

    vsa_table tmp;
    zero_table(&tmp);
    for (uint32_t c = 0; c < VSA_NUM_CHANNELS; c++) {
        const uint32_t o = VSA_TABLE_FILE_HEADER_SIZE + c * VSA_TABLE_CHANNEL_DESC_SIZE;
        const uint8_t *d = b + o;
        vsa_channel_info *ci = &tmp.ch[c];
        /* name: exactly "phiN" then NUL padding */
        for (unsigned i = 0; i < 8u; i++) {
            char want = (i < 4u) ? channel_names[c][i] : '\0';
            if (d[VSA_COFF_NAME + i] != (uint8_t)want) FAIL_CH(VSA_TABLE_ERR_CHANNEL_META, o + VSA_COFF_NAME + i, c);
            ci->name[i] = want;
        }
        ci->name[8] = '\0';
        ci->kind = d[VSA_COFF_KIND];
        uint8_t want_kind = (c < VSA_NUM_JOINTS) ? (uint8_t)VSA_CHANNEL_PRIMARY_ANGLE : (uint8_t)VSA_CHANNEL_VSA_POSITION;
        if (ci->kind != want_kind) FAIL_CH(VSA_TABLE_ERR_CHANNEL_META, o + VSA_COFF_KIND, c);
        ci->unit = d[VSA_COFF_UNIT];
        if (ci->unit != (uint8_t)VSA_UNIT_RAD) FAIL_CH(VSA_TABLE_ERR_CHANNEL_META, o + VSA_COFF_UNIT, c);
        ci->joint = d[VSA_COFF_JOINT];
        if (ci->joint != (uint8_t)(c % VSA_NUM_JOINTS + 1u)) FAIL_CH(VSA_TABLE_ERR_CHANNEL_META, o + VSA_COFF_JOINT, c);
        if (d[VSA_COFF_RESERVED] != 0u) FAIL_CH(VSA_TABLE_ERR_RESERVED, o + VSA_COFF_RESERVED, c);
        ci->winding = vsa_le32s(d + VSA_COFF_WINDING);
        if (ci->winding > VSA_MAX_WINDING || ci->winding < -VSA_MAX_WINDING)
            FAIL_CH(VSA_TABLE_ERR_WINDING, o + VSA_COFF_WINDING, c);
        ci->pos_scale = vsa_le_f64(d + VSA_COFF_POS_SCALE);
        if (!is_finite(ci->pos_scale) || !(ci->pos_scale > 1e-15) || ci->pos_scale > VSA_MAX_POS_SCALE)
            FAIL_CH(VSA_TABLE_ERR_SCALE, o + VSA_COFF_POS_SCALE, c);
        ci->slope_scale = vsa_le_f64(d + VSA_COFF_SLOPE_SCALE);
        if (!is_finite(ci->slope_scale) || !(ci->slope_scale > 1e-15) || ci->slope_scale > 1e-3)
            FAIL_CH(VSA_TABLE_ERR_SCALE, o + VSA_COFF_SLOPE_SCALE, c);
        ci->pos_min = vsa_le_f64(d + VSA_COFF_POS_MIN);
        ci->pos_max = vsa_le_f64(d + VSA_COFF_POS_MAX);
        if (!is_finite(ci->pos_min) || fabs_(ci->pos_min) > VSA_MAX_ABS_POSITION)
            FAIL_CH(VSA_TABLE_ERR_LIMITS, o + VSA_COFF_POS_MIN, c);
        if (!is_finite(ci->pos_max) || fabs_(ci->pos_max) > VSA_MAX_ABS_POSITION || !(ci->pos_max > ci->pos_min))
            FAIL_CH(VSA_TABLE_ERR_LIMITS, o + VSA_COFF_POS_MAX, c);
        ci->max_abs_slope = vsa_le_f64(d + VSA_COFF_MAX_SLOPE);
        if (!is_finite(ci->max_abs_slope) || !(ci->max_abs_slope >= 0.0) || ci->max_abs_slope > VSA_MAX_ABS_SLOPE)
            FAIL_CH(VSA_TABLE_ERR_SPEED, o + VSA_COFF_MAX_SLOPE, c);
        /* A winding channel must move: 2*pi*|k| <= max|dphi/du| (mean value theorem). */
        if (ci->winding != 0 && ci->max_abs_slope < 6.283185307179586 * fabs_((double)ci->winding) * (1.0 - 1e-9))
            FAIL_CH(VSA_TABLE_ERR_SPEED, o + VSA_COFF_MAX_SLOPE, c);
        ci->max_error = vsa_le_f64(d + VSA_COFF_MAX_ERROR);
        if (!is_finite(ci->max_error) || !(ci->max_error >= 0.0) || ci->max_error > 1.0)
            FAIL_CH(VSA_TABLE_ERR_SPEED, o + VSA_COFF_MAX_ERROR, c);
    }

    const uint8_t *ph = b + VSA_TABLE_HEADER_SIZE;
    const uint8_t *kn = ph + 4u * n;
    uint32_t prev = 0u;
    for (uint32_t i = 0; i < n; i++) {
        uint32_t u = vsa_le32(ph + 4u * i);
        if ((i == 0u && u != 0u) || (i > 0u && u <= prev))
            FAIL_KN(VSA_TABLE_ERR_KNOT_PHASE, VSA_TABLE_HEADER_SIZE + 4u * i, -1, i);
        prev = u;
    }
    for (uint32_t i = 0; i < n; i++) {
        const uint8_t *r = kn + (size_t)i * VSA_TABLE_KNOT_RECORD_SIZE;
        uint32_t ro = VSA_TABLE_HEADER_SIZE + 4u * n + i * VSA_TABLE_KNOT_RECORD_SIZE;
        for (uint32_t c = 0; c < VSA_NUM_CHANNELS; c++) {
            const vsa_channel_info *ci = &tmp.ch[c];
            double p = (double)vsa_le32s(r + 4u * c) * ci->pos_scale;
            if (!(p >= ci->pos_min && p <= ci->pos_max)) FAIL_KN(VSA_TABLE_ERR_KNOT_POSITION, ro + 4u * c, c, i);
            double m = (double)vsa_le32s(r + 4u * (VSA_NUM_CHANNELS + c)) * ci->slope_scale;
            if (fabs_(m) > ci->max_abs_slope * (1.0 + 1e-9) + ci->slope_scale)
                FAIL_KN(VSA_TABLE_ERR_KNOT_SLOPE, ro + 4u * (VSA_NUM_CHANNELS + c), c, i);
        }
    }
    /* The closing knot p_0 + 2*pi*k must lie within the limits too. */
    for (uint32_t c = 0; c < VSA_NUM_CHANNELS; c++) {
        const vsa_channel_info *ci = &tmp.ch[c];
        double p = (double)vsa_le32s(kn + 4u * c) * ci->pos_scale + 6.283185307179586 * (double)ci->winding;
        if (!(p >= ci->pos_min && p <= ci->pos_max))
            FAIL_KN(VSA_TABLE_ERR_KNOT_POSITION, VSA_TABLE_HEADER_SIZE + 4u * n + 4u * c, c, 0);
    }

    /* Uniform-cell index for the segment search (see VSA_INDEX_BITS). */
    {
        uint32_t seg = 0u;
        for (uint32_t c = 0; c <= (1u << VSA_INDEX_BITS); c++) {
            uint64_t start = (uint64_t)c << (32 - VSA_INDEX_BITS);
            while (seg + 1u < n && (uint64_t)vsa_le32(ph + 4u * (seg + 1u)) <= start) seg++;
            tmp.index[c] = (uint16_t)(seg > 0xFFFFu ? 0xFFFFu : seg);
        }
    }
    tmp.buf = b;
    tmp.size = file_size;
    tmp.knot_count = n;
    tmp.version = VSA_TABLE_VERSION;
    tmp.interp = (uint16_t)VSA_INTERP_HERMITE_C1_PERIODIC;
    tmp.task_hash = vsa_le64(b + VSA_TOFF_TASK_HASH);
    tmp.cost = cost;
    tmp.tolerance = tol;
    tmp.max_error = maxerr;
    tmp.crc = crc;
    tmp.phases = ph;
    tmp.knots = kn;
    *t = tmp;
    if (diag != NULL) {
        diag->status = VSA_TABLE_OK;
        diag->offset = 0u;
        diag->channel = -1;
        diag->knot = -1;
    }
    return VSA_TABLE_OK;
}

uint32_t vsa_table_knot_phase(const vsa_table *t, uint32_t i)
{
    if (t == NULL || t->phases == NULL || i >= t->knot_count) return 0u;
    return vsa_le32(t->phases + 4u * i);
}

void vsa_table_knot(const vsa_table *t, uint32_t i, uint32_t c, double *pos, double *slope)
{
    double p = 0.0, m = 0.0;
    if (t != NULL && t->knots != NULL && i < t->knot_count && c < VSA_NUM_CHANNELS) {
        const uint8_t *r = t->knots + (size_t)i * VSA_TABLE_KNOT_RECORD_SIZE;
        p = (double)vsa_le32s(r + 4u * c) * t->ch[c].pos_scale;
        m = (double)vsa_le32s(r + 4u * (VSA_NUM_CHANNELS + c)) * t->ch[c].slope_scale;
    }
    if (pos != NULL) *pos = p;
    if (slope != NULL) *slope = m;
}
