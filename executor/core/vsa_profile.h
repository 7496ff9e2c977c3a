/*
 * vsa_profile.h -- motion profiles as pure functions: the C2 start-up ramp
 * (quintic) and the length of a smooth deceleration under an acceleration bound.
 *
 * Spec: SYSTEM.md "Executor" (start-up: ramp smoothly, speed-limited, from the
 * measured positions to the table's path; "Motion safety": controlled stop with
 * bounded deceleration).
 *
 * Units are the core's (vsa_units.h): positions in counts (int32, 2^-20 turn),
 * speeds in counts/s, accelerations in counts/s^2, times in ticks. Segment-local
 * quantities (the ramp fraction x, the profile values) are float32; nothing here
 * uses double.
 *
 * The ramp moves every channel c from from[c] by dist[c] counts along the same
 * quintic s(x) = 10x^3 - 15x^4 + 6x^5, x = t / T in [0,1], so all channels
 * arrive together, and position, speed and acceleration are continuous at both
 * ends (s' = s'' = 0 at x = 0 and 1: a C2 join with standstill). Its peaks:
 *     speed        1.875 |d| / T           (s'  = 30 x^2 (1-x)^2, max at x = 1/2)
 *     acceleration 5.7735 |d| / T^2        (s'' = 60 x (1-x)(1-2x), max 10/sqrt(3)
 *                                           at x = 1/2 -+ sqrt(3)/6)
 * vsa_profile_ramp_ticks() picks the shortest T (whole ticks) that keeps both within the
 * given peaks on every channel.
 *
 * All functions are constant time, allocation-free and touch only their
 * arguments.
 */
#ifndef VSA_PROFILE_H
#define VSA_PROFILE_H

#include <stddef.h>
#include <stdint.h>

#include "vsa_config.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Peak of |s'(x)| and |s''(x)| of the quintic over [0,1]. */
#define VSA_PROFILE_QUINTIC_PEAK_D 1.875f
#define VSA_PROFILE_QUINTIC_PEAK_DD 5.7735027f
/* Peak of |s'(x)| of the smoothstep 3x^2 - 2x^3, the shape of every phase slew
 * (vsa_phase.h): a slew from rate r to 0 over S ticks changes the rate by at
 * most 1.5 r / S per tick. */
#define VSA_PROFILE_SMOOTHSTEP_PEAK_D 1.5f

/* Quintic s(x) = 10x^3 - 15x^4 + 6x^5, clamped: 0 for x <= 0 (and NaN), 1 for x >= 1. */
float vsa_profile_quintic(float x);

/* ds/dx = 30 x^2 (1-x)^2, 0 outside (0,1). */
float vsa_profile_quintic_d(float x);

/* Shortest ramp, in ticks, so that no channel exceeds vpeak[c] (counts/s) nor
 * apeak[c] (counts/s^2): the least n >= min_ticks with
 * 1.875 |dist[c]| <= vpeak[c] n tick_s and 5.7735 |dist[c]| <= apeak[c] (n tick_s)^2,
 * plus one tick against the float rounding. Requires tick_s > 0 and every
 * vpeak, apeak > 0 and finite; otherwise returns UINT32_MAX (refuse to ramp),
 * as it does when the ramp would need UINT32_MAX ticks or more. */
uint32_t vsa_profile_ramp_ticks(const int32_t dist[VSA_NUM_CHANNELS], const float vpeak[VSA_NUM_CHANNELS],
                        const float apeak[VSA_NUM_CHANNELS], float tick_s, uint32_t min_ticks);

/* Set-point of a ramp at fraction x in [0,1] moving at dx/dt = rate (1/s):
 * pos[c] = from[c] + round(dist[c] s(x)) (modulo 2^32, vsa_pos_add) and
 * vel[c] = round(dist[c] s'(x) rate) counts/s (vsa_round_f32 of vsa_math.h). x >= 1 gives exactly
 * from + dist with speed 0; x <= 0 gives from. pos/vel may not alias from/dist. */
void vsa_profile_ramp_eval(const int32_t from[VSA_NUM_CHANNELS], const int32_t dist[VSA_NUM_CHANNELS], float x, float rate,
                   int32_t pos[VSA_NUM_CHANNELS], int32_t vel[VSA_NUM_CHANNELS]);

/* Length S (ticks) of a smoothstep deceleration (vsa_phase_stop) from a
 * parameter rate of `rate` units per tick, such that the deceleration it adds
 * to each channel stays within amax[c] (counts/s^2), when the channel moves at
 * most slope[c] counts per unit of the parameter:
 *     S = ceil(1.5 max_c slope[c] rate / (amax[c] tick_s^2)), at least 1.
 * (The added deceleration of channel c is slope * |d rate/dt| <= slope * 1.5 rate
 * / (S tick_s^2); the channel's speed slope * rate / tick_s then falls to 0 in
 * S ticks = 1.5 v / amax seconds at most.) A channel with amax <= 0 or a
 * non-finite input gives 1 (stop at once); saturates at UINT32_MAX - 1. */
uint32_t vsa_profile_stop_ticks(float rate, const float slope[VSA_NUM_CHANNELS], const int32_t amax[VSA_NUM_CHANNELS],
                        float tick_s);

#ifdef __cplusplus
}
#endif
#endif /* VSA_PROFILE_H */
