/* vsa_phase.c -- drift-free phase accumulator with smooth slews; see vsa_phase.h. */
#include "vsa_phase.h"

#include <stddef.h>

#include "vsa_profile.h"

#define TWO_POW_64 18446744073709551616.0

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
    ph->bump = 0.0;
    return VSA_PHASE_OK;
}

static void begin_slew(vsa_phase *ph, uint64_t f_to, uint32_t slew_ticks)
{
    ph->f_from = ph->f;
    ph->f_to = f_to;
    ph->slew_len = slew_ticks;
    ph->slew_pos = 0u;
    ph->acc_rem = 0u;
    ph->bump = 0.0;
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

int vsa_phase_tick(vsa_phase *ph)
{
    uint64_t step;
    if (ph->slew_pos < ph->slew_len) {
        /* f = f_from + (f_to - f_from) * s(k / len), evaluated in double: the
         * slew is transient, exactness is restored when it ends. */
        ph->slew_pos++;
        if (ph->slew_pos >= ph->slew_len) {
            step = ph->f_to;
        } else {
            double s = vsa_smoothstep((double)ph->slew_pos / (double)ph->slew_len);
            double x = (double)ph->slew_pos / (double)ph->slew_len;
            double f = (double)ph->f_from + ((double)ph->f_to - (double)ph->f_from) * s + ph->bump * 4.0 * x * (1.0 - x);
            if (f < 0.0) f = 0.0;
            if (f > 9.2e18) f = 9.2e18; /* < 2^63: stays representable */
            step = (uint64_t)f;
        }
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
    uint64_t before = ph->q;
    ph->q = before + step; /* modular: a carry is a completed cycle */
    if (ph->q < before) {
        ph->cycles++;
        return 1;
    }
    return 0;
}

double vsa_phase_u(const vsa_phase *ph)
{
    double u = (double)ph->q / TWO_POW_64;
    return (u < 1.0) ? u : 0.0; /* q close to 2^64 rounds up to 1.0 */
}

double vsa_phase_rate(const vsa_phase *ph)
{
    return ((double)ph->f / TWO_POW_64) / ((double)ph->tick_ns * 1e-9);
}

int vsa_phase_slewing(const vsa_phase *ph) { return ph->slew_pos < ph->slew_len; }

int vsa_phase_stopped(const vsa_phase *ph) { return !vsa_phase_slewing(ph) && ph->f == 0u && ph->period_ns == 0u; }

uint64_t vsa_phase_stop_distance(const vsa_phase *ph, uint32_t slew_ticks)
{
    if (slew_ticks <= 1u) return 0u;
    double d = (double)ph->f * ((double)(slew_ticks - 1u) * 0.5);
    if (d >= 1.8e19) return UINT64_MAX;
    return (uint64_t)d;
}

uint32_t vsa_phase_stop_exact(vsa_phase *ph, uint64_t distance)
{
    if (ph == NULL || ph->f == 0u) return 0u;
    const double f0 = (double)ph->f;
    double sd = 2.0 * (double)distance / f0 + 1.0; /* f0 (S - 1) / 2 <= distance */
    uint32_t S = (sd >= 4294967295.0) ? UINT32_MAX : (uint32_t)sd;
    if (S < 1u) S = 1u;
    vsa_phase_stop(ph, S);
    /* the smoothstep part covers f0 (S - 1) / 2; spread the rest over a bump
     * whose per-tick sum is 4 sum x(1-x) = 2 (S^2 - 1) / (3 S) */
    double rest = (double)distance - f0 * (double)(S - 1u) * 0.5;
    if (S >= 3u && rest > 0.0) ph->bump = rest / (2.0 * ((double)S * (double)S - 1.0) / (3.0 * (double)S));
    return S;
}
