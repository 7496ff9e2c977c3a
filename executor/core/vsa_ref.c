/* vsa_ref.c -- the double reference evaluation; see vsa_ref.h. */
#include "vsa_ref.h"

#if VSA_DOUBLE_VIEW

#include "vsa_interp.h"
#include "vsa_math.h"
#include "vsa_units.h"


/* Segment i's exact data: positions P_i, P_{i+1} (counts) and slopes. */
typedef struct {
    double p0[VSA_NUM_CHANNELS], p1[VSA_NUM_CHANNELS], m0[VSA_NUM_CHANNELS], m1[VSA_NUM_CHANNELS];
    double h; /* unit phase */
} segment;

static void load(const vsa_table *t, uint32_t i, segment *s)
{
    int32_t p[VSA_NUM_CHANNELS];
    const uint32_t j = (i + 1u < t->knot_count) ? i + 1u : 0u;
    vsa_table_positions(t, i, p);
    s->h = (double)vsa_table_segment_length(t, i) / VSA_F64_2POW32;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        s->p0[c] = (double)p[c];
        s->p1[c] = (double)vsa_table_next_position(t, i, c, p[c]);
        s->m0[c] = (double)vsa_table_slope(t, i, c);
        s->m1[c] = (double)vsa_table_slope(t, j, c);
    }
}

void vsa_ref_eval_q64(const vsa_table *t, uint64_t q, double pos[VSA_NUM_CHANNELS], double dpos[VSA_NUM_CHANNELS])
{
    const uint32_t i = vsa_interp_segment(t, (uint32_t)(q >> 32));
    segment s;
    load(t, i, &s);
    const uint64_t u0 = (uint64_t)vsa_table_knot_phase(t, i) << 32;
    const double tt = (double)(q - u0) / (s.h * VSA_F64_2POW64);
    const double t2 = tt * tt, t3 = t2 * tt;
    const double h00 = 2.0 * t3 - 3.0 * t2 + 1.0, h10 = t3 - 2.0 * t2 + tt, h01 = -2.0 * t3 + 3.0 * t2,
                 h11 = t3 - t2;
    const double d00 = 6.0 * t2 - 6.0 * tt, d10 = 3.0 * t2 - 4.0 * tt + 1.0, d01 = -d00, d11 = 3.0 * t2 - 2.0 * tt;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        const double a0 = s.h * s.m0[c], a1 = s.h * s.m1[c];
        if (pos != NULL) pos[c] = (h00 * s.p0[c] + h10 * a0 + h01 * s.p1[c] + h11 * a1) * VSA_RAD_PER_COUNT;
        if (dpos != NULL) dpos[c] = (d00 * s.p0[c] + d10 * a0 + d01 * s.p1[c] + d11 * a1) / s.h * VSA_RAD_PER_COUNT;
    }
}

uint64_t vsa_ref_phase_from_double(double u)
{
    if (!(u == u) || u > 1e15 || u < -1e15) return 0u; /* NaN or absurd */
    /* reduce into [0,1) without libm: subtract the integer part */
    const long long ip = (long long)u;
    double f = u - (double)ip;
    if (f < 0.0) f += 1.0;
    if (!(f < 1.0)) f = 0.0;
    const double s = f * VSA_F64_2POW64;
    if (s >= VSA_F64_2POW64) return 0u;
    return (uint64_t)s;
}

void vsa_ref_eval(const vsa_table *t, double u, double pos[VSA_NUM_CHANNELS], double dpos[VSA_NUM_CHANNELS])
{
    vsa_ref_eval_q64(t, vsa_ref_phase_from_double(u), pos, dpos);
}

void vsa_ref_knot(const vsa_table *t, uint32_t i, uint32_t c, double *pos, double *slope)
{
    double p = 0.0, m = 0.0;
    if (t != NULL && t->knots != NULL && i < t->knot_count && c < VSA_NUM_CHANNELS) {
        int32_t pp[VSA_NUM_CHANNELS];
        vsa_table_positions(t, i, pp);
        p = (double)pp[c] * VSA_RAD_PER_COUNT;
        m = (double)vsa_table_slope(t, i, c) * VSA_RAD_PER_COUNT;
    }
    if (pos != NULL) *pos = p;
    if (slope != NULL) *slope = m;
}

int vsa_ref_compatible(const vsa_table *a, const vsa_table *b, double pos_tol, double slope_tol, int *channel)
{
    double pa[VSA_NUM_CHANNELS], pb[VSA_NUM_CHANNELS], ma[VSA_NUM_CHANNELS], mb[VSA_NUM_CHANNELS];
    if (channel != NULL) *channel = -1;
    if (a == NULL || b == NULL || a->knots == NULL || b->knots == NULL) return 0;
    vsa_ref_eval_q64(a, 0u, pa, ma);
    vsa_ref_eval_q64(b, 0u, pb, mb);
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        if (a->ch[c].winding != b->ch[c].winding || !(vsa_absd(pa[c] - pb[c]) <= pos_tol) ||
            !(vsa_absd(ma[c] - mb[c]) <= slope_tol)) {
            if (channel != NULL) *channel = (int)c;
            return 0;
        }
    }
    return 1;
}

double vsa_ref_float_bound(const vsa_table *t, uint32_t i, unsigned c)
{
    /* the formula of vsa_interp.c's error budget, item (3) */
    const double u = 1.0 / 16777216.0;
    segment s;
    load(t, i, &s);
    const double d = s.p1[c] - s.p0[c], a0 = s.h * s.m0[c], a1 = s.h * s.m1[c];
    const double c1 = a0, c2 = 3.0 * d - 2.0 * a0 - a1, c3 = a0 + a1 - 2.0 * d;
    return u * (20.5 * vsa_absd(d) + 14.4 * vsa_absd(a0) + 8.2 * vsa_absd(a1) + 8.1 * vsa_absd(c1) + 11.1 * vsa_absd(c2) +
                14.1 * vsa_absd(c3)) +
           (double)t->ch[c].max_slope / VSA_F64_2POW32;
}

#endif /* VSA_DOUBLE_VIEW */
