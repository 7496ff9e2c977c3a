/*
 * vsa_profile.h -- start-up ramp and smoothing profiles, as pure functions.
 *
 * Spec: SYSTEM.md "Executor" (start-up: ramp smoothly, speed-limited, from the
 * measured positions to the table's path).
 *
 * The ramp moves every channel from `from` to `to` along the same smoothstep
 * s(x) = 3x^2 - 2x^3 in the same number of ticks, so all channels arrive
 * together with zero speed. Peak speed of channel c is 1.5 |to_c - from_c| / T;
 * vsa_ramp_ticks() picks the shortest T that keeps it within vmax_c.
 * Constant time, no allocation, no state besides the caller's arrays.
 */
#ifndef VSA_PROFILE_H
#define VSA_PROFILE_H

#include <stddef.h>
#include <stdint.h>

#include "vsa_config.h"

#ifdef __cplusplus
extern "C" {
#endif

/* s(x) = 3x^2 - 2x^3 clamped to [0,1] outside; s'(x) = 6x(1-x). */
double vsa_smoothstep(double x);
double vsa_smoothstep_d(double x);

/* Ticks a ramp needs so that no channel exceeds vmax[c] (rad/s), at least
 * min_ticks. tick_s > 0, vmax[c] > 0 required; a channel with vmax <= 0 or a
 * non-finite distance makes the function return UINT32_MAX (refuse to ramp).
 * Result saturates at UINT32_MAX - 1 for valid input. */
uint32_t vsa_ramp_ticks(const double from[VSA_NUM_CHANNELS], const double to[VSA_NUM_CHANNELS],
                        const double vmax[VSA_NUM_CHANNELS], double tick_s, uint32_t min_ticks);

/* Position and speed (rad/s) at tick k of a ramp of n ticks (k >= n gives `to`
 * with speed 0; n == 0 likewise). pos/vel may alias neither from nor to. */
void vsa_ramp_eval(const double from[VSA_NUM_CHANNELS], const double to[VSA_NUM_CHANNELS], uint32_t n,
                   uint32_t k, double tick_s, double pos[VSA_NUM_CHANNELS], double vel[VSA_NUM_CHANNELS]);

#ifdef __cplusplus
}
#endif
#endif /* VSA_PROFILE_H */
