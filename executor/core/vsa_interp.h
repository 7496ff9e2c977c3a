/*
 * vsa_interp.h -- evaluating a validated table: positions and speeds of all six
 * channels at a phase, in constant time.
 *
 * Spec: SYSTEM.md "Lookup table" (C1, periodic across the wrap, constant time
 * per step); format in executor/TABLE_FORMAT.md.
 *
 * Interpolant on segment i, from knot u_i to u_{i+1} (u_n = 1 closes onto knot 0
 * with position p_0 + 2*pi*k and slope m_0), with h = u_{i+1} - u_i and
 * t = (u - u_i) / h in [0,1):
 *     phi(u)  = h00(t) p_i + h10(t) h m_i + h01(t) p_{i+1} + h11(t) h m_{i+1}
 *     h00 = 2t^3 - 3t^2 + 1, h10 = t^3 - 2t^2 + t, h01 = -2t^3 + 3t^2, h11 = t^3 - t^2
 * It passes through every stored knot exactly and its derivative equals the
 * stored slope there, so it is C1 everywhere, including the wrap.
 *
 * Positions returned are "in-cycle" values phi(u) for u in [0,1); the executor
 * adds 2*pi*k per completed cycle to keep winding joints continuous.
 *
 * All functions are pure, reentrant, allocation-free and take a table that
 * vsa_table_open() accepted; passing anything else is undefined.
 */
#ifndef VSA_INTERP_H
#define VSA_INTERP_H

#include <stdint.h>

#include "vsa_table.h"

#ifdef __cplusplus
extern "C" {
#endif

#define VSA_TWO_PI 6.28318530717958647692

/* Index i of the segment holding phase32 (Q0.32): the largest i with
 * u_i <= phase32. The reader's uniform-cell index (VSA_INDEX_BITS) gives the
 * knots of phase32's cell; a binary search among them follows: at most
 * ceil(log2(VSA_MAX_KNOTS)) + 1 iterations, in practice one or two (a few knots
 * per cell). Never a linear scan. Requires a validated table. */
uint32_t vsa_table_segment(const vsa_table *table, uint32_t phase32);

/* Evaluate all channels at phase q (Q0.64: u = q / 2^64, so every phase in
 * [0,1) is representable and the phase accumulator's full precision is used).
 * pos[c]: phi_c(u) in rad; dpos[c]: dphi_c/du in rad per unit phase (multiply by
 * du/dt for rad/s). Either output may be NULL.
 * Fails: never (a validated table has h > 0 on every segment).
 * Complexity: constant (one bounded binary search + 6 cubic evaluations). */
void vsa_table_eval_q64(const vsa_table *table, uint64_t q, double pos[VSA_NUM_CHANNELS],
                        double dpos[VSA_NUM_CHANNELS]);

/* Same at a real phase u; u is reduced into [0,1) first (u = 1 gives u = 0,
 * non-finite u gives u = 0). For tools and tests; the executor uses the Q0.64
 * form. Constant time. */
void vsa_table_eval(const vsa_table *table, double u, double pos[VSA_NUM_CHANNELS],
                    double dpos[VSA_NUM_CHANNELS]);

/* Q0.64 phase nearest to u in [0,1) (u reduced modulo 1 first). */
uint64_t vsa_phase_from_double(double u);

/* Whether table b may replace a running table a at a cycle boundary without a
 * jump: same windings, and at u = 0 every channel's position differs by at most
 * pos_tol (rad) and slope by at most slope_tol (rad per unit phase).
 * Returns 1 when compatible, 0 otherwise; *channel (may be NULL) receives the
 * first offending channel or -1. Constant time. */
int vsa_table_compatible(const vsa_table *a, const vsa_table *b, double pos_tol, double slope_tol,
                         int *channel);

#ifdef __cplusplus
}
#endif
#endif /* VSA_INTERP_H */
