/* vsa_profile.c -- quintic ramps and deceleration lengths; see vsa_profile.h. */
#include "vsa_profile.h"

#include "vsa_math.h"
#include "vsa_units.h"

float vsa_profile_quintic(float x)
{
    if (!(x > 0.0f)) return 0.0f;
    if (x >= 1.0f) return 1.0f;
    return x * x * x * (10.0f + x * (-15.0f + 6.0f * x));
}

float vsa_profile_quintic_d(float x)
{
    if (!(x > 0.0f) || x >= 1.0f) return 0.0f;
    const float y = x * (1.0f - x);
    return 30.0f * y * y;
}

/* x > 0 and finite (NaN fails); one copy for the profiles' argument checks. */
VSA_COLD static int positive_finite(float x) { return x > 0.0f && vsa_finite_f32(x); }

/* ceil(need) for 0 <= need < 4e9, else (NaN too) UINT32_MAX. */
VSA_COLD static uint32_t ceil_ticks(float need)
{
    if (!(need < 4.0e9f)) return UINT32_MAX;
    const uint32_t n = (uint32_t)need;
    return ((float)n < need) ? n + 1u : n;
}

uint32_t vsa_profile_ramp_ticks(const int32_t dist[VSA_NUM_CHANNELS], const float vpeak[VSA_NUM_CHANNELS],
                        const float apeak[VSA_NUM_CHANNELS], float tick_s, uint32_t min_ticks)
{
    if (!positive_finite(tick_s)) return UINT32_MAX;
    float need = (float)min_ticks;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        if (!positive_finite(vpeak[c]) || !positive_finite(apeak[c]))
            return UINT32_MAX;
        const float d = vsa_fabsf((float)dist[c]);
        const float nv = VSA_PROFILE_QUINTIC_PEAK_D * d / (vpeak[c] * tick_s);
        const float na2 = VSA_PROFILE_QUINTIC_PEAK_DD * d / (apeak[c] * tick_s * tick_s);
        if (!(nv < 4.0e9f) || !(na2 < 1.6e19f)) return UINT32_MAX;
        /* 0 <= na2 < 1.6e19 < 2^64: the conversion is exact in integers */
        const float na = (float)vsa_ceil_sqrt_u64(vsa_f32_to_u64(na2) + 1u);
        if (nv > need) need = nv;
        if (na > need) need = na;
    }
    const uint32_t n = ceil_ticks(need);
    return (n == UINT32_MAX) ? UINT32_MAX : n + 1u;
}

void vsa_profile_ramp_eval(const int32_t from[VSA_NUM_CHANNELS], const int32_t dist[VSA_NUM_CHANNELS], float x, float rate,
                   int32_t pos[VSA_NUM_CHANNELS], int32_t vel[VSA_NUM_CHANNELS])
{
    if (x >= 1.0f) {
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
            pos[c] = vsa_pos_add(from[c], dist[c]);
            vel[c] = 0;
        }
        return;
    }
    const float s = vsa_profile_quintic(x), ds = vsa_profile_quintic_d(x) * rate;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        const float d = (float)dist[c];
        pos[c] = vsa_pos_add(from[c], vsa_round_f32(d * s));
        vel[c] = vsa_round_f32(d * ds);
    }
}

uint32_t vsa_profile_stop_ticks(float rate, const float slope[VSA_NUM_CHANNELS], const int32_t amax[VSA_NUM_CHANNELS],
                        float tick_s)
{
    if (!positive_finite(rate) || !positive_finite(tick_s)) return 1u;
    float need = 1.0f;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        if (amax[c] <= 0 || !vsa_finite_f32(slope[c])) return 1u;
        const float sl = vsa_fabsf(slope[c]);
        const float s = VSA_PROFILE_SMOOTHSTEP_PEAK_D * sl * rate / ((float)amax[c] * tick_s * tick_s);
        if (s > need) need = s;
    }
    const uint32_t n = ceil_ticks(need);
    return (n == UINT32_MAX) ? UINT32_MAX - 1u : n;
}
