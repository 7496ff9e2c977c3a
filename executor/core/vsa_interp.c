/* vsa_interp.c -- periodic C1 cubic Hermite evaluation; see vsa_interp.h. */
#include "vsa_interp.h"

#define TWO_POW_32 4294967296.0
#define TWO_POW_64 18446744073709551616.0

uint32_t vsa_table_segment(const vsa_table *t, uint32_t phase32)
{
    /* Invariant: phase[lo] <= phase32 < phase[hi] (phase[n] taken as 2^32).
     * The cell index bounds both: every knot in between lies in this cell.
     * The loop halves hi - lo, so it runs at most ceil(log2(VSA_MAX_KNOTS))
     * times, and about log2(knots per cell) + 1 times in practice. */
    const uint32_t cell = (VSA_INDEX_BITS > 0) ? (phase32 >> (32 - VSA_INDEX_BITS)) : 0u;
    uint32_t lo = t->index[cell];
    uint32_t hi = (uint32_t)t->index[cell + 1u] + 1u;
    if (hi > t->knot_count) hi = t->knot_count;
    while (hi - lo > 1u) {
        uint32_t mid = lo + (hi - lo) / 2u;
        if (vsa_le32(t->phases + 4u * mid) <= phase32)
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

void vsa_table_eval_q64(const vsa_table *t, uint64_t q, double pos[VSA_NUM_CHANNELS], double dpos[VSA_NUM_CHANNELS])
{
    const uint32_t n = t->knot_count;
    const uint32_t i = vsa_table_segment(t, (uint32_t)(q >> 32));
    const uint32_t j = (i + 1u < n) ? i + 1u : 0u;
    const uint64_t u0 = (uint64_t)vsa_le32(t->phases + 4u * i) << 32;
    /* Segment length in Q0.64; for the last segment it runs to 2^64 (wraps to 0). */
    const uint64_t u1 = (j == 0u) ? 0u : ((uint64_t)vsa_le32(t->phases + 4u * j) << 32);
    const uint64_t hq = u1 - u0; /* modular: exact for the closing segment too */
    const double h = (double)hq / TWO_POW_64;
    const double inv_h = 1.0 / h;
    const double tt = (double)(q - u0) / (double)hq;
    const double t2 = tt * tt, t3 = t2 * tt;
    const double h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
    const double h10 = t3 - 2.0 * t2 + tt;
    const double h01 = -2.0 * t3 + 3.0 * t2;
    const double h11 = t3 - t2;
    /* derivatives with respect to t */
    const double d00 = 6.0 * t2 - 6.0 * tt;
    const double d10 = 3.0 * t2 - 4.0 * tt + 1.0;
    const double d01 = -d00;
    const double d11 = 3.0 * t2 - 2.0 * tt;
    const uint8_t *ri = t->knots + (size_t)i * VSA_TABLE_KNOT_RECORD_SIZE;
    const uint8_t *rj = t->knots + (size_t)j * VSA_TABLE_KNOT_RECORD_SIZE;
    for (uint32_t c = 0; c < VSA_NUM_CHANNELS; c++) {
        const double ps = t->ch[c].pos_scale, ms = t->ch[c].slope_scale;
        const double p0 = (double)vsa_le32s(ri + 4u * c) * ps;
        double p1 = (double)vsa_le32s(rj + 4u * c) * ps;
        if (j == 0u) p1 += VSA_TWO_PI * (double)t->ch[c].winding;
        const double m0 = (double)vsa_le32s(ri + 4u * (VSA_NUM_CHANNELS + c)) * ms * h;
        const double m1 = (double)vsa_le32s(rj + 4u * (VSA_NUM_CHANNELS + c)) * ms * h;
        if (pos != NULL) pos[c] = h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1;
        if (dpos != NULL) dpos[c] = (d00 * p0 + d10 * m0 + d01 * p1 + d11 * m1) * inv_h;
    }
}

uint64_t vsa_phase_from_double(double u)
{
    if (!(u == u) || u > 1e15 || u < -1e15) return 0u; /* NaN or absurd */
    /* reduce into [0,1) without libm: subtract the integer part */
    long long ip = (long long)u;
    double f = u - (double)ip;
    if (f < 0.0) f += 1.0;
    if (!(f < 1.0)) f = 0.0;
    double s = f * TWO_POW_64;
    if (s >= TWO_POW_64) return 0u;
    return (uint64_t)s;
}

void vsa_table_eval(const vsa_table *t, double u, double pos[VSA_NUM_CHANNELS], double dpos[VSA_NUM_CHANNELS])
{
    vsa_table_eval_q64(t, vsa_phase_from_double(u), pos, dpos);
}

int vsa_table_compatible(const vsa_table *a, const vsa_table *b, double pos_tol, double slope_tol, int *channel)
{
    double pa[VSA_NUM_CHANNELS], pb[VSA_NUM_CHANNELS], ma[VSA_NUM_CHANNELS], mb[VSA_NUM_CHANNELS];
    if (channel != NULL) *channel = -1;
    if (a == NULL || b == NULL || a->knots == NULL || b->knots == NULL) return 0;
    vsa_table_eval_q64(a, 0u, pa, ma);
    vsa_table_eval_q64(b, 0u, pb, mb);
    for (int c = 0; c < VSA_NUM_CHANNELS; c++) {
        double dp = pa[c] - pb[c], dm = ma[c] - mb[c];
        if (dp < 0.0) dp = -dp;
        if (dm < 0.0) dm = -dm;
        if (a->ch[c].winding != b->ch[c].winding || !(dp <= pos_tol) || !(dm <= slope_tol)) {
            if (channel != NULL) *channel = c;
            return 0;
        }
    }
    return 1;
}
