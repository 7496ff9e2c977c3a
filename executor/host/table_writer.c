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
#include "vsa_ref.h"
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

/* Knot phases are Q0.16 (TABLE_FORMAT.md): the selection works in Q0.32 on
 * multiples of this step. */
#define PHASE_STEP ((uint64_t)1 << 16)

/* Choose knots (Q0.32 phases on the Q0.16 grid, first = 0) so every segment's
 * error is within limit. Returns the count or 0 when more than max_knots would
 * be needed. */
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
            if (k[i + 1] - k[i] >= 2 * PHASE_STEP && segment_error(s, gr, k[i], k[i + 1]) > limit) {
                nk[m++] = ((k[i] + k[i + 1]) / (2 * PHASE_STEP)) * PHASE_STEP;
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
        k[best + 1] = ((k[best] + k[best + 2]) / (2 * PHASE_STEP)) * PHASE_STEP;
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
 * Q0.16 end phase) whose error is within the limit. Error grows with segment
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
        uint64_t lo = a + PHASE_STEP; /* assumed feasible; checked below */
        while (hi - lo > PHASE_STEP) {
            uint64_t mid = lo + ((hi - lo) / (2 * PHASE_STEP)) * PHASE_STEP;
            if (segment_error(s, gr, a, mid) <= limit) lo = mid;
            else hi = mid;
        }
        if (segment_error(s, gr, a, lo) > limit) { /* not even one step of phase fits */
            free(k);
            return 0;
        }
        a = lo;
    }
    k[n] = end;
    *out = k;
    return (uint32_t)n;
}

/* ---- quantisation (TABLE_FORMAT.md "Knot values") ---------------------- */

static const char *const ch_name[NC] = {"phi1", "phi2", "phi3", "phi4", "phi5", "phi6"};

typedef struct {
    int32_t winding[NC];
    double pos_min[NC], pos_max[NC];    /* rad, as given */
    int32_t lim_min[NC], lim_max[NC];   /* counts, inside the rad limits */
    uint8_t slope_shift[NC];
    uint32_t max_slope[NC];             /* counts per unit phase */
    double max_error[NC];
    double tolerance, cost, max_error_all;
    uint64_t hash;
} meta;

/* The table's knot data, as stored: positions P (counts), stored slopes s,
 * residuals r, all n x NC; kq[n + 1] the phases (Q0.32, kq[n] = 2^32). */
typedef struct {
    uint32_t n;
    uint64_t *kq;
    int32_t *P;
    int16_t *s, *r;
} knots;

static void knots_free(knots *k)
{
    free(k->kq), free(k->P), free(k->s), free(k->r);
    memset(k, 0, sizeof *k);
}

/* M_i in counts per unit phase, as the reader decodes it. */
static int64_t slope_counts(const knots *k, const meta *md, uint32_t i, int c)
{
    return vsa_table_slope_counts(md->winding[c], k->s[(size_t)i * NC + c], md->slope_shift[c]);
}

/* The reader's prediction of P_{i+1} - P_i. */
static int64_t prediction(const knots *k, const meta *md, uint32_t i, int c)
{
    const uint32_t j = (i + 1 < k->n) ? i + 1 : 0;
    return vsa_table_prediction((uint32_t)((k->kq[i + 1] - k->kq[i]) >> 16), slope_counts(k, md, i, c),
                                slope_counts(k, md, j, c));
}

/* Quantise the reference at the knot phases kq (n + 1 entries). Returns 0, or
 * the index + 1 of the first segment whose residual does not fit int16 (the
 * caller splits it), or -1 when out of memory. */
static long quantise(const spline *sp, const uint64_t *kq, uint32_t n, meta *md, knots *k)
{
    knots_free(k);
    k->n = n;
    k->kq = malloc((n + 1) * sizeof *k->kq);
    k->P = malloc((size_t)n * NC * sizeof *k->P);
    k->s = malloc((size_t)n * NC * sizeof *k->s);
    k->r = malloc((size_t)n * NC * sizeof *k->r);
    knotval *kv = malloc((size_t)n * sizeof *kv);
    if (!k->kq || !k->P || !k->s || !k->r || !kv) {
        free(kv);
        return -1;
    }
    memcpy(k->kq, kq, (n + 1) * sizeof *kq);
    for (uint32_t i = 0; i < n; i++) knot_at(sp, kq[i], &kv[i]);
    for (int c = 0; c < NC; c++) {
        /* slope shift: the smallest e with every |M - k 2^20| / 2^e within int16 */
        const double trend = (double)md->winding[c] * VSA_POS_PER_TURN;
        double mmax = 0.0;
        for (uint32_t i = 0; i < n; i++) mmax = fmax(mmax, fabs(kv[i].m[c] * VSA_COUNTS_PER_RAD - trend));
        unsigned e = 0;
        while (e < VSA_TABLE_MAX_SLOPE_SHIFT && mmax / ldexp(1.0, (int)e) > 32767.0) e++;
        md->slope_shift[c] = (uint8_t)e;
        for (uint32_t i = 0; i < n; i++) {
            double sv = nearbyint((kv[i].m[c] * VSA_COUNTS_PER_RAD - trend) / ldexp(1.0, (int)e));
            k->s[(size_t)i * NC + c] = (int16_t)fmax(-32767.0, fmin(32767.0, sv));
            /* A path resting on a limit: the reference spline can overshoot it by a
             * hair at a knot; knots stay inside (the reader refuses anything else).
             * Winding channels: limits bound the in-cycle value and are not touched. */
            double v = kv[i].p[c];
            if (md->winding[c] == 0) v = fmax(md->pos_min[c], fmin(md->pos_max[c], v));
            int64_t p = (int64_t)nearbyint(v * VSA_COUNTS_PER_RAD);
            if (md->winding[c] == 0) p = p < md->lim_min[c] ? md->lim_min[c] : (p > md->lim_max[c] ? md->lim_max[c] : p);
            k->P[(size_t)i * NC + c] = (int32_t)p;
        }
    }
    free(kv);
    for (uint32_t i = 0; i < n; i++)
        for (int c = 0; c < NC; c++) {
            const int64_t next = (i + 1 < n) ? k->P[(size_t)(i + 1) * NC + c]
                                             : (int64_t)k->P[c] + (int64_t)md->winding[c] * VSA_POS_PER_TURN;
            const int64_t r = next - k->P[(size_t)i * NC + c] - prediction(k, md, i, c);
            if (r < -32768 || r > 32767) return (long)i + 1;
            k->r[(size_t)i * NC + c] = (int16_t)r;
        }
    return 0;
}

/* Max |dphi/du| of the quantised Hermite interpolant, exactly (the derivative
 * is a quadratic per segment), in counts per unit phase. */
static void interp_max_slope(const knots *k, const meta *md, double *out)
{
    for (int c = 0; c < NC; c++) {
        double best = 0.0;
        for (uint32_t i = 0; i < k->n; i++) {
            const uint32_t j = (i + 1 < k->n) ? i + 1 : 0;
            const double h = (double)(k->kq[i + 1] - k->kq[i]) / TWO_POW_32;
            const double p0 = k->P[(size_t)i * NC + c];
            const double p1 = (j == 0) ? k->P[c] + (double)md->winding[c] * VSA_POS_PER_TURN : k->P[(size_t)j * NC + c];
            const double m0 = (double)slope_counts(k, md, i, c) * h, m1 = (double)slope_counts(k, md, j, c) * h;
            const double A = 6 * p0 + 3 * m0 - 6 * p1 + 3 * m1, B = -6 * p0 - 4 * m0 + 6 * p1 - 2 * m1, C = m0;
            double cand[3] = {C, A + B + C, C};
            if (A != 0.0) {
                const double ts = -B / (2 * A);
                if (ts > 0.0 && ts < 1.0) cand[2] = (A * ts + B) * ts + C;
            }
            for (int q = 0; q < 3; q++) best = fmax(best, fabs(cand[q]) / h);
        }
        out[c] = best;
    }
}

/* Smallest binary32 >= x (x >= 0 finite): stored errors are never understated. */
static float f32_up(double x)
{
    float f = (float)x;
    if ((double)f < x) f = nextafterf(f, INFINITY);
    return f;
}

static void serialise(uint8_t *b, const knots *k, const meta *md)
{
    const uint32_t n = k->n, size = VSA_TABLE_FILE_SIZE(n);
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
    vsa_put_le_f32(b + VSA_TOFF_TOLERANCE, (float)md->tolerance);
    vsa_put_le_f32(b + VSA_TOFF_MAX_ERROR, f32_up(md->max_error_all));
    for (int c = 0; c < NC; c++) {
        uint8_t *d = b + VSA_TABLE_FILE_HEADER_SIZE + (size_t)c * VSA_TABLE_CHANNEL_DESC_SIZE;
        d[VSA_COFF_KIND] = c < VSA_NUM_JOINTS ? VSA_CHANNEL_PRIMARY_ANGLE : VSA_CHANNEL_VSA_POSITION;
        d[VSA_COFF_UNIT] = VSA_UNIT_COUNT;
        d[VSA_COFF_JOINT] = (uint8_t)(c % VSA_NUM_JOINTS + 1);
        d[VSA_COFF_SLOPE_SHIFT] = md->slope_shift[c];
        vsa_put_le16(d + VSA_COFF_WINDING, (uint16_t)(int16_t)md->winding[c]);
        vsa_put_le32(d + VSA_COFF_POS_MIN, (uint32_t)md->lim_min[c]);
        vsa_put_le32(d + VSA_COFF_POS_MAX, (uint32_t)md->lim_max[c]);
        vsa_put_le32(d + VSA_COFF_MAX_SLOPE, md->max_slope[c]);
        vsa_put_le_f32(d + VSA_COFF_MAX_ERROR, f32_up(md->max_error[c]));
    }
    uint8_t *ph = b + VSA_TABLE_PHASES_OFFSET, *cp = b + VSA_TABLE_CHECKPOINTS_OFFSET(n), *kn = b + VSA_TABLE_KNOTS_OFFSET(n);
    for (uint32_t i = 0; i < n; i++) {
        vsa_put_le16(ph + VSA_TABLE_PHASE_SIZE * i, (uint16_t)(k->kq[i] >> 16));
        uint8_t *rec = kn + (size_t)i * VSA_TABLE_KNOT_RECORD_SIZE;
        for (int c = 0; c < NC; c++) {
            vsa_put_le16(rec + 2u * c, (uint16_t)k->s[(size_t)i * NC + c]);
            vsa_put_le16(rec + 2u * (NC + c), (uint16_t)k->r[(size_t)i * NC + c]);
        }
        if (i % VSA_TABLE_CHECKPOINT_KNOTS == 0)
            for (int c = 0; c < NC; c++)
                vsa_put_le32(cp + (size_t)(i / VSA_TABLE_CHECKPOINT_KNOTS) * VSA_TABLE_CHECKPOINT_SIZE + 4u * c,
                             (uint32_t)k->P[(size_t)i * NC + c]);
    }
    vsa_put_le32(b + size - 4, vsa_crc32(b, size - 4));
}

/* The error budget of everything but the interpolation itself (vsa_interp.c,
 * items (2)-(4)), the largest over the table's segments, per channel, rad:
 * knot rounding 0.5, slope rounding h 2^(e-3), the binary32 evaluation
 * (vsa_ref_float_bound), the command's rounding 0.5 count. */
static void quantisation_budget(const vsa_table *t, double *out)
{
    for (int c = 0; c < NC; c++) {
        double worst = 0.0;
        for (uint32_t i = 0; i < t->knot_count; i++) {
            const double h = (double)vsa_table_segment_length(t, i) / TWO_POW_32;
            const double b = 1.0 + h * ldexp(1.0, (int)t->ch[c].slope_shift - 3) + vsa_ref_float_bound(t, i, (unsigned)c);
            worst = fmax(worst, b);
        }
        out[c] = worst * VSA_RAD_PER_COUNT;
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

/* Insert the midpoint (on the Q0.16 grid) of segment i into kq (n + 1 entries,
 * capacity n + 2). Returns 0, or -1 when the segment is one step long. */
static int split_segment(uint64_t *kq, uint32_t *n, uint32_t i)
{
    const uint64_t mid = ((kq[i] + kq[i + 1]) / (2 * PHASE_STEP)) * PHASE_STEP;
    if (mid <= kq[i]) return -1;
    memmove(kq + i + 2, kq + i + 1, (*n - i) * sizeof *kq);
    kq[i + 1] = mid;
    (*n)++;
    return 0;
}

/* Measure the finished table as the executor runs it (the cursor, counts)
 * against the reference on the dense grid and against the input rows.
 * Returns the channel whose interpolant leaves a limit by more than the
 * tolerance, or -1; *beyond the distance. */
static int measure(const vsa_table *t, const grid *meas, const double *u, const double *phi, size_t n_rows,
                   const meta *md, double *err, double *err_rows, double *beyond)
{
    vsa_interp_cursor cur;
    int32_t p[NC];
    int outside = -1;
    *beyond = 0.0;
    vsa_interp_init(&cur, t, 0u);
    for (int c = 0; c < NC; c++) err[c] = err_rows[c] = 0.0;
    for (size_t j = 0; j < meas->n; j++) {
        vsa_interp_eval(&cur, vsa_ref_phase_from_double(meas->u[j]), p, NULL);
        for (int c = 0; c < NC; c++) {
            const double v = vsa_pos_to_rad(p[c]);
            err[c] = fmax(err[c], fabs(v - meas->ref[j * NC + c]));
            /* between knots the interpolant may leave a limit the path rests on by
             * no more than it may differ from the path: the tolerance */
            const double b = v < md->pos_min[c] ? md->pos_min[c] - v : v - md->pos_max[c];
            if (b > md->tolerance && b > *beyond) {
                outside = c;
                *beyond = b;
            }
        }
    }
    for (size_t r = 0; r < n_rows; r++) {
        const double uu = u[r];
        vsa_interp_eval(&cur, vsa_ref_phase_from_double(uu >= 1.0 ? 0.0 : uu), p, NULL);
        for (int c = 0; c < NC; c++) {
            const double v = vsa_pos_to_rad(p[c]) + (uu >= 1.0 ? VSA_TWO_PI * md->winding[c] : 0.0);
            err_rows[c] = fmax(err_rows[c], fabs(v - phi[r * NC + c]));
        }
    }
    return outside;
}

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
    if (!(par->tolerance > 0.0 && par->tolerance <= 1.0) || !isfinite(par->cost) || fabs(par->cost) > 1e300 ||
        par->max_knots < VSA_MIN_KNOTS || par->max_knots > VSA_MAX_KNOTS) {
        REPORT("tolerance must be in (0, 1] rad, cost finite, max_knots in [%u, %u]", VSA_MIN_KNOTS, VSA_MAX_KNOTS);
        return VSA_WRITER_ERR_ARG;
    }
    const double tol = par->tolerance;
    if (tol < VSA_RAD_PER_COUNT) {
        REPORT("tolerance %.3g rad is below what commands in counts can meet: one count, %.3g rad (half a count "
               "at the knots, half a count in the command)",
               tol, VSA_RAD_PER_COUNT);
        return VSA_WRITER_ERR_ARG;
    }
    const double max_abs_pos = (double)VSA_MAX_ABS_POS_COUNTS * VSA_RAD_PER_COUNT;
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
        if (!(md.pos_max[c] > md.pos_min[c]) || fabs(md.pos_min[c]) > max_abs_pos || fabs(md.pos_max[c]) > max_abs_pos) {
            REPORT("%s: position limits [%g, %g] empty or beyond +-%g rad", ch_name[c], md.pos_min[c], md.pos_max[c],
                   max_abs_pos);
            return VSA_WRITER_ERR_ARG;
        }
        /* count limits inside the rad limits */
        md.lim_min[c] = (int32_t)ceil(md.pos_min[c] * VSA_COUNTS_PER_RAD);
        md.lim_max[c] = (int32_t)floor(md.pos_max[c] * VSA_COUNTS_PER_RAD);
        if (!(md.lim_max[c] > md.lim_min[c])) {
            REPORT("%s: position limits [%g, %g] narrower than a count", ch_name[c], md.pos_min[c], md.pos_max[c]);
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
    knots kn = {0};
    uint8_t *buf = NULL;
    if (spline_build(&sp, u, phi, n_rows, md.winding) != 0 || grid_build(&sel, &sp, u, n_rows, 16, 0.0) != 0 ||
        grid_build(&meas, &sp, u, n_rows, 32, 0.5) != 0) {
        REPORT("out of memory");
        goto done;
    }
    /* Selection on one grid, verification on another (offset, twice as dense,
     * plus the input rows), of the table as the executor evaluates it: if
     * verification finds more than the tolerance, the selection limit is
     * tightened and the search repeated. The selection leaves room for the
     * quantisation and evaluation budget (vsa_interp.c), first estimated at
     * 1.5 counts; when a table's own budget turns out larger and it misses the
     * tolerance, the selection is repeated with that budget before the limit
     * itself is tightened. */
    double margin = 0.95, budget = 1.5 * VSA_RAD_PER_COUNT;
    for (int attempt = 0; attempt < 12; attempt++) {
        free(kq), free(buf);
        kq = NULL, buf = NULL;
        const double limit = margin * tol - budget;
        if (!(limit > 0.0)) break;
        uint32_t n = select_knots_greedy(&sp, &sel, limit, par->max_knots, &kq);
        uint64_t *kq2 = NULL;
        uint32_t n2 = select_knots(&sp, &sel, limit, par->max_knots, &kq2);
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
        /* A residual beyond int16 (a segment moving too far from its trapezoid
         * prediction) splits that segment. */
        long bad;
        uint32_t splits = 0;
        for (;;) {
            bad = quantise(&sp, kq, n, &md, &kn);
            if (bad <= 0) break;
            uint64_t *nk = realloc(kq, (n + 2) * sizeof *kq);
            if (!nk) {
                bad = -1;
                break;
            }
            kq = nk;
            splits++;
            if (n + 1 > par->max_knots || split_segment(kq, &n, (uint32_t)(bad - 1)) != 0) {
                REPORT("segment %ld cannot be split further to fit the residual format", bad - 1);
                st = VSA_WRITER_ERR_TOLERANCE;
                goto done;
            }
        }
        if (bad < 0) goto done;
        double slope[NC];
        interp_max_slope(&kn, &md, slope);
        for (int c = 0; c < NC; c++) {
            const double m = ceil(slope[c] * (1.0 + 1e-12)) + 1.0;
            if (!(m <= (double)VSA_MAX_SLOPE_COUNTS)) {
                REPORT("%s: max |dphi/du| %.4g rad per unit phase beyond the format's %.4g", ch_name[c],
                       slope[c] * VSA_RAD_PER_COUNT, (double)VSA_MAX_SLOPE_COUNTS * VSA_RAD_PER_COUNT);
                st = VSA_WRITER_ERR_ARG;
                goto done;
            }
            md.max_slope[c] = (uint32_t)m;
        }
        const size_t size = VSA_TABLE_FILE_SIZE(n);
        buf = malloc(size);
        if (!buf) goto done;
        serialise(buf, &kn, &md);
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
        double err[NC], err_rows[NC], beyond, qb[NC];
        const int outside = measure(&t, &meas, u, phi, n_rows, &md, err, err_rows, &beyond);
        if (outside >= 0) {
            REPORT("%s: the interpolated path leaves the limits [%g, %g] by %.3g rad, more than the tolerance %.3g rad",
                   ch_name[outside], md.pos_min[outside], md.pos_max[outside], beyond, tol);
            st = VSA_WRITER_ERR_LIMITS;
            goto done;
        }
        quantisation_budget(&t, qb);
        int ok = 1;
        double table_budget = 0.0;
        md.max_error_all = 0.0;
        for (int c = 0; c < NC; c++) {
            md.max_error[c] = fmax(err[c], err_rows[c]);
            if (md.max_error[c] > tol) ok = 0;
            md.max_error_all = fmax(md.max_error_all, md.max_error[c]);
            table_budget = fmax(table_budget, qb[c]);
        }
        if (!ok) {
            if (table_budget > budget) budget = table_budget;
            else margin *= 0.8;
            continue;
        }
        serialise(buf, &kn, &md); /* now with the measured errors */
        rep->size_bytes = size;
        rep->knot_count = n;
        rep->dense_points = (uint32_t)(meas.n + n_rows);
        rep->residual_splits = splits;
        for (int c = 0; c < NC; c++) {
            rep->max_error[c] = md.max_error[c];
            rep->max_error_rows[c] = err_rows[c];
            rep->max_abs_slope[c] = md.max_slope[c] * VSA_RAD_PER_COUNT;
            rep->pos_resolution[c] = VSA_RAD_PER_COUNT;
            rep->slope_resolution[c] = ldexp(1.0, md.slope_shift[c]) * VSA_RAD_PER_COUNT;
            rep->budget[c] = qb[c];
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
    free(kq), free(buf);
    knots_free(&kn);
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
    double worst = 0.0, budget = 0.0;
    for (int c = 0; c < NC; c++) worst = fmax(worst, r->max_error[c]), budget = fmax(budget, r->budget[c]);
    fprintf(f, "table: %zu bytes, %u knots, max error %.3g rad (measured at %u points, as the executor evaluates it; "
               "quantisation and evaluation budget %.2g rad)\n",
            r->size_bytes, r->knot_count, worst, r->dense_points, budget);
    for (int c = 0; c < NC; c++)
        fprintf(f, "  %s: max error %.3g rad (at rows %.3g), winding %d, max |dphi/du| %.4g rad, slope step %.3g rad\n",
                ch_name[c], r->max_error[c], r->max_error_rows[c], r->winding[c], r->max_abs_slope[c],
                r->slope_resolution[c]);
}
