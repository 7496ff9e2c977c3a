/* table_writer.c -- adaptive knot selection, quantisation and error measurement
 * for the lookup table; see table_writer.h for the method and the contract. */
#include "table_writer.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "file_util.h"
#include "vsa_crc32.h"
#include "vsa_interp.h"
#include "vsa_table.h"

#define NC VSA_NUM_CHANNELS
#define TWO_POW_32 4294967296.0

/* ---- periodic cubic spline reference (periodic_spline.h) ------------- */

#include "periodic_spline.h"

/* The reference curve: each channel splined periodically after removing its
 * winding, 2 pi k per period. */
typedef vsa_pspline spline;

static void spline_free(spline *s) { vsa_pspline_free(s); }

static int spline_build(spline *s, const double *u, const double *phi, size_t n, const int32_t *winding)
{
    double slope[NC];
    for (int ch = 0; ch < NC; ch++) slope[ch] = VSA_TWO_PI * winding[ch];
    return vsa_pspline_build(s, u, n - 1, NC, phi, slope);
}

/* Reference phi and dphi/du of all channels at u in [0,1]. */
static void spline_eval(const spline *s, double u, double *p, double *dp) { vsa_pspline_eval(s, u, p, dp); }

/* ---- Hermite segment error against the reference ----------------------- */

typedef struct {
    double *u;      /* dense evaluation grid in [0,1), sorted */
    double *ref;    /* reference values at the grid, NC per point */
    size_t n;
} grid;

static int grid_build(grid *gr, const spline *s, const double *u, size_t nrows, unsigned per_interval, double offset)
{
    size_t m = nrows - 1;
    gr->n = m * per_interval;
    gr->u = malloc(gr->n * sizeof *gr->u);
    gr->ref = malloc(gr->n * NC * sizeof *gr->ref);
    if (!gr->u || !gr->ref) return -1;
    for (size_t i = 0; i < m; i++)
        for (unsigned k = 0; k < per_interval; k++)
            gr->u[i * per_interval + k] = u[i] + (u[i + 1] - u[i]) * ((double)k + offset) / per_interval;
    for (size_t j = 0; j < gr->n; j++) spline_eval(s, gr->u[j], gr->ref + j * NC, NULL);
    return 0;
}

static void grid_free(grid *gr)
{
    free(gr->u);
    free(gr->ref);
}

static size_t grid_lower(const grid *gr, double u)
{
    size_t lo = 0, hi = gr->n;
    while (lo < hi) {
        size_t mid = (lo + hi) / 2;
        if (gr->u[mid] < u) lo = mid + 1;
        else hi = mid;
    }
    return lo;
}

/* Knot data at a Q0.32 phase from the reference (unquantised). */
typedef struct {
    double p[NC], m[NC];
} knotval;

static void knot_at(const spline *s, uint64_t q32, knotval *k)
{
    spline_eval(s, (double)q32 / TWO_POW_32, k->p, k->m);
}

/* Max over channels of |hermite - ref| / tol_c over grid points in [a, b)
 * (phases as Q0.32 in 64 bits, b may be 2^32). */
static double segment_error(const spline *s, const grid *gr, uint64_t a, uint64_t b)
{
    knotval ka, kb;
    knot_at(s, a, &ka);
    knot_at(s, b, &kb);
    double ua = (double)a / TWO_POW_32, ub = (double)b / TWO_POW_32, h = ub - ua, worst = 0.0;
    for (size_t j = grid_lower(gr, ua); j < gr->n && gr->u[j] < ub; j++) {
        double t = (gr->u[j] - ua) / h, t2 = t * t, t3 = t2 * t;
        double h00 = 2 * t3 - 3 * t2 + 1, h10 = t3 - 2 * t2 + t, h01 = -2 * t3 + 3 * t2, h11 = t3 - t2;
        for (int c = 0; c < NC; c++) {
            double v = h00 * ka.p[c] + h10 * h * ka.m[c] + h01 * kb.p[c] + h11 * h * kb.m[c];
            double e = fabs(v - gr->ref[j * NC + c]);
            if (e > worst) worst = e;
        }
    }
    /* Also the segment midpoint, in case the grid has no point inside. */
    double um = 0.5 * (ua + ub), pm[NC];
    spline_eval(s, um, pm, NULL);
    for (int c = 0; c < NC; c++) {
        double v = 0.5 * (ka.p[c] + kb.p[c]) + 0.125 * h * (ka.m[c] - kb.m[c]);
        double e = fabs(v - pm[c]);
        if (e > worst) worst = e;
    }
    return worst;
}

/* Choose knots (Q0.32 phases, first = 0) so every segment's error is within
 * limit. Returns the count or 0 when more than max_knots would be needed. */
static uint32_t select_knots(const spline *s, const grid *gr, double limit, uint32_t max_knots, uint64_t **out)
{
    size_t n = 8;
    uint64_t *k = malloc((n + 1) * sizeof *k);
    if (!k) return 0;
    for (size_t i = 0; i <= n; i++) k[i] = (uint64_t)i << 29; /* k[n] = 2^32 sentinel */
    for (;;) {
        size_t splits = 0;
        uint64_t *nk = malloc((2 * n + 2) * sizeof *nk);
        if (!nk) {
            free(k);
            return 0;
        }
        size_t m = 0;
        for (size_t i = 0; i < n; i++) {
            nk[m++] = k[i];
            if (k[i + 1] - k[i] >= 2 && segment_error(s, gr, k[i], k[i + 1]) > limit) {
                nk[m++] = (k[i] + k[i + 1]) / 2;
                splits++;
            }
        }
        nk[m] = (uint64_t)1 << 32;
        free(k);
        k = nk;
        n = m;
        if (splits == 0) break;
        if (n > max_knots * 2u) {
            free(k);
            return 0;
        }
    }
    /* Removal pass: drop interior knots whose merged segment still meets the limit. */
    size_t w = 1;
    for (size_t i = 1; i < n; i++) {
        /* k[w-1] is the last kept knot; try to skip k[i] */
        if (segment_error(s, gr, k[w - 1], k[i + 1]) <= limit) continue;
        k[w++] = k[i];
    }
    k[w] = (uint64_t)1 << 32;
    n = w;
    while (n < VSA_MIN_KNOTS) { /* keep the minimum count: halve the longest segment */
        size_t best = 0;
        for (size_t i = 1; i < n; i++)
            if (k[i + 1] - k[i] > k[best + 1] - k[best]) best = i;
        memmove(k + best + 2, k + best + 1, (n - best) * sizeof *k);
        k[best + 1] = (k[best] + k[best + 2]) / 2;
        n++;
    }
    if (n > max_knots) {
        free(k);
        return 0;
    }
    *out = k;
    return (uint32_t)n;
}

/* Greedy sweep: from each knot, the longest segment (binary search on the
 * Q0.32 end phase) whose error is within the limit. Error grows with segment
 * length for smooth paths, so this gives close to the fewest knots; every
 * segment is checked, so the limit holds regardless. Returns 0 when more than
 * max_knots would be needed. */
static uint32_t select_knots_greedy(const spline *s, const grid *gr, double limit, uint32_t max_knots, uint64_t **out)
{
    const uint64_t end = (uint64_t)1 << 32;
    size_t cap = 64, n = 0;
    uint64_t *k = malloc(cap * sizeof *k);
    if (!k) return 0;
    uint64_t a = 0;
    /* segments never span more than 1/VSA_MIN_KNOTS of the cycle */
    const uint64_t max_len = end / VSA_MIN_KNOTS;
    while (a < end) {
        if (n + 2 > cap) {
            uint64_t *nk = realloc(k, 2 * cap * sizeof *k);
            if (!nk) {
                free(k);
                return 0;
            }
            k = nk;
            cap *= 2;
        }
        k[n++] = a;
        if (n > max_knots) {
            free(k);
            return 0;
        }
        uint64_t hi = a + max_len < end ? a + max_len : end;
        if (segment_error(s, gr, a, hi) <= limit) {
            a = hi;
            continue;
        }
        uint64_t lo = a + 1; /* assumed feasible; checked below */
        while (hi - lo > 1) {
            uint64_t mid = lo + (hi - lo) / 2;
            if (segment_error(s, gr, a, mid) <= limit) lo = mid;
            else hi = mid;
        }
        if (segment_error(s, gr, a, lo) > limit) { /* not even one LSB of phase fits */
            free(k);
            return 0;
        }
        a = lo;
    }
    k[n] = end;
    *out = k;
    return (uint32_t)n;
}

/* ---- serialisation ---------------------------------------------------- */

static double pow2_scale(double maxabs, double floor_scale)
{
    /* smallest power of two s with maxabs / s < 2^30 (room to 2^31) */
    if (!(maxabs > 0.0)) return floor_scale;
    int e;
    (void)frexp(maxabs, &e); /* maxabs in [2^(e-1), 2^e) */
    double s = ldexp(1.0, e - 30);
    return s < floor_scale ? floor_scale : s;
}

static int32_t quant(double v, double scale)
{
    double q = nearbyint(v / scale);
    if (q > 2147483647.0) q = 2147483647.0;
    if (q < -2147483648.0) q = -2147483648.0;
    return (int32_t)q;
}

static const char *const ch_name[NC] = {"phi1", "phi2", "phi3", "phi4", "phi5", "phi6"};

typedef struct {
    int32_t winding[NC];
    double pos_min[NC], pos_max[NC];
    double pos_scale[NC], slope_scale[NC];
    double max_slope[NC], max_error[NC];
    double tolerance, cost, max_error_all;
    uint64_t hash;
} meta;

static void serialise(uint8_t *b, uint32_t n, const uint64_t *kq, const int32_t *qp, const int32_t *qm, const meta *md)
{
    uint32_t size = VSA_TABLE_FILE_SIZE(n);
    memset(b, 0, size);
    memcpy(b + VSA_TOFF_MAGIC, VSA_TABLE_MAGIC, 8);
    vsa_put_le16(b + VSA_TOFF_VERSION, VSA_TABLE_VERSION);
    vsa_put_le16(b + VSA_TOFF_HEADER_SIZE, VSA_TABLE_HEADER_SIZE);
    vsa_put_le16(b + VSA_TOFF_CHANNEL_COUNT, NC);
    vsa_put_le16(b + VSA_TOFF_INTERP, VSA_INTERP_HERMITE_C1_PERIODIC);
    vsa_put_le32(b + VSA_TOFF_KNOT_COUNT, n);
    vsa_put_le32(b + VSA_TOFF_FILE_SIZE, size);
    vsa_put_le64(b + VSA_TOFF_TASK_HASH, md->hash);
    vsa_put_le_f64(b + VSA_TOFF_COST, md->cost);
    vsa_put_le_f64(b + VSA_TOFF_TOLERANCE, md->tolerance);
    vsa_put_le_f64(b + VSA_TOFF_MAX_ERROR, md->max_error_all);
    for (int c = 0; c < NC; c++) {
        uint8_t *d = b + VSA_TABLE_FILE_HEADER_SIZE + (size_t)c * VSA_TABLE_CHANNEL_DESC_SIZE;
        memcpy(d + VSA_COFF_NAME, ch_name[c], 4);
        d[VSA_COFF_KIND] = c < VSA_NUM_JOINTS ? VSA_CHANNEL_PRIMARY_ANGLE : VSA_CHANNEL_VSA_POSITION;
        d[VSA_COFF_UNIT] = VSA_UNIT_RAD;
        d[VSA_COFF_JOINT] = (uint8_t)(c % VSA_NUM_JOINTS + 1);
        vsa_put_le32(d + VSA_COFF_WINDING, (uint32_t)md->winding[c]);
        vsa_put_le_f64(d + VSA_COFF_POS_SCALE, md->pos_scale[c]);
        vsa_put_le_f64(d + VSA_COFF_SLOPE_SCALE, md->slope_scale[c]);
        vsa_put_le_f64(d + VSA_COFF_POS_MIN, md->pos_min[c]);
        vsa_put_le_f64(d + VSA_COFF_POS_MAX, md->pos_max[c]);
        vsa_put_le_f64(d + VSA_COFF_MAX_SLOPE, md->max_slope[c]);
        vsa_put_le_f64(d + VSA_COFF_MAX_ERROR, md->max_error[c]);
    }
    uint8_t *ph = b + VSA_TABLE_HEADER_SIZE, *kn = ph + 4u * n;
    for (uint32_t i = 0; i < n; i++) {
        vsa_put_le32(ph + 4u * i, (uint32_t)kq[i]);
        for (int c = 0; c < NC; c++) {
            vsa_put_le32(kn + (size_t)i * VSA_TABLE_KNOT_RECORD_SIZE + 4u * c, (uint32_t)qp[(size_t)i * NC + c]);
            vsa_put_le32(kn + (size_t)i * VSA_TABLE_KNOT_RECORD_SIZE + 4u * (NC + c),
                         (uint32_t)qm[(size_t)i * NC + c]);
        }
    }
    vsa_put_le32(b + size - 4, vsa_crc32(b, size - 4));
}

/* Max |dphi/du| of the quantised Hermite interpolant, exactly (the derivative
 * is a quadratic per segment). */
static void interp_max_slope(uint32_t n, const uint64_t *kq, const int32_t *qp, const int32_t *qm, const meta *md,
                             double *out)
{
    for (int c = 0; c < NC; c++) {
        double best = 0.0;
        for (uint32_t i = 0; i < n; i++) {
            uint32_t j = (i + 1 < n) ? i + 1 : 0;
            double h = ((double)kq[i + 1] - (double)kq[i]) / TWO_POW_32;
            double p0 = qp[(size_t)i * NC + c] * md->pos_scale[c];
            double p1 = qp[(size_t)j * NC + c] * md->pos_scale[c] + (j == 0 ? VSA_TWO_PI * md->winding[c] : 0.0);
            double m0 = qm[(size_t)i * NC + c] * md->slope_scale[c] * h;
            double m1 = qm[(size_t)j * NC + c] * md->slope_scale[c] * h;
            double A = 6 * p0 + 3 * m0 - 6 * p1 + 3 * m1, B = -6 * p0 - 4 * m0 + 6 * p1 - 2 * m1, C = m0;
            double cand[3] = {C, A + B + C, C};
            if (A != 0.0) {
                double ts = -B / (2 * A);
                if (ts > 0.0 && ts < 1.0) cand[2] = (A * ts + B) * ts + C;
            }
            for (int q = 0; q < 3; q++) {
                double v = fabs(cand[q]) / h;
                if (v > best) best = v;
            }
        }
        out[c] = best;
    }
}

/* ---- public ----------------------------------------------------------- */

void vsa_writer_params_default(vsa_writer_params *p)
{
    memset(p, 0, sizeof *p);
    p->tolerance = VSA_DEFAULT_TOLERANCE;
    for (int c = 0; c < NC; c++) {
        p->pos_min[c] = -INFINITY;
        p->pos_max[c] = INFINITY;
    }
    p->max_knots = VSA_MAX_KNOTS;
}

void vsa_writer_free(void *buf) { free(buf); }

const char *vsa_writer_strerror(vsa_writer_status s)
{
    switch (s) {
    case VSA_WRITER_OK: return "ok";
    case VSA_WRITER_ERR_ARG: return "bad argument";
    case VSA_WRITER_ERR_ROWS: return "phases not strictly increasing from 0 to 1";
    case VSA_WRITER_ERR_NONFINITE: return "NaN or infinite sample";
    case VSA_WRITER_ERR_NOT_PERIODIC: return "path not periodic (last row != first + 2*pi*k)";
    case VSA_WRITER_ERR_LIMITS: return "path outside the position limits";
    case VSA_WRITER_ERR_TOLERANCE: return "tolerance not met within the maximum knot count";
    case VSA_WRITER_ERR_NOMEM: return "out of memory";
    case VSA_WRITER_ERR_IO: return "file error";
    case VSA_WRITER_ERR_FORMAT: return "malformed path CSV";
    }
    return "unknown writer status";
}

#define REPORT(...) \
    do { \
        if (rep) snprintf(rep->message, sizeof rep->message, __VA_ARGS__); \
    } while (0)

vsa_writer_status vsa_table_build(const double *u, const double *phi, size_t n_rows, const vsa_writer_params *par,
                                  uint8_t **out_buf, size_t *out_len, vsa_writer_report *rep)
{
    vsa_writer_params defp;
    vsa_writer_report dummy;
    if (!rep) rep = &dummy;
    memset(rep, 0, sizeof *rep);
    if (out_buf) *out_buf = NULL;
    if (out_len) *out_len = 0;
    if (!par) {
        vsa_writer_params_default(&defp);
        par = &defp;
    }
    if (!u || !phi || !out_buf || !out_len || n_rows < 8) {
        REPORT("need at least 8 rows and non-NULL arguments");
        return VSA_WRITER_ERR_ARG;
    }
    if (!(par->tolerance > 0.0 && par->tolerance <= 1.0) || !isfinite(par->cost) || par->max_knots < VSA_MIN_KNOTS ||
        par->max_knots > VSA_MAX_KNOTS) {
        REPORT("tolerance must be in (0, 1] rad, cost finite, max_knots in [%u, %u]", VSA_MIN_KNOTS, VSA_MAX_KNOTS);
        return VSA_WRITER_ERR_ARG;
    }
    const double tol = par->tolerance;
    for (size_t r = 0; r < n_rows; r++) {
        if (!isfinite(u[r])) {
            REPORT("row %zu: phase not finite", r);
            return VSA_WRITER_ERR_NONFINITE;
        }
        for (int c = 0; c < NC; c++)
            if (!isfinite(phi[r * NC + c])) {
                REPORT("row %zu: %s not finite", r, ch_name[c]);
                return VSA_WRITER_ERR_NONFINITE;
            }
        if (r > 0 && !(u[r] > u[r - 1])) {
            REPORT("row %zu: phase %.17g not above the previous %.17g", r, u[r], u[r - 1]);
            return VSA_WRITER_ERR_ROWS;
        }
    }
    if (fabs(u[0]) > 1e-12 || fabs(u[n_rows - 1] - 1.0) > 1e-12) {
        REPORT("phases must run from 0 to 1 (got %.17g .. %.17g)", u[0], u[n_rows - 1]);
        return VSA_WRITER_ERR_ROWS;
    }
    meta md;
    memset(&md, 0, sizeof md);
    md.tolerance = tol;
    md.cost = par->cost;
    md.hash = par->task_hash;
    for (int c = 0; c < NC; c++) {
        double d = phi[(n_rows - 1) * NC + c] - phi[c];
        double k = nearbyint(d / VSA_TWO_PI);
        double resid = d - k * VSA_TWO_PI;
        if (fabs(k) > VSA_MAX_WINDING || fabs(resid) > tol) {
            REPORT("%s: last row differs from the first by %.9g rad, not a whole number of turns (residual %.3g > "
                   "tolerance %.3g)",
                   ch_name[c], d, resid, tol);
            return VSA_WRITER_ERR_NOT_PERIODIC;
        }
        md.winding[c] = (int32_t)k;
        rep->winding[c] = (int32_t)k;
        md.pos_min[c] = isfinite(par->pos_min[c]) ? par->pos_min[c] : -VSA_WRITER_NO_LIMIT;
        md.pos_max[c] = isfinite(par->pos_max[c]) ? par->pos_max[c] : VSA_WRITER_NO_LIMIT;
        if (!(md.pos_max[c] > md.pos_min[c]) || fabs(md.pos_min[c]) > VSA_MAX_ABS_POSITION ||
            fabs(md.pos_max[c]) > VSA_MAX_ABS_POSITION) {
            REPORT("%s: position limits [%g, %g] empty or beyond +-%g rad", ch_name[c], md.pos_min[c], md.pos_max[c],
                   VSA_MAX_ABS_POSITION);
            return VSA_WRITER_ERR_ARG;
        }
        for (size_t r = 0; r < n_rows; r++) {
            double v = phi[r * NC + c];
            if (v < md.pos_min[c] || v > md.pos_max[c]) {
                REPORT("%s: row %zu value %.9g outside the limits [%g, %g]", ch_name[c], r, v, md.pos_min[c],
                       md.pos_max[c]);
                return VSA_WRITER_ERR_LIMITS;
            }
        }
    }

    vsa_writer_status st = VSA_WRITER_ERR_NOMEM;
    spline sp = {0};
    grid sel = {0}, meas = {0};
    uint64_t *kq = NULL;
    int32_t *qp = NULL, *qm = NULL;
    uint8_t *buf = NULL;
    if (spline_build(&sp, u, phi, n_rows, md.winding) != 0 || grid_build(&sel, &sp, u, n_rows, 16, 0.0) != 0 ||
        grid_build(&meas, &sp, u, n_rows, 32, 0.5) != 0) {
        REPORT("out of memory");
        goto done;
    }
    /* Selection on one grid, verification on another (offset, twice as dense,
     * plus the input rows): if verification finds more than the tolerance, the
     * selection limit is tightened and the search repeated. */
    double margin = 0.95;
    for (int attempt = 0; attempt < 12; attempt++, margin *= 0.8) {
        free(kq), free(qp), free(qm), free(buf);
        kq = NULL, qp = qm = NULL, buf = NULL;
        uint32_t n = select_knots_greedy(&sp, &sel, margin * tol, par->max_knots, &kq);
        uint64_t *kq2 = NULL;
        uint32_t n2 = select_knots(&sp, &sel, margin * tol, par->max_knots, &kq2);
        if (n2 != 0 && (n == 0 || n2 < n)) { /* keep whichever needs fewer knots */
            free(kq);
            kq = kq2;
            n = n2;
        } else {
            free(kq2);
        }
        if (n == 0) {
            REPORT("tolerance %.3g rad needs more than %u knots", tol, par->max_knots);
            st = VSA_WRITER_ERR_TOLERANCE;
            goto done;
        }
        qp = malloc((size_t)n * NC * sizeof *qp);
        qm = malloc((size_t)n * NC * sizeof *qm);
        knotval *kv = malloc((size_t)n * sizeof *kv);
        if (!qp || !qm || !kv) {
            free(kv);
            st = VSA_WRITER_ERR_NOMEM;
            goto done;
        }
        for (uint32_t i = 0; i < n; i++) knot_at(&sp, kq[i], &kv[i]);
        for (int c = 0; c < NC; c++) {
            double pmax = 0.0, mmax = 0.0;
            for (uint32_t i = 0; i < n; i++) {
                if (fabs(kv[i].p[c]) > pmax) pmax = fabs(kv[i].p[c]);
                if (fabs(kv[i].m[c]) > mmax) mmax = fabs(kv[i].m[c]);
            }
            md.pos_scale[c] = pow2_scale(pmax, ldexp(1.0, -40));
            md.slope_scale[c] = pow2_scale(mmax, ldexp(1.0, -40));
            for (uint32_t i = 0; i < n; i++) {
                /* A path resting on a limit: the reference spline can overshoot it by a
                 * hair at a knot, and rounding by half a step; knots stay inside (the
                 * reader refuses anything else). Winding channels: limits bound the
                 * in-cycle value and are not touched here. */
                double v = kv[i].p[c];
                int32_t q;
                if (md.winding[c] == 0) {
                    if (v < md.pos_min[c]) v = md.pos_min[c];
                    if (v > md.pos_max[c]) v = md.pos_max[c];
                    q = quant(v, md.pos_scale[c]);
                    if ((double)q * md.pos_scale[c] < md.pos_min[c]) q++;
                    if ((double)q * md.pos_scale[c] > md.pos_max[c]) q--;
                } else {
                    q = quant(v, md.pos_scale[c]);
                }
                qp[(size_t)i * NC + c] = q;
                qm[(size_t)i * NC + c] = quant(kv[i].m[c], md.slope_scale[c]);
            }
        }
        free(kv);
        interp_max_slope(n, kq, qp, qm, &md, md.max_slope);
        for (int c = 0; c < NC; c++) md.max_slope[c] = md.max_slope[c] * (1.0 + 1e-12) + 1e-12;
        size_t size = VSA_TABLE_FILE_SIZE(n);
        buf = malloc(size);
        if (!buf) goto done;
        serialise(buf, n, kq, qp, qm, &md);
        /* Read back with the core and measure. */
        vsa_table t;
        vsa_table_diag dg;
        vsa_table_status ts = vsa_table_open(&t, buf, size, &dg);
        if (ts != VSA_TABLE_OK) {
            /* a knot outside the limits (the interpolant overshoots at a knot
             * only by quantisation) or a bug: report it */
            REPORT("internal: written table refused: %s (offset %u, channel %d, knot %d)", vsa_table_strerror(ts),
                   dg.offset, dg.channel, dg.knot);
            st = (ts == VSA_TABLE_ERR_KNOT_POSITION) ? VSA_WRITER_ERR_LIMITS : VSA_WRITER_ERR_ARG;
            goto done;
        }
        double err[NC] = {0}, err_rows[NC] = {0}, p[NC];
        int outside = -1;
        double beyond = 0.0; /* the farthest the interpolant leaves a limit, rad */
        for (size_t j = 0; j < meas.n; j++) {
            vsa_table_eval(&t, meas.u[j], p, NULL);
            for (int c = 0; c < NC; c++) {
                double e = fabs(p[c] - meas.ref[j * NC + c]);
                if (e > err[c]) err[c] = e;
                /* between knots the interpolant may leave a limit the path rests on by
                 * no more than it may differ from the path: the tolerance */
                double b = p[c] < md.pos_min[c] ? md.pos_min[c] - p[c] : p[c] - md.pos_max[c];
                if (b > tol && b > beyond) { outside = c; beyond = b; }
            }
        }
        for (size_t r = 0; r < n_rows; r++) {
            double uu = u[r];
            vsa_table_eval(&t, uu >= 1.0 ? 0.0 : uu, p, NULL);
            for (int c = 0; c < NC; c++) {
                double v = p[c] + (uu >= 1.0 ? VSA_TWO_PI * md.winding[c] : 0.0);
                double e = fabs(v - phi[r * NC + c]);
                if (e > err_rows[c]) err_rows[c] = e;
            }
        }
        if (outside >= 0) {
            REPORT("%s: the interpolated path leaves the limits [%g, %g] by %.3g rad, more than the tolerance %.3g rad",
                   ch_name[outside], md.pos_min[outside], md.pos_max[outside], beyond, tol);
            st = VSA_WRITER_ERR_LIMITS;
            goto done;
        }
        int ok = 1;
        md.max_error_all = 0.0;
        for (int c = 0; c < NC; c++) {
            md.max_error[c] = fmax(err[c], err_rows[c]);
            if (md.max_error[c] > tol) ok = 0;
            if (md.max_error[c] > md.max_error_all) md.max_error_all = md.max_error[c];
        }
        if (!ok) continue;
        serialise(buf, n, kq, qp, qm, &md); /* now with the measured errors */
        rep->size_bytes = size;
        rep->knot_count = n;
        rep->dense_points = (uint32_t)(meas.n + n_rows);
        for (int c = 0; c < NC; c++) {
            rep->max_error[c] = md.max_error[c];
            rep->max_error_rows[c] = err_rows[c];
            rep->max_abs_slope[c] = md.max_slope[c];
            rep->pos_resolution[c] = md.pos_scale[c];
        }
        *out_buf = buf;
        *out_len = size;
        buf = NULL;
        st = VSA_WRITER_OK;
        goto done;
    }
    REPORT("tolerance %.3g rad not met after refining", tol);
    st = VSA_WRITER_ERR_TOLERANCE;
done:
    free(kq), free(qp), free(qm), free(buf);
    spline_free(&sp);
    grid_free(&sel);
    grid_free(&meas);
    return st;
}

vsa_writer_status vsa_table_build_file(const double *u, const double *phi, size_t n_rows, const vsa_writer_params *p,
                                       const char *path, vsa_writer_report *rep)
{
    uint8_t *buf;
    size_t len;
    vsa_writer_status s = vsa_table_build(u, phi, n_rows, p, &buf, &len, rep);
    if (s != VSA_WRITER_OK) return s;
    if (vsa_file_write_atomic(path, buf, len) != 0) {
        if (rep) snprintf(rep->message, sizeof rep->message, "%s: %s", path, strerror(errno));
        vsa_writer_free(buf);
        return VSA_WRITER_ERR_IO;
    }
    vsa_writer_free(buf);
    return VSA_WRITER_OK;
}

void vsa_writer_report_print(const vsa_writer_report *r, void *fp)
{
    FILE *f = fp ? (FILE *)fp : stdout;
    double worst = 0.0;
    for (int c = 0; c < NC; c++) worst = fmax(worst, r->max_error[c]);
    fprintf(f, "table: %zu bytes, %u knots, max error %.3g rad (measured at %u points)\n", r->size_bytes,
            r->knot_count, worst, r->dense_points);
    for (int c = 0; c < NC; c++)
        fprintf(f, "  %s: max error %.3g rad (at rows %.3g), winding %d, max |dphi/du| %.4g rad, resolution %.3g rad\n",
                ch_name[c], r->max_error[c], r->max_error_rows[c], r->winding[c], r->max_abs_slope[c],
                r->pos_resolution[c]);
}
