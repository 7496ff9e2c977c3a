/*
 * vsa_ref.h -- the double-precision reference evaluation of a table, for host
 * tools and tests.
 *
 * Spec: SYSTEM.md "Executor" (the host build may keep a double reference
 * implementation for tools and tests); format in executor/TABLE_FORMAT.md.
 *
 * The same interpolant as vsa_interp.h, evaluated in binary64 from the exact
 * integer knot data, in rad: it is what the binary32 cursor approximates, and
 * the tests bound the difference by the error budget of vsa_interp.c
 * (vsa_ref_float_bound). Only with VSA_DOUBLE_VIEW (vsa_config.h); the
 * Cortex-M4F image does not use it. Pure, reentrant, allocation-free; takes a
 * table vsa_table_open() accepted (anything else is undefined).
 */
#ifndef VSA_REF_H
#define VSA_REF_H

#include <stdint.h>

#include "vsa_table.h"

#if VSA_DOUBLE_VIEW

#ifdef __cplusplus
extern "C" {
#endif

#define VSA_TWO_PI 6.28318530717958647692

/* All channels at phase q (Q0.64): pos[c] = phi_c(u) in rad (in-cycle),
 * dpos[c] = dphi_c/du in rad per unit phase. Either output may be NULL.
 * Complexity: one segment search and one knot decode chain (bounded by
 * VSA_TABLE_CHECKPOINT_KNOTS). */
void vsa_ref_eval_q64(const vsa_table *table, uint64_t q, double pos[VSA_NUM_CHANNELS], double dpos[VSA_NUM_CHANNELS]);

/* Same at a real phase u, reduced into [0,1) first (u = 1 gives u = 0,
 * non-finite u gives u = 0). */
void vsa_ref_eval(const vsa_table *table, double u, double pos[VSA_NUM_CHANNELS], double dpos[VSA_NUM_CHANNELS]);

/* Q0.64 phase nearest below u reduced into [0,1) (NaN or |u| > 1e15 give 0). */
uint64_t vsa_ref_phase_from_double(double u);

/* Knot i's position (rad) and slope dphi/du (rad per unit phase) on channel c.
 * i < knot_count and c < VSA_NUM_CHANNELS required (else both outputs are 0).
 * Outputs may be NULL. */
void vsa_ref_knot(const vsa_table *table, uint32_t i, uint32_t c, double *pos, double *slope);

/* Whether table b may replace a running table a at a cycle boundary: same
 * windings, and at u = 0 positions within pos_tol rad, slopes within slope_tol
 * rad per unit phase (vsa_interp_compatible in rad). Returns 1 or 0; *channel
 * (may be NULL) gets the first offending channel or -1. */
int vsa_ref_compatible(const vsa_table *a, const vsa_table *b, double pos_tol, double slope_tol, int *channel);

/* The a-priori bound, in counts, on |cursor position before rounding - exact
 * interpolant| on segment i, channel c, from the error budget in vsa_interp.c
 * (binary32 coefficients, Horner, the phase's rounding to t, the Q0.32
 * truncation of the phase). i < knot_count, c < VSA_NUM_CHANNELS required. */
double vsa_ref_float_bound(const vsa_table *table, uint32_t i, unsigned c);

#ifdef __cplusplus
}
#endif

#endif /* VSA_DOUBLE_VIEW */
#endif /* VSA_REF_H */
