/* vsa_interp.c -- the cursor: periodic C1 cubic Hermite evaluation in int32
 * counts and binary32; see vsa_interp.h.
 *
 * ---- Error budget of the numeric profile --------------------------------
 *
 * What the executor commands, P_i + round(x(t^)), differs from the planner's
 * path by the sum of (all in counts of 2^-20 turn, 1 count = 5.99e-6 rad;
 * u = 2^-24, the binary32 unit roundoff; segment i, channel c, h its length in
 * unit phase, D = P_{i+1} - P_i, A_0 = h M_i, A_1 = h M_{i+1}, c1..c3 the exact
 * coefficients of vsa_interp.h):
 *
 *  (1) interpolation: the exact Hermite through the reference path's values and
 *      slopes at the knots, against the path. The writer chooses the knots so
 *      this stays within its selection limit (executor/host/table_writer.h).
 *  (2) table quantisation (TABLE_FORMAT.md "Knot values"):
 *      - P_i is the reference value rounded to a count: <= 0.5 at each knot,
 *        and <= 0.5 between knots because the Hermite weights of the two
 *        positions, h00 and h01, are >= 0 and sum to 1;
 *      - M_i is rounded to a multiple of 2^e (e the channel's slope shift):
 *        <= 2^(e-1) per knot, <= h 2^(e-1) / 4 = h 2^(e-3) between knots
 *        because |h10| + |h11| = t (1 - t) <= 1/4;
 *      - the residuals and checkpoints are exact integers (decoding adds no
 *        error: every reader gets the same P_i).
 *  (3) binary32 evaluation on segment-local values (this file): the values are
 *      relative to P_i, so their size is one segment's motion, never the
 *      absolute angle. With every binary32 operation rounding by at most u:
 *      - the coefficients (D, M to binary32, h M with h exact as len is a
 *        multiple of 2^16, then two additions each):
 *            |dc1| <= 2.01 u |A_0|,  |dc2| <= 4.1 u (3|D| + 2|A_0| + |A_1|),
 *            |dc3| <= 4.1 u (2|D| + |A_0| + |A_1|);  t^k <= 1 carries them over;
 *      - Horner, five operations on t in [0,1]: <= 5.01 u (|c1| + |c2| + |c3|);
 *      - t^ = fl(fl(off) fl(1/len)) is t (1 + theta), |theta| <= 3.01 u, which
 *        moves the value by <= 3.01 u (|c1| + 2|c2| + 3|c3|) (the largest
 *        |dx/dt| on [0,1]);
 *      - only the top 32 bits of the Q0.64 phase are used: <= 2^-32 max|dphi/du|.
 *      Sum, the bound vsa_ref_float_bound() computes for each segment:
 *        u (20.5|D| + 14.4|A_0| + 8.2|A_1| + 8.1|c1| + 11.1|c2| + 14.1|c3|)
 *          + 2^-32 max_slope.
 *      On the reference tables (gamma = 2, 10) that bound is at most 0.10 and
 *      0.22 counts (`make bench`); measured on the synthetic paths, the cursor
 *      departs from the exact interpolant by at most 0.009 counts beyond the
 *      half count of item (4) (executor/test/interp_test.cc).
 *  (4) rounding the command to a count: <= 0.5 (+ u |x| from the half added
 *      before truncation; |x| < 2^29 because the reader bounds every segment,
 *      vsa_table.h VSA_TABLE_ERR_SEGMENT).
 * (2)-(4) together stay below 1 + h 2^(e-3) + (3) + u |x| counts: 1.39 and
 * 1.56 counts = 8.3e-6 and 9.4e-6 rad on the reference tables, against the
 * tolerance 1e-4 rad:
 * the writer selects knots for (1) <= 0.95 tolerance - that bound, then
 * evaluates the finished table with this code at 32 points per input interval
 * and at every input row and refuses it (tightening the selection) unless the
 * whole chain (1)-(4) is within the tolerance.
 *
 * Why the turns never enter a float: the cursor returns in-cycle counts
 * (|P| <= 2^30); the executor adds k turns per completed cycle as an int32
 * (vsa_pos_add, modular like the bus). A binary32 angle after N cycles of one
 * turn would have a spacing of 2 pi N 2^-24 rad: coarser than 1e-4 rad after
 * about 170 cycles. Here the binary32 values never exceed one segment's motion
 * and the error above does not grow with time.
 *
 * Identical on every IEEE-754 binary32 target: the same operations in the same
 * order (the build disables contraction into fused multiply-adds), conversions
 * int->float round to nearest, float->int truncates. */
#include "vsa_interp.h"

#include "vsa_math.h"
#include "vsa_units.h"


uint32_t vsa_interp_segment(const vsa_table *t, uint32_t phase32)
{
    /* Invariant: phase[lo] <= p < phase[hi] (phase[n] taken as 2^16), in Q0.16.
     * The cell index bounds both: every knot in between lies in this cell. The
     * loop halves hi - lo, so it runs at most ceil(log2(VSA_MAX_KNOTS)) times,
     * and about log2(knots per cell) + 1 times in practice. */
    const uint32_t p = phase32 >> 16;
    const uint32_t cell = (VSA_INDEX_BITS > 0) ? (p >> (16 - VSA_INDEX_BITS)) : 0u;
    uint32_t lo = t->index[cell];
    uint32_t hi = (uint32_t)t->index[cell + 1u] + 1u;
    if (hi > t->knot_count) hi = t->knot_count;
    while (hi - lo > 1u) {
        const uint32_t mid = lo + (hi - lo) / 2u;
        if ((uint32_t)vsa_table_le16(t->phases + VSA_TABLE_PHASE_SIZE * mid) <= p)
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

/* The bounds of vsa_interp_cursor (reach, slope_max) from the coefficients.
 * For t in [0,1) (t^ = fl(off fl(1/len)) < 1 - 2^-17 since off <= len - 2^16)
 * the exact polynomials are at most S = |c1| + |c2| + |c3| and
 * |d1| + |d2| + |d3|; Horner's five (three) roundings make the computed value
 * at most S (1 + 6 u), u = 2^-24; the two binary32 additions forming S lose at
 * most 2 u, so fl(S) (1 + 2^-20) rounded once more covers them with room
 * (16 u > 6 u + 3 u). The position then rounds to a count: at most 1 more,
 * which the + 2 covers (for a large S, where + 2 may round away, the relative
 * margin, >= 32 counts, does). */
static void segment_bounds(vsa_interp_cursor *cur)
{
    const float margin = 1.0f + 9.5367431640625e-07f; /* 1 + 2^-20 */
    float slope_max = 0.0f;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        cur->reach[c] = ((vsa_fabsf(cur->c1[c]) + vsa_fabsf(cur->c2[c])) + vsa_fabsf(cur->c3[c])) * margin + 2.0f;
        const float m = ((vsa_fabsf(cur->d1[c]) + vsa_fabsf(cur->d2[c])) + vsa_fabsf(cur->d3[c])) * margin;
        if (m > slope_max || m != m) slope_max = m; /* a NaN stays: no bound */
    }
    cur->slope_max = slope_max;
}

/* Segment seg with its start positions p0 known: decode P_{i+1}, compute the
 * coefficients (vsa_interp.h; the operation order is part of the contract,
 * see the budget above). */
static void enter(vsa_interp_cursor *cur, uint32_t seg)
{
    const vsa_table *t = cur->table;
    int32_t m0[VSA_NUM_CHANNELS], m1[VSA_NUM_CHANNELS];
    cur->seg = seg;
    cur->u0 = vsa_table_knot_phase(t, seg);
    cur->len = vsa_table_segment_length(t, seg);
    vsa_table_segment_decode(t, seg, cur->p0, m0, m1, cur->p1);
    const float len = (float)cur->len; /* a multiple of 2^16 below 2^32: exact */
    cur->inv_len = 1.0f / len;
    const float h = len * VSA_F32_2POWM32, inv_h = cur->inv_len * VSA_F32_2POW32;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        const float d = (float)(cur->p1[c] - cur->p0[c]);
        const float a0 = h * (float)m0[c];
        const float a1 = h * (float)m1[c];
        const float c1 = a0, c2 = (3.0f * d - 2.0f * a0) - a1, c3 = (a0 + a1) - 2.0f * d;
        cur->c1[c] = c1;
        cur->c2[c] = c2;
        cur->c3[c] = c3;
        cur->d1[c] = c1 * inv_h;
        cur->d2[c] = (2.0f * c2) * inv_h;
        cur->d3[c] = (3.0f * c3) * inv_h;
    }
    segment_bounds(cur);
}

void vsa_interp_seek(vsa_interp_cursor *cur, uint64_t q)
{
    const uint32_t seg = vsa_interp_segment(cur->table, (uint32_t)(q >> 32));
    vsa_table_positions(cur->table, seg, cur->p0);
    enter(cur, seg);
    cur->seeks++;
}

vsa_interp_status vsa_interp_init(vsa_interp_cursor *cur, const vsa_table *table, uint64_t q)
{
    if (cur == NULL || table == NULL || table->knots == NULL) return VSA_INTERP_ERR_NULL;
    uint8_t *b = (uint8_t *)cur;
    for (size_t i = 0; i < sizeof *cur; i++) b[i] = 0u;
    cur->table = table;
    vsa_interp_seek(cur, q);
    return VSA_INTERP_OK;
}

/* Into the next segment: its start is this one's end (minus k turns across the
 * wrap: P_n = P_0 + k turns). */
static void advance(vsa_interp_cursor *cur)
{
    const vsa_table *t = cur->table;
    const uint32_t next = (cur->seg + 1u < t->knot_count) ? cur->seg + 1u : 0u;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++)
        cur->p0[c] = (next == 0u) ? cur->p1[c] - t->ch[c].winding * VSA_POS_PER_TURN : cur->p1[c];
    enter(cur, next);
    cur->advances++;
}

/* Every lane at t: the same straight-line code for each, so the loop
 * vectorises on the host. The reader bounds each segment (|D| <= 2^28,
 * |h M| <= 2^29 counts), so |x| < 2^29: in the range of the short rounding
 * (vsa_math.h; halves away from zero, copysign a sign-bit operation). The
 * outputs never alias the cursor (restrict), which lets the loop vectorise. */
static inline void horner(const vsa_interp_cursor *restrict cur, float tt, int32_t p[restrict VSA_EVAL_LANES],
                          float m[restrict VSA_EVAL_LANES])
{
    for (unsigned c = 0; c < VSA_EVAL_LANES; c++) {
        const float x = ((cur->c3[c] * tt + cur->c2[c]) * tt + cur->c1[c]) * tt;
        p[c] = vsa_pos_add(cur->p0[c], vsa_round_f32_in_range(x));
        m[c] = (cur->d3[c] * tt + cur->d2[c]) * tt + cur->d1[c];
    }
}

/* The cursor into the segment holding q (q32 its top bits), q not in the
 * current one: the next segment, or a seek. */
static void move_into(vsa_interp_cursor *cur, uint64_t q, uint32_t q32)
{
    const vsa_table *t = cur->table;
    const uint32_t next = (cur->seg + 1u < t->knot_count) ? cur->seg + 1u : 0u;
    if ((uint32_t)(q32 - vsa_table_knot_phase(t, next)) < vsa_table_segment_length(t, next))
        advance(cur);
    else
        vsa_interp_seek(cur, q);
}

/* The cursor at q (vsa_interp_eval's move) and t there; inline, the move not. */
static inline float move_to(vsa_interp_cursor *cur, uint64_t q)
{
    const uint32_t q32 = (uint32_t)(q >> 32);
    uint32_t off = q32 - cur->u0; /* modular: below len exactly when q32 is in the segment */
    if (off >= cur->len) {
        move_into(cur, q, q32);
        off = q32 - cur->u0;
    }
    return (float)off * cur->inv_len;
}

void vsa_interp_eval_lanes(vsa_interp_cursor *cur, uint64_t q, int32_t pos[VSA_EVAL_LANES], float slope[VSA_EVAL_LANES])
{
    horner(cur, move_to(cur, q), pos, slope);
}

void vsa_interp_eval(vsa_interp_cursor *cur, uint64_t q, int32_t pos[VSA_NUM_CHANNELS], float slope[VSA_NUM_CHANNELS])
{
    const float tt = move_to(cur, q);
    int32_t p[VSA_EVAL_LANES];
    float m[VSA_EVAL_LANES];
    horner(cur, tt, p, m);
    if (pos != NULL) vsa_copy_channels(pos, p);
    if (slope != NULL) vsa_copy_channels_f32(slope, m);
}

void vsa_interp_eval_at(const vsa_table *table, uint64_t q, int32_t pos[VSA_NUM_CHANNELS], float slope[VSA_NUM_CHANNELS])
{
    vsa_interp_cursor cur;
    if (vsa_interp_init(&cur, table, q) != VSA_INTERP_OK) {
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
            if (pos != NULL) pos[c] = 0;
            if (slope != NULL) slope[c] = 0.0f;
        }
        return;
    }
    vsa_interp_eval(&cur, q, pos, slope);
}

int vsa_interp_compatible(const vsa_table *a, const vsa_table *b, uint32_t pos_tol, float slope_tol, int *channel)
{
    int32_t pa[VSA_NUM_CHANNELS], pb[VSA_NUM_CHANNELS];
    float ma[VSA_NUM_CHANNELS], mb[VSA_NUM_CHANNELS];
    if (channel != NULL) *channel = -1;
    if (a == NULL || b == NULL || a->knots == NULL || b->knots == NULL) return 0;
    vsa_interp_eval_at(a, 0u, pa, ma);
    vsa_interp_eval_at(b, 0u, pb, mb);
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        const int64_t dp = vsa_abs64((int64_t)pa[c] - (int64_t)pb[c]);
        const float dm = vsa_fabsf(ma[c] - mb[c]);
        if (a->ch[c].winding != b->ch[c].winding || dp > (int64_t)pos_tol || !(dm <= slope_tol)) {
            if (channel != NULL) *channel = (int)c;
            return 0;
        }
    }
    return 1;
}
