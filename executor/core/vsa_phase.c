/* vsa_phase.c -- drift-free phase accumulator with smooth slews; see vsa_phase.h. */
#include "vsa_phase.h"

#include <stddef.h>

#include "vsa_math.h"


void vsa_phase_increment(uint32_t tick_ns, uint64_t period_ns, uint64_t *inc, uint64_t *rem)
{
    uint64_t q = 0u, r = tick_ns;
    if (tick_ns == 0u || period_ns <= (uint64_t)tick_ns || period_ns >= (UINT64_C(1) << 62)) {
        *inc = 0u;
        *rem = 0u;
        return;
    }
    /* Long division of tick_ns * 2^64 by period_ns: r < period_ns < 2^62 so
     * 2r never overflows. */
    for (unsigned i = 0; i < 64u; i++) {
        r <<= 1;
        q <<= 1;
        if (r >= period_ns) {
            r -= period_ns;
            q |= 1u;
        }
    }
    *inc = q;
    *rem = r;
}

vsa_phase_status vsa_phase_init(vsa_phase *ph, uint32_t tick_ns)
{
    if (ph == NULL) return VSA_PHASE_ERR_NULL;
    if (tick_ns == 0u) return VSA_PHASE_ERR_TICK;
    ph->q = 0u;
    ph->cycles = 0u;
    ph->tick_ns = tick_ns;
    ph->period_ns = 0u;
    ph->inc = ph->inc_rem = ph->acc_rem = 0u;
    ph->f = ph->f_from = ph->f_to = 0u;
    ph->slew_len = ph->slew_pos = 0u;
    ph->slew_x = ph->slew_dx = 0u;
    ph->slew_xr = ph->slew_dr = 0u;
    ph->bump = 0u;
    return VSA_PHASE_OK;
}

static void begin_slew(vsa_phase *ph, uint64_t f_to, uint32_t slew_ticks)
{
    ph->f_from = ph->f;
    ph->f_to = f_to;
    ph->slew_len = slew_ticks;
    ph->slew_pos = 0u;
    ph->slew_x = 0u;
    ph->slew_xr = 0u;
    /* 2^32 / slew_ticks and its remainder (the division by shifts: vsa_math.h) */
    ph->slew_dx = (slew_ticks == 0u) ? 0u : vsa_muldiv_u64(UINT64_C(1) << 32, 1u, slew_ticks);
    ph->slew_dr = (slew_ticks == 0u) ? 0u : (UINT64_C(1) << 32) - ph->slew_dx * slew_ticks;
    ph->acc_rem = 0u;
    ph->bump = 0u;
    if (slew_ticks == 0u) ph->f = f_to;
}

vsa_phase_status vsa_phase_set_period(vsa_phase *ph, uint64_t period_ns, uint32_t slew_ticks)
{
    if (ph == NULL) return VSA_PHASE_ERR_NULL;
    if (period_ns < (uint64_t)VSA_PHASE_MIN_PERIOD_TICKS * ph->tick_ns || period_ns > VSA_PHASE_MAX_PERIOD_NS)
        return VSA_PHASE_ERR_PERIOD;
    uint64_t inc, rem;
    vsa_phase_increment(ph->tick_ns, period_ns, &inc, &rem);
    ph->period_ns = period_ns;
    ph->inc = inc;
    ph->inc_rem = rem;
    begin_slew(ph, inc, slew_ticks);
    return VSA_PHASE_OK;
}

void vsa_phase_stop(vsa_phase *ph, uint32_t slew_ticks)
{
    if (ph == NULL) return;
    ph->period_ns = 0u;
    ph->inc = ph->inc_rem = 0u;
    begin_slew(ph, 0u, slew_ticks);
}

/* vsa_mul_q32, one copy for the slew's two products (VSA_NOINLINE: a call in
 * the -Os build, only on a slew's ticks). */
VSA_NOINLINE static uint64_t mul_q32(uint64_t a, uint64_t b) { return vsa_mul_q32(a, b); }

/* The slew's increment at x = slew_pos / slew_len (Q0.32, x < 1):
 * f_from + (f_to - f_from) s(x) + bump 4x(1-x), in fixed point. Every f is
 * below 2^62 (a period of at least VSA_PHASE_MIN_PERIOD_TICKS ticks), so the
 * sums cannot overflow. */
static uint64_t slew_increment(const vsa_phase *ph, uint64_t x)
{
    const uint64_t s = vsa_smoothstep_q32(x);
    /* one product for either direction (one copy of it in flash) */
    const int up = ph->f_to >= ph->f_from;
    const uint64_t m = mul_q32(up ? ph->f_to - ph->f_from : ph->f_from - ph->f_to, s);
    uint64_t f = up ? ph->f_from + m : ph->f_from - m;
    if (ph->bump != 0u) {
        const uint64_t x2 = (x * x) >> 32;             /* x < 2^32 */
        f += mul_q32(ph->bump, 4u * (x - x2));     /* 4x(1-x) <= 1 */
    }
    return f;
}

int vsa_phase_tick(vsa_phase *ph)
{
    uint64_t step;
    if (ph->slew_pos < ph->slew_len) {
        /* the slew is transient; exactness is restored when it ends */
        ph->slew_pos++;
        /* x += 1 / slew_len exactly: quotient and remainder (no division per tick) */
        ph->slew_x += ph->slew_dx;
        ph->slew_xr += ph->slew_dr;
        if (ph->slew_xr >= ph->slew_len) {
            ph->slew_xr -= ph->slew_len;
            ph->slew_x++;
        }
        step = (ph->slew_pos >= ph->slew_len) ? ph->f_to : slew_increment(ph, ph->slew_x);
        ph->acc_rem = 0u;
    } else if (ph->period_ns != 0u) {
        step = ph->inc;
        ph->acc_rem += ph->inc_rem; /* both < period_ns < 2^62: no overflow */
        if (ph->acc_rem >= ph->period_ns) {
            ph->acc_rem -= ph->period_ns;
            step += 1u;
        }
    } else {
        step = 0u;
    }
    ph->f = step;
    const uint64_t before = ph->q;
    ph->q = before + step; /* modular: a carry is a completed cycle */
    if (ph->q < before) {
        ph->cycles++;
        return 1;
    }
    return 0;
}

uint32_t vsa_phase_u32(const vsa_phase *ph) { return (uint32_t)(ph->q >> 32); }

float vsa_phase_step(const vsa_phase *ph) { return vsa_u64_to_f32(ph->f) * VSA_F32_2POWM64; }

float vsa_phase_fraction(const vsa_phase *ph) { return vsa_u64_to_f32(ph->q) * VSA_F32_2POWM64; }

#if VSA_DOUBLE_VIEW
double vsa_phase_u(const vsa_phase *ph)
{
    const double u = (double)ph->q / 18446744073709551616.0;
    return (u < 1.0) ? u : 0.0; /* q close to 2^64 rounds up to 1.0 */
}

double vsa_phase_rate(const vsa_phase *ph)
{
    return ((double)ph->f / 18446744073709551616.0) / ((double)ph->tick_ns * 1e-9);
}
#endif

int vsa_phase_slewing(const vsa_phase *ph) { return ph->slew_pos < ph->slew_len; }

int vsa_phase_stopped(const vsa_phase *ph) { return !vsa_phase_slewing(ph) && ph->f == 0u && ph->period_ns == 0u; }

uint64_t vsa_phase_stop_distance(const vsa_phase *ph, uint32_t slew_ticks)
{
    if (slew_ticks <= 1u) return 0u;
    /* f (S - 1) / 2 in 128 bits; saturated as soon as adding the current
     * increment f would wrap, so callers may compare remaining <= d + f */
    uint64_t hi, lo;
    vsa_mul_64x64(ph->f, (uint64_t)(slew_ticks - 1u), &hi, &lo);
    if (hi >= 2u) return UINT64_MAX;
    const uint64_t d = (hi << 63) | (lo >> 1);
    return (d >= UINT64_MAX - ph->f) ? UINT64_MAX : d;
}

uint32_t vsa_phase_stop_exact(vsa_phase *ph, uint64_t distance)
{
    if (ph == NULL || ph->f == 0u) return 0u;
    const uint64_t f0 = ph->f;
    /* S = floor(2 distance / f0) + 1, so that f0 (S - 1) / 2 <= distance */
    const uint64_t quo = vsa_muldiv_u64(distance, 1u, f0), rem = distance - quo * f0;
    const uint64_t two = (quo > (UINT64_C(1) << 62)) ? UINT64_MAX : 2u * quo + ((rem >= f0 - rem) ? 1u : 0u);
    const uint32_t S = (two >= (uint64_t)UINT32_MAX - 1u) ? UINT32_MAX : (uint32_t)(two + 1u);
    vsa_phase_stop(ph, S);
    /* the smoothstep part covers f0 (S - 1) / 2; spread the rest over a bump
     * whose per-tick sum is 4 sum x(1-x) = 2 (S^2 - 1) / (3 S):
     * bump = 3 S rest / (2 (S^2 - 1)) */
    const uint64_t covered = vsa_phase_stop_distance(ph, S); /* ph->f is still f0 */
    if (S >= 3u && S <= (UINT32_C(1) << 31) && distance > covered) {
        const uint64_t rest = distance - covered;
        const uint64_t s2 = (uint64_t)S * (uint64_t)S - 1u; /* < 2^62 */
        ph->bump = vsa_muldiv_u64(rest, 3u * (uint64_t)S, 2u * s2);
    }
    return S;
}
