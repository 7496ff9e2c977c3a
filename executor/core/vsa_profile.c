/* vsa_profile.c -- quintic ramps and deceleration lengths; see vsa_profile.h. */
#include "vsa_profile.h"

#include "vsa_units.h"

static int finite_f(float x) { return x == x && x < 3.0e38f && x > -3.0e38f; }

int32_t vsa_round_i32(float x)
{
    if (!(x == x)) return 0;
    if (x >= 2147483520.0f) return INT32_MAX; /* the largest float below 2^31 */
    if (x <= -2147483648.0f) return INT32_MIN;
    return (x >= 0.0f) ? (int32_t)(x + 0.5f) : -(int32_t)(-x + 0.5f);
}

float vsa_quintic(float x)
{
    if (!(x > 0.0f)) return 0.0f;
    if (x >= 1.0f) return 1.0f;
    return x * x * x * (10.0f + x * (-15.0f + 6.0f * x));
}

float vsa_quintic_d(float x)
{
    if (!(x > 0.0f) || x >= 1.0f) return 0.0f;
    const float y = x * (1.0f - x);
    return 30.0f * y * y;
}

/* Smallest r with r * r >= v, for v < 2^62 (bitwise integer square root,
 * 32 iterations: constant time, no libm). */
static uint32_t ceil_sqrt_u64(uint64_t v)
{
    uint64_t r = 0u;
    for (int b = 31; b >= 0; b--) {
        uint64_t t = r | ((uint64_t)1u << b);
        if (t * t <= v) r = t;
    }
    return (uint32_t)((r * r < v) ? r + 1u : r);
}

uint32_t vsa_ramp_ticks(const int32_t dist[VSA_NUM_CHANNELS], const float vpeak[VSA_NUM_CHANNELS],
                        const float apeak[VSA_NUM_CHANNELS], float tick_s, uint32_t min_ticks)
{
    if (!(tick_s > 0.0f) || !finite_f(tick_s)) return UINT32_MAX;
    float need = (float)min_ticks;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        if (!(vpeak[c] > 0.0f) || !finite_f(vpeak[c]) || !(apeak[c] > 0.0f) || !finite_f(apeak[c]))
            return UINT32_MAX;
        const float d = (dist[c] < 0) ? -(float)dist[c] : (float)dist[c];
        const float nv = VSA_QUINTIC_PEAK_D * d / (vpeak[c] * tick_s);
        const float na2 = VSA_QUINTIC_PEAK_DD * d / (apeak[c] * tick_s * tick_s);
        if (!(nv < 4.0e9f) || !(na2 < 1.6e19f)) return UINT32_MAX;
        const float na = (float)ceil_sqrt_u64((uint64_t)na2 + 1u);
        if (nv > need) need = nv;
        if (na > need) need = na;
    }
    if (!(need < 4.0e9f)) return UINT32_MAX;
    uint32_t n = (uint32_t)need;
    if ((float)n < need) n++;
    return n + 1u;
}

void vsa_ramp_eval(const int32_t from[VSA_NUM_CHANNELS], const int32_t dist[VSA_NUM_CHANNELS], float x, float rate,
                   int32_t pos[VSA_NUM_CHANNELS], int32_t vel[VSA_NUM_CHANNELS])
{
    if (x >= 1.0f) {
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
            pos[c] = vsa_pos_add(from[c], dist[c]);
            vel[c] = 0;
        }
        return;
    }
    const float s = vsa_quintic(x), ds = vsa_quintic_d(x) * rate;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        const float d = (float)dist[c];
        pos[c] = vsa_pos_add(from[c], vsa_round_i32(d * s));
        vel[c] = vsa_round_i32(d * ds);
    }
}

uint32_t vsa_stop_ticks(float rate, const float slope[VSA_NUM_CHANNELS], const int32_t amax[VSA_NUM_CHANNELS],
                        float tick_s)
{
    if (!(rate > 0.0f) || !finite_f(rate) || !(tick_s > 0.0f) || !finite_f(tick_s)) return 1u;
    float need = 1.0f;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        if (amax[c] <= 0 || !finite_f(slope[c])) return 1u;
        const float sl = (slope[c] < 0.0f) ? -slope[c] : slope[c];
        const float s = VSA_SMOOTHSTEP_PEAK_D * sl * rate / ((float)amax[c] * tick_s * tick_s);
        if (s > need) need = s;
    }
    if (!(need < 4.0e9f)) return UINT32_MAX - 1u;
    uint32_t n = (uint32_t)need;
    return ((float)n < need) ? n + 1u : n;
}

/* ---- double: the phase slew's shape, for vsa_phase.c only --------------- */
double vsa_smoothstep(double x)
{
    if (!(x > 0.0)) return 0.0;
    if (x >= 1.0) return 1.0;
    return x * x * (3.0 - 2.0 * x);
}
