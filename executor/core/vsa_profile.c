/* vsa_profile.c -- smoothstep ramps; see vsa_profile.h. */
#include "vsa_profile.h"

double vsa_smoothstep(double x)
{
    if (!(x > 0.0)) return 0.0;
    if (x >= 1.0) return 1.0;
    return x * x * (3.0 - 2.0 * x);
}

double vsa_smoothstep_d(double x)
{
    if (!(x > 0.0) || x >= 1.0) return 0.0;
    return 6.0 * x * (1.0 - x);
}

uint32_t vsa_ramp_ticks(const double from[VSA_NUM_CHANNELS], const double to[VSA_NUM_CHANNELS],
                        const double vmax[VSA_NUM_CHANNELS], double tick_s, uint32_t min_ticks)
{
    double need = (double)min_ticks;
    if (!(tick_s > 0.0)) return UINT32_MAX;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        double d = to[c] - from[c];
        if (d < 0.0) d = -d;
        if (!(d <= 1e12) || !(vmax[c] > 0.0) || !(vmax[c] < 1e300)) return UINT32_MAX;
        /* peak speed of smoothstep over T seconds: 1.5 d / T <= vmax */
        double ticks = 1.5 * d / (vmax[c] * tick_s);
        if (ticks > need) need = ticks;
    }
    if (need >= 4294967293.0) return UINT32_MAX - 1u;
    uint32_t n = (uint32_t)need;
    if ((double)n < need) n++;
    return n + 1u; /* one tick of margin against rounding */
}

void vsa_ramp_eval(const double from[VSA_NUM_CHANNELS], const double to[VSA_NUM_CHANNELS], uint32_t n, uint32_t k,
                   double tick_s, double pos[VSA_NUM_CHANNELS], double vel[VSA_NUM_CHANNELS])
{
    if (n == 0u || k >= n || !(tick_s > 0.0)) {
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
            pos[c] = to[c];
            vel[c] = 0.0;
        }
        return;
    }
    double x = (double)k / (double)n;
    double s = vsa_smoothstep(x), ds = vsa_smoothstep_d(x) / ((double)n * tick_s);
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        double d = to[c] - from[c];
        pos[c] = from[c] + d * s;
        vel[c] = d * ds;
    }
}
