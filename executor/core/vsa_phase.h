/*
 * vsa_phase.h -- phase from an integer tick count, with no drift, and smooth
 * period changes.
 *
 * Spec: SYSTEM.md "Executor" (fixed-step loop, phase from an integer tick count,
 * no drift; cycle period changeable smoothly while running).
 *
 * The phase is a Q0.64 fraction of a cycle (q / 2^64) plus a count of completed
 * cycles. At a constant period P ns and tick T ns, each tick adds
 * floor(2^64 T / P) and a Bresenham remainder carries the fraction
 * (2^64 T mod P) / P exactly, so after N ticks from phase 0
 *     q == floor(N * T * 2^64 / P) mod 2^64   and   cycles == floor(N T / P)
 * hold exactly, for any N (no drift, ever; tested at N = 10^9).
 *
 * A period change (including start from standstill and stop) is a slew: the
 * per-tick increment f moves from its current value to the target along a
 * smoothstep s(x) = 3x^2 - 2x^3 over `slew_ticks` ticks, so phase, phase rate
 * (hence commanded speed) and, between ticks, phase acceleration stay
 * continuous. When the slew ends at a non-zero target the exact Bresenham
 * stepping takes over from the phase reached.
 *
 * Integer arithmetic only: the slew's smoothstep is Q0.32 fixed point
 * (vsa_math.h), so the phase is bit-identical on every target, and the queries
 * the loop needs come as integers or binary32 (vsa_phase_u32,
 * vsa_phase_step); the double queries exist only with
 * VSA_DOUBLE_VIEW (vsa_config.h).
 *
 * All functions are constant time, allocation-free and operate only on the
 * caller's struct.
 */
#ifndef VSA_PHASE_H
#define VSA_PHASE_H

#include <stdint.h>

#include "vsa_config.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Shortest and longest cycle period accepted, in ticks and ns. */
#define VSA_PHASE_MIN_PERIOD_TICKS 4u
#define VSA_PHASE_MAX_PERIOD_NS (UINT64_C(1) << 50) /* ~13 days */

typedef enum {
    VSA_PHASE_OK = 0,
    VSA_PHASE_ERR_NULL,
    VSA_PHASE_ERR_TICK,   /* tick_ns == 0 */
    VSA_PHASE_ERR_PERIOD  /* period < VSA_PHASE_MIN_PERIOD_TICKS ticks or > VSA_PHASE_MAX_PERIOD_NS */
} vsa_phase_status;

typedef struct {
    uint64_t q;          /* phase, Q0.64 */
    uint64_t cycles;     /* completed cycles (carries out of q) */
    uint32_t tick_ns;    /* loop period */
    uint64_t period_ns;  /* target period (0 = standstill target) */
    /* exact stepping at the target period */
    uint64_t inc;        /* floor(2^64 T / P) */
    uint64_t inc_rem;    /* 2^64 T mod P */
    uint64_t acc_rem;    /* Bresenham accumulator, < period_ns */
    /* slew */
    uint64_t f;          /* increment applied on the last tick (Q0.64 per tick) */
    uint64_t f_from, f_to;
    uint32_t slew_len, slew_pos; /* slewing while slew_pos < slew_len */
    uint64_t slew_x;     /* x = slew_pos / slew_len in Q0.32, floor, kept exact by */
    uint64_t slew_xr;    /*   its remainder (slew_pos 2^32 mod slew_len) */
    uint64_t slew_dx;    /* floor(2^32 / slew_len) */
    uint64_t slew_dr;    /* 2^32 mod slew_len */
    uint64_t bump;       /* amplitude (Q0.64 per tick) of the 4x(1-x) term that makes a stop land exactly */
} vsa_phase;

/* Reset to phase 0, cycle 0, standing still (f = 0). Requires tick_ns > 0.
 * Returns VSA_PHASE_ERR_NULL / _ERR_TICK on bad arguments. */
vsa_phase_status vsa_phase_init(vsa_phase *ph, uint32_t tick_ns);

/* Change the target period to period_ns, reached after slew_ticks ticks
 * (0 = immediately, a step in speed). The phase itself never jumps.
 * Returns VSA_PHASE_ERR_PERIOD when out of range (state unchanged). */
vsa_phase_status vsa_phase_set_period(vsa_phase *ph, uint64_t period_ns, uint32_t slew_ticks);

/* Decelerate to standstill over slew_ticks ticks (0 = immediately). */
void vsa_phase_stop(vsa_phase *ph, uint32_t slew_ticks);

/* Decelerate to standstill so that the phase advances by `distance` (Q0.64
 * units) in total, as closely as integer steps allow (short by less than one
 * unit per slew tick plus the fixed-point rounding, about 2^-32 f per tick,
 * never over by more than that). The slew length is the S with
 * f (S - 1) / 2 <= distance < f S / 2; the remainder is added as a smooth bump
 * c * 4x(1-x) on the smoothstep profile, c <= ~1.5 f / S, so the rate stays
 * continuous. Returns S, or 0 (and does nothing) when standing still.
 * Constant time (one 128-bit division by shifts). */
uint32_t vsa_phase_stop_exact(vsa_phase *ph, uint64_t distance);

/* Advance one tick. Returns 1 when the phase wrapped (a cycle completed),
 * else 0. Constant time. */
int vsa_phase_tick(vsa_phase *ph);

/* Phase as Q0.32 (the top 32 bits of q): what the evaluation uses. */
uint32_t vsa_phase_u32(const vsa_phase *ph);

/* Increment of the last tick as a fraction of a cycle, binary32 (f / 2^64):
 * a slope in counts per unit phase times this is the step in counts per tick. */
float vsa_phase_step(const vsa_phase *ph);

/* The phase as a binary32 fraction of a cycle, q / 2^64 rounded to nearest
 * (may round up to 1.0 just below a wrap). */
float vsa_phase_fraction(const vsa_phase *ph);

#if VSA_DOUBLE_VIEW
/* Phase as a double in [0,1) (host tools; VSA_DOUBLE_VIEW only). */
double vsa_phase_u(const vsa_phase *ph);

/* Current phase rate du/dt in cycles per second, double (VSA_DOUBLE_VIEW only). */
double vsa_phase_rate(const vsa_phase *ph);
#endif

/* 1 while a slew is in progress. */
int vsa_phase_slewing(const vsa_phase *ph);

/* 1 when standing still: no slew and f == 0. */
int vsa_phase_stopped(const vsa_phase *ph);

/* Phase covered (Q0.64 units) by vsa_phase_stop(ph, slew_ticks) from the
 * current rate: f * (slew_ticks - 1) / 2, exact (128-bit product), and
 * UINT64_MAX as soon as that plus the current increment f would not fit in 64
 * bits (a stop of about a cycle or more), so d + f never wraps. */
uint64_t vsa_phase_stop_distance(const vsa_phase *ph, uint32_t slew_ticks);

/* floor(2^64 * tick_ns / period_ns) and the remainder, for tick_ns < period_ns
 * < 2^62 (otherwise *inc = *rem = 0). 64-step long division, no 128-bit
 * arithmetic (portable to 32-bit targets). */
void vsa_phase_increment(uint32_t tick_ns, uint64_t period_ns, uint64_t *inc, uint64_t *rem);

#ifdef __cplusplus
}
#endif
#endif /* VSA_PHASE_H */
