// phase_test.cc -- tick -> phase exactness (no drift after 10^9 ticks), smooth
// slews. Spec: SYSTEM.md "Executor" (phase from an integer tick count, no
// drift; period changeable smoothly). The ramp profile: profile_test.cc.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "vsa_phase.h"

namespace {
typedef unsigned __int128 u128;

// Exact reference: q = floor(N T 2^64 / P) mod 2^64, cycles = floor(N T / P).
void exact(uint64_t N, uint64_t T, uint64_t P, uint64_t *q, uint64_t *cycles)
{
    u128 num = (u128)N * T;                 // < 2^128 / 2^64 for the sizes used
    *cycles = (uint64_t)(num / P);
    u128 frac = num % P;                    // < P < 2^62
    *q = (uint64_t)((frac << 64) / P);
}
}  // namespace

TEST(Phase, IncrementMatches128BitDivision)
{
    std::mt19937_64 rng(7);
    for (int i = 0; i < 100000; i++) {
        uint32_t T = uint32_t(rng() % 10000000u) + 1u;
        uint64_t P = T + 1 + rng() % (uint64_t(1) << 40);
        uint64_t inc, rem;
        vsa_phase_increment(T, P, &inc, &rem);
        u128 num = (u128)T << 64;
        ASSERT_EQ(inc, (uint64_t)(num / P));
        ASSERT_EQ(rem, (uint64_t)(num % P));
    }
}

TEST(Phase, ExactAfterOneBillionTicks)
{
    // 1 kHz loop, a period that is not a whole number of ticks (1.234567891 s):
    // after 10^9 ticks (11.6 days) phase and cycle count are exact to the last
    // of the 64 bits.
    vsa_phase ph;
    const uint32_t T = 1000000;
    const uint64_t P = 1234567891;
    ASSERT_EQ(vsa_phase_init(&ph, T), VSA_PHASE_OK);
    ASSERT_EQ(vsa_phase_set_period(&ph, P, 0), VSA_PHASE_OK);
#ifdef VSA_TEST_SANITIZED
    const uint64_t N = 100000000ull;  // 10^8 under the sanitizers (speed); 10^9 in the plain run
#else
    const uint64_t N = 1000000000ull;
#endif
    uint64_t wraps = 0, checkpoint = N / 10;
    for (uint64_t i = 1; i <= N; i++) {
        wraps += (uint64_t)vsa_phase_tick(&ph);
        if (i % checkpoint == 0) {
            uint64_t q, c;
            exact(i, T, P, &q, &c);
            ASSERT_EQ(ph.q, q) << "after " << i << " ticks";
            ASSERT_EQ(ph.cycles, c);
            ASSERT_EQ(wraps, c);
        }
    }
    EXPECT_NEAR(vsa_phase_rate(&ph), 1e9 / double(P), 1e-12);
}

TEST(Phase, ExactForWholeTickPeriods)
{
    vsa_phase ph;
    vsa_phase_init(&ph, 1000000);
    vsa_phase_set_period(&ph, 2000000000ull, 0);  // 2000 ticks per cycle
    for (int c = 0; c < 50; c++) {
        for (int i = 0; i < 2000; i++) vsa_phase_tick(&ph);
        ASSERT_EQ(ph.q, 0u) << "cycle " << c;
        ASSERT_EQ(ph.cycles, uint64_t(c + 1));
    }
}

TEST(Phase, PeriodSlewIsSmooth)
{
    vsa_phase ph;
    vsa_phase_init(&ph, 1000000);
    vsa_phase_set_period(&ph, 2000000000ull, 0);
    for (int i = 0; i < 777; i++) vsa_phase_tick(&ph);
    const double f0 = double(ph.f);
    const uint32_t S = 500;
    ASSERT_EQ(vsa_phase_set_period(&ph, 1000000000ull, S), VSA_PHASE_OK);
    uint64_t inc1, rem1;
    vsa_phase_increment(1000000, 1000000000ull, &inc1, &rem1);
    double prev = f0, maxstep = 0;
    uint64_t prevq = ph.q;
    for (uint32_t i = 0; i < S + 100; i++) {
        vsa_phase_tick(&ph);
        double f = double(ph.f);
        maxstep = std::max(maxstep, std::fabs(f - prev));
        EXPECT_NE(ph.q, prevq);
        prev = f;
        prevq = ph.q;
    }
    // smoothstep: the largest per-tick change is 1.5 (f1 - f0) / S
    EXPECT_LE(maxstep, 1.5 * std::fabs(double(inc1) - f0) / S * 1.01 + 2);
    EXPECT_FALSE(vsa_phase_slewing(&ph));
    EXPECT_NEAR(vsa_phase_rate(&ph), 1.0, 1e-9);
}

TEST(Phase, StopAndRangeErrors)
{
    vsa_phase ph;
    EXPECT_EQ(vsa_phase_init(&ph, 0), VSA_PHASE_ERR_TICK);
    EXPECT_EQ(vsa_phase_init(nullptr, 1), VSA_PHASE_ERR_NULL);
    vsa_phase_init(&ph, 1000000);
    EXPECT_EQ(vsa_phase_set_period(&ph, 3000000, 0), VSA_PHASE_ERR_PERIOD);  // 3 ticks
    EXPECT_EQ(vsa_phase_set_period(&ph, VSA_PHASE_MAX_PERIOD_NS + 1, 0), VSA_PHASE_ERR_PERIOD);
    EXPECT_TRUE(vsa_phase_stopped(&ph));
    vsa_phase_set_period(&ph, 1000000000ull, 100);
    for (int i = 0; i < 300; i++) vsa_phase_tick(&ph);
    uint64_t predicted = vsa_phase_stop_distance(&ph, 200), q0 = ph.q;
    vsa_phase_stop(&ph, 200);
    for (int i = 0; i < 200; i++) vsa_phase_tick(&ph);
    EXPECT_TRUE(vsa_phase_stopped(&ph));
    double covered = double(ph.q - q0);
    EXPECT_NEAR(covered, double(predicted), double(predicted) * 1e-6);
    uint64_t q = ph.q;
    vsa_phase_tick(&ph);
    EXPECT_EQ(ph.q, q);
    EXPECT_EQ(vsa_phase_rate(&ph), 0.0);
}

TEST(Phase, StopDistanceIsExactAndSaturatesBeforeAddingAStepWraps)
{
    vsa_phase ph;
    vsa_phase_init(&ph, 1000000);
    vsa_phase_set_period(&ph, 2000000000ull, 0);  // 2000 ticks per cycle
    vsa_phase_tick(&ph);
    // 999 / 2 steps of f = 2^64 / 2000: a quarter of a cycle, exactly
    const u128 want = (u128)ph.f * 999u / 2u;
    EXPECT_EQ(vsa_phase_stop_distance(&ph, 1000), (uint64_t)want);
    // a period shorter than the slew (500 ticks, a slew of 1000): about a cycle,
    // and d + f would wrap, so it saturates (the executor compares remaining <= d + f)
    vsa_phase_set_period(&ph, 500000000ull, 0);
    vsa_phase_tick(&ph);
    EXPECT_EQ(vsa_phase_stop_distance(&ph, 1000), UINT64_MAX);
    for (uint32_t S = 2; S < 2000; S++) {
        const uint64_t d = vsa_phase_stop_distance(&ph, S);
        const u128 exact = (u128)ph.f * (S - 1) / 2;
        if (exact + ph.f < ((u128)1 << 64)) ASSERT_EQ(d, (uint64_t)exact) << S;
        else ASSERT_EQ(d, UINT64_MAX) << S;
    }
}

TEST(Phase, StopExactCoversTheDistance)
{
    std::mt19937_64 rng(11);
    for (int trial = 0; trial < 200; trial++) {
        vsa_phase ph;
        vsa_phase_init(&ph, 1000000);
        uint64_t period = 500000000ull + rng() % 3000000000ull;
        vsa_phase_set_period(&ph, period, 0);
        for (int i = 0; i < 17; i++) vsa_phase_tick(&ph);
        uint64_t f0 = ph.f;
        uint64_t dist = f0 * (50 + rng() % 1000) / 2 + rng() % f0;
        uint64_t q0 = ph.q;
        uint32_t S = vsa_phase_stop_exact(&ph, dist);
        ASSERT_GT(S, 0u);
        double prev = double(f0), maxjump = 0;
        while (!vsa_phase_stopped(&ph)) {
            vsa_phase_tick(&ph);
            maxjump = std::max(maxjump, std::fabs(double(ph.f) - prev));
            prev = double(ph.f);
        }
        uint64_t covered = ph.q - q0;
        // exact to the fixed-point rounding of the per-tick rate (Q0.32 smoothstep:
        // within f0 2^-32 per tick, either way) plus less than one unit per tick
        // lost to the integer steps
        double slack = S * (double(f0) / 4294967296.0 + 1.0) + 2;
        ASSERT_NEAR(double(covered), double(dist), slack) << trial;
        ASSERT_LE(maxjump, 2.5 * double(f0) / S + 2) << trial;  // smooth deceleration
    }
}
