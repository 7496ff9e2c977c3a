// profile_test.cc -- the motion profiles (vsa_profile.h: quintic ramp, smooth
// deceleration length) and the following-error history and window
// (vsa_follow.h), in counts. Spec: SYSTEM.md "Executor" (smooth, speed-limited
// start-up ramp), "Motion safety" (bounded deceleration, following error).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

#include "vsa_follow.h"
#include "vsa_profile.h"
#include "vsa_units.h"

namespace {
int32_t C(double rad) { return vsa_pos_from_rad(rad); }
}  // namespace

TEST(Profile, QuinticIsC2AtBothEnds)
{
    EXPECT_EQ(vsa_profile_quintic(0.0f), 0.0f);
    EXPECT_EQ(vsa_profile_quintic(1.0f), 1.0f);
    EXPECT_EQ(vsa_profile_quintic(-1.0f), 0.0f);
    EXPECT_EQ(vsa_profile_quintic(2.0f), 1.0f);
    EXPECT_EQ(vsa_profile_quintic(NAN), 0.0f);
    EXPECT_NEAR(vsa_profile_quintic(0.5f), 0.5f, 1e-7);
    // speed and acceleration vanish at both ends; peaks as documented
    const float h = 1e-3f;
    double peak_d = 0, peak_dd = 0;
    for (int i = 1; i < 1000; i++) {
        float x = i * h;
        double d = vsa_profile_quintic_d(x);
        double dd = (double(vsa_profile_quintic_d(x + h / 2)) - vsa_profile_quintic_d(x - h / 2)) / h;
        peak_d = std::max(peak_d, d);
        peak_dd = std::max(peak_dd, std::fabs(dd));
        // s' is the derivative of s
        double num = (double(vsa_profile_quintic(x + h / 2)) - vsa_profile_quintic(x - h / 2)) / h;
        ASSERT_NEAR(num, d, 2e-3) << x;
    }
    EXPECT_NEAR(peak_d, VSA_PROFILE_QUINTIC_PEAK_D, 1e-4);
    EXPECT_NEAR(peak_dd, VSA_PROFILE_QUINTIC_PEAK_DD, 2e-2);
    EXPECT_LT(vsa_profile_quintic_d(1e-3f), 1e-4f) << "starts with zero speed";
    EXPECT_LT((vsa_profile_quintic_d(2e-3f) - vsa_profile_quintic_d(1e-3f)) / 1e-3f, 0.1f) << "and zero acceleration";
    EXPECT_LT(vsa_profile_quintic_d(1.0f - 1e-3f), 1e-4f);
}

TEST(Profile, RampRespectsSpeedAndAccelerationAndEndsAtRest)
{
    const int32_t from[6] = {0, C(1), C(-2), C(0.5), C(0.2), C(1.5)};
    const int32_t dist[6] = {C(1.5), 0, C(2.3), C(-0.4), C(1.0), C(-1.5)};
    const float vmax[6] = {float(C(2)), float(C(1)), float(C(2)), float(C(1)), float(C(1.5)), float(C(3))};
    const float amax[6] = {float(C(5)), float(C(5)), float(C(2)), float(C(50)), float(C(50)), float(C(50))};
    const float dt = 1e-3f;
    const uint32_t n = vsa_profile_ramp_ticks(dist, vmax, amax, dt, 10);
    ASSERT_GT(n, 10u);
    int32_t pos[6], vel[6], prev[6], prevv[6];
    vsa_profile_ramp_eval(from, dist, 0.0f, 1.0f / (n * dt), prev, prevv);
    for (int c = 0; c < 6; c++) EXPECT_EQ(prev[c], from[c]);
    double peak_v[6] = {0}, peak_a[6] = {0};
    for (uint32_t k = 1; k <= n; k++) {
        vsa_profile_ramp_eval(from, dist, float(k) / float(n), 1.0f / (n * dt), pos, vel);
        for (int c = 0; c < 6; c++) {
            ASSERT_LE(std::abs(vel[c]), vmax[c] * (1 + 1e-6) + 1);
            ASSERT_LE(std::abs(vsa_pos_diff(pos[c], prev[c])), vmax[c] * dt + 1);
            peak_v[c] = std::max(peak_v[c], std::fabs(vel[c]) / vmax[c]);
            // acceleration from the speeds: within amax plus the rounding of two speeds
            peak_a[c] = std::max(peak_a[c], (std::abs(vel[c] - prevv[c]) - 1.0) / dt / amax[c]);
            prev[c] = pos[c];
            prevv[c] = vel[c];
        }
    }
    for (int c = 0; c < 6; c++) {
        EXPECT_EQ(pos[c], vsa_pos_add(from[c], dist[c]));
        EXPECT_EQ(vel[c], 0);
        EXPECT_LE(peak_a[c], 1.0 + 1e-3) << c;
    }
    // the shortest such ramp: some channel is at its speed or acceleration bound
    double binding = 0;
    for (int c = 0; c < 6; c++) binding = std::max({binding, peak_v[c], peak_a[c]});
    EXPECT_GT(binding, 0.97);
    // channel 2 is acceleration-bound (2.3 rad at 2 rad/s^2 would take 1.16 s at 2 rad/s, 2.58 s at 2 rad/s^2)
    EXPECT_NEAR(n * dt, std::sqrt(5.7735 * 2.3 / 2.0), 2e-3);
    float bad[6] = {1, 1, 1, 1, 1, 0};
    EXPECT_EQ(vsa_profile_ramp_ticks(dist, bad, amax, dt, 1), UINT32_MAX);
    EXPECT_EQ(vsa_profile_ramp_ticks(dist, vmax, bad, dt, 1), UINT32_MAX);
    EXPECT_EQ(vsa_profile_ramp_ticks(dist, vmax, amax, 0.0f, 1), UINT32_MAX);
    const int32_t zero[6] = {0, 0, 0, 0, 0, 0};
    EXPECT_EQ(vsa_profile_ramp_ticks(zero, vmax, amax, dt, 100), 101u) << "min_ticks plus the rounding tick";
}

TEST(Profile, RampAcrossTheCounterWrap)
{
    // a winding joint near the int32 end of its counter: the ramp is a
    // difference modulo 2^32, so it crosses the wrap as any other count
    const int32_t from[6] = {INT32_MAX - 100, 0, 0, 0, 0, 0};
    const int32_t dist[6] = {1000, 0, 0, 0, 0, 0};
    int32_t pos[6], vel[6];
    vsa_profile_ramp_eval(from, dist, 1.0f, 1.0f, pos, vel);
    EXPECT_EQ(pos[0], INT32_MIN + 899);
    EXPECT_EQ(vsa_pos_diff(pos[0], from[0]), 1000);
    vsa_profile_ramp_eval(from, dist, 0.5f, 1.0f, pos, vel);
    EXPECT_EQ(vsa_pos_diff(pos[0], from[0]), 500);
}

TEST(Profile, StopTicksBoundTheAddedDeceleration)
{
    // a parameter running at r per tick, channels moving slope[c] counts per
    // unit: the smoothstep stop over S ticks changes the rate by at most
    // 1.5 r / S per tick, so the channel's deceleration is slope * 1.5 r / (S dt^2)
    const float dt = 1e-3f, r = 1.0f / 2000.0f;  // a 2 s cycle at 1 kHz
    const float slope[6] = {float(C(6.0)), float(C(2.0)), 0, 0, 0, float(C(1.0))};
    const int32_t amax[6] = {C(30), C(30), C(30), C(30), C(30), C(1)};
    uint32_t S = vsa_profile_stop_ticks(r, slope, amax, dt);
    // channel 5: 1 rad/unit * 0.5 unit/s = 0.5 rad/s at 1 rad/s^2: 1.5 * 0.5 / 1 = 0.75 s
    EXPECT_NEAR(S, 750, 1);
    for (int c = 0; c < 6; c++)
        EXPECT_LE(slope[c] * 1.5 * r / (S * dt * dt), amax[c] * (1 + 1e-5)) << c;
    EXPECT_EQ(vsa_profile_stop_ticks(0.0f, slope, amax, dt), 1u) << "standing: nothing to decelerate";
    const int32_t none[6] = {C(30), 0, C(30), C(30), C(30), C(30)};
    EXPECT_EQ(vsa_profile_stop_ticks(r, slope, none, dt), 1u);
}

TEST(Follow, HistoryKeepsTheLastCommands)
{
    vsa_follow_history h = {};
    EXPECT_EQ(vsa_follow_at(&h, 0), nullptr);
    int32_t p[6] = {0};
    for (int i = 1; i <= 11; i++) {
        p[0] = i;
        vsa_follow_push(&h, p);
    }
    EXPECT_EQ(h.seq, 11u);
    EXPECT_EQ(h.count, VSA_FOLLOW_HISTORY);
    for (uint32_t a = 0; a < VSA_FOLLOW_HISTORY; a++) {
        ASSERT_NE(vsa_follow_at(&h, a), nullptr);
        EXPECT_EQ(vsa_follow_at(&h, a)[0], int32_t(11 - a));
    }
    EXPECT_EQ(vsa_follow_at(&h, VSA_FOLLOW_HISTORY), nullptr);
    vsa_follow_forget(&h);
    EXPECT_EQ(vsa_follow_at(&h, 0), nullptr);
    EXPECT_EQ(h.seq, 11u) << "the numbering goes on";
}

TEST(Follow, WindowFormula)
{
    // 0.05 rad + 4 periods of 2 ms at 10 rad/s = 0.05 + 0.08 rad
    const int32_t w = vsa_follow_window(C(0.05), 4, 2e-3f, float(C(10.0)));
    EXPECT_NEAR(w, C(0.13), 2);
    EXPECT_EQ(vsa_follow_window(C(0.05), 4, 2e-3f, 0.0f), C(0.05));
    EXPECT_EQ(vsa_follow_window(C(0.05), 4, 2e-3f, NAN), C(0.05));
    EXPECT_EQ(vsa_follow_window(100, 4, 2e-3f, 1e30f), INT32_MAX);
}
