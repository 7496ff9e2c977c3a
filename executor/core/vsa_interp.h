/*
 * vsa_interp.h -- evaluating a validated table in the executor's numeric
 * profile: a cursor that follows the phase, int32 positions in counts and
 * binary32 slopes, O(1) per tick, no double.
 *
 * Spec: SYSTEM.md "Lookup table" (C1, periodic across the wrap, constant time
 * per step) and "Executor" (integer phase and turn counts, float32 on
 * segment-local values, no double precision in the MCU build); format in
 * executor/TABLE_FORMAT.md; units in vsa_units.h.
 *
 * Interpolant on segment i, from knot u_i to u_{i+1} (u_n = 1 closes onto knot 0
 * with position P_0 + k turns and slope M_0), h = u_{i+1} - u_i,
 * t = (u - u_i) / h in [0,1), A_0 = h M_i, A_1 = h M_{i+1}, D = P_{i+1} - P_i:
 *     phi(u) = P_i + ((c3 t + c2) t + c1) t,
 *     c1 = A_0,  c2 = 3 D - 2 A_0 - A_1,  c3 = A_0 + A_1 - 2 D
 * which is the cubic Hermite h00 P_i + h10 A_0 + h01 P_{i+1} + h11 A_1
 * (TABLE_FORMAT.md "Interpolation") written around P_i. It passes through every
 * knot exactly with the stored slope, so it is C1 everywhere, including the
 * wrap; its derivative is dphi/du = ((3 c3 t + 2 c2) t + c1) / h.
 *
 * The numeric profile (the error budget is in vsa_interp.c, next to the code):
 *   - the phase is the integer Q0.64 of vsa_phase; only its top 32 bits reach
 *     the evaluation (Q0.32 offset within the segment);
 *   - P_i is an int32 count; c1..c3 are binary32 counts relative to P_i,
 *     computed once when the cursor enters a segment (as a PVT drive does when
 *     a point becomes active); Horner per channel on t in binary32, laid out
 *     channel-major so the compiler vectorises the six channels on the host;
 *   - the position returned is P_i + round(poly), an int32 in-cycle count: the
 *     caller adds whole turns as integers (vsa_pos_add), so accumulated turns
 *     never enter a float (a float angle would be coarser than the tolerance
 *     after about 170 cycles);
 *   - the slope is binary32 counts per unit phase (speed = slope * du/dt).
 * Same operations in the same order on every IEEE-754 binary32 target
 * (contraction off, round to nearest): the host and the Cortex-M4F give
 * bit-identical results (checked tick by tick by `make m4-test`).
 *
 * All functions take a table vsa_table_open() accepted; passing anything else
 * is undefined unless stated. Allocation-free, no OS calls; a cursor belongs to
 * one thread, a table may be shared.
 */
#ifndef VSA_INTERP_H
#define VSA_INTERP_H

#include <stdint.h>

#include "vsa_table.h"
#include "vsa_units.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Cursor over a table: the segment the last evaluated phase lies in, with its
 * knot positions and polynomial coefficients. Fill only with vsa_interp_init();
 * read-only for the caller otherwise. */
typedef struct {
    const vsa_table *table;
    uint32_t seg;                   /* segment index i (knot i to knot i + 1) */
    uint32_t u0;                    /* segment start, Q0.32 */
    uint32_t len;                   /* segment length, Q0.32, > 0 */
    float inv_len;                  /* 1 / len */
    /* per channel, VSA_EVAL_LANES lanes (vsa_config.h; lanes past the channels are 0) */
    int32_t p0[VSA_EVAL_LANES];     /* P_i, counts */
    int32_t p1[VSA_EVAL_LANES];     /* P_{i+1} (the closing segment: P_0 + k turns), counts */
    float c1[VSA_EVAL_LANES];       /* phi(t) - P_i = ((c3 t + c2) t + c1) t, counts */
    float c2[VSA_EVAL_LANES];
    float c3[VSA_EVAL_LANES];
    float d1[VSA_EVAL_LANES];       /* dphi/du = (d3 t + d2) t + d1, counts per unit phase */
    float d2[VSA_EVAL_LANES];
    float d3[VSA_EVAL_LANES];
    /* Bounds over the segment of what the evaluation returns there (the binary32
     * arithmetic and the rounding included; derivation in vsa_interp.c), for a
     * caller that skips a check the bound proves passed (vsa_exec.c):
     *     |pos[c] - p0[c]| <= reach[c] counts,  |slope[c]| <= slope_max (every c) */
    float reach[VSA_EVAL_LANES];
    float slope_max;
    /* counters that only go up: how the cursor moved */
    uint32_t advances;              /* entered the next segment (one knot decoded) */
    uint32_t seeks;                 /* searched the index and decoded from a checkpoint */
} vsa_interp_cursor;

typedef enum {
    VSA_INTERP_OK = 0,
    VSA_INTERP_ERR_NULL /* cursor or table NULL, or the table was not validated */
} vsa_interp_status;

/* Bind the cursor to a validated table and seek to phase q (Q0.64). Use at
 * start, after RESUME, and to switch to a new table (a swap at a cycle
 * boundary: q = 0). Returns VSA_INTERP_ERR_NULL (cursor untouched) when cur or
 * table is NULL or table->knots is NULL (not validated).
 * Complexity: as vsa_interp_seek(). */
vsa_interp_status vsa_interp_init(vsa_interp_cursor *cur, const vsa_table *table, uint64_t q);

/* Random access: move the cursor to the segment holding q (Q0.64), decode its
 * knots from the nearest checkpoint and compute its coefficients. Requires an
 * initialised cursor. Complexity: bounded, independent of where the cursor
 * was: one index cell, a binary search of at most ceil(log2(VSA_MAX_KNOTS))
 * steps (one or two in practice), at most VSA_TABLE_CHECKPOINT_KNOTS - 1 knot
 * decodes, one division and six coefficient sets. */
void vsa_interp_seek(vsa_interp_cursor *cur, uint64_t q);

/* Evaluate all channels at phase q (Q0.64), moving the cursor there first: no
 * work when q is in the current segment, one knot decode and one coefficient
 * computation when it is in the next one (the executor's case: the phase moves
 * forward by less than a segment per tick, including across the wrap from the
 * last segment to the first), vsa_interp_seek() otherwise.
 * pos[c]: phi_c(u), the in-cycle position in counts (int32, vsa_units.h);
 * slope[c]: dphi_c/du in counts per unit phase (multiply by du/dt, cycles per
 * second, for counts per second). Either output may be NULL.
 * Fails: never. Complexity: constant (see above); six Horner evaluations. */
void vsa_interp_eval(vsa_interp_cursor *cur, uint64_t q, int32_t pos[VSA_NUM_CHANNELS],
                     float slope[VSA_NUM_CHANNELS]);

/* vsa_interp_eval into arrays of VSA_EVAL_LANES lanes (vsa_config.h), both
 * required: no copy; lanes past the channels hold 0. For the executor's tick,
 * which works on the lanes too. */
void vsa_interp_eval_lanes(vsa_interp_cursor *cur, uint64_t q, int32_t pos[VSA_EVAL_LANES],
                           float slope[VSA_EVAL_LANES]);

/* The same at any phase without a caller-owned cursor (tools, tests, checks at
 * u = 0): seeks a local cursor, so the result is bit-identical to a cursor's.
 * Complexity: as vsa_interp_seek(). */
void vsa_interp_eval_at(const vsa_table *table, uint64_t q, int32_t pos[VSA_NUM_CHANNELS],
                        float slope[VSA_NUM_CHANNELS]);

/* Index i of the segment holding phase32 (Q0.32): the largest i with
 * u_i <= phase32. The reader's uniform-cell index (VSA_INDEX_BITS) gives the
 * knots of phase32's cell; a binary search among them follows: at most
 * ceil(log2(VSA_MAX_KNOTS)) + 1 iterations, in practice one or two. */
uint32_t vsa_interp_segment(const vsa_table *table, uint32_t phase32);

/* Whether table b may replace a running table a at a cycle boundary without a
 * jump: same windings, and at u = 0 every channel's position differs by at most
 * pos_tol counts and its slope by at most slope_tol counts per unit phase.
 * Returns 1 when compatible, 0 otherwise (also for a NULL or unvalidated
 * table); *channel (may be NULL) receives the first offending channel or -1.
 * Complexity: two seeks. */
int vsa_interp_compatible(const vsa_table *a, const vsa_table *b, uint32_t pos_tol, float slope_tol, int *channel);

#ifdef __cplusplus
}
#endif

#endif /* VSA_INTERP_H */
