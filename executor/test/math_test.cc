// math_test.cc -- the core's small math helpers (executor/core/vsa_math.h)
// against the C conversions and exact references they stand in for.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>

#include "vsa_math.h"

namespace {

float bits_to_float(uint32_t b)
{
    float f;
    std::memcpy(&f, &b, sizeof f);
    return f;
}

// Round half away from zero, exactly (double holds every binary32 + 0.5).
int64_t exact_round(float x) { return int64_t(std::trunc(double(x) + std::copysign(0.5, double(x)))); }

TEST(Math, RoundHalvesAwayAndSaturates)
{
    EXPECT_EQ(vsa_round_f32(2.5f), 3);
    EXPECT_EQ(vsa_round_f32(-2.5f), -3);
    EXPECT_EQ(vsa_round_f32(0.49999997f), 1) << "0.5 - 2^-25 + 0.5 rounds to 1 in binary32 (documented)";
    EXPECT_EQ(vsa_round_f32(0.4999999f), 0);
    EXPECT_EQ(vsa_round_f32(-0.0f), 0);
    EXPECT_EQ(vsa_round_f32(1e20f), INT32_MAX);
    EXPECT_EQ(vsa_round_f32(-1e20f), INT32_MIN);
    EXPECT_EQ(vsa_round_f32(INFINITY), INT32_MAX);
    EXPECT_EQ(vsa_round_f32(-INFINITY), INT32_MIN);
    EXPECT_EQ(vsa_round_f32(NAN), 0);
    EXPECT_EQ(vsa_round_f32(2147483520.0f), INT32_MAX) << "the largest binary32 below 2^31 saturates";
    EXPECT_EQ(vsa_round_f32(-2147483520.0f), -2147483520) << "its negative is an int32";
    EXPECT_EQ(vsa_round_f32(-2147483648.0f), INT32_MIN);
    EXPECT_EQ(vsa_round_f32(2147483392.0f), 2147483392);
    // exact whenever |x| + 0.5 is a binary32; otherwise that sum rounds and the
    // result may be one further from zero, never more
    std::mt19937 rng(3);
    int exact = 0;
    for (int i = 0; i < 2000000; i++) {
        const float x = bits_to_float(rng() & 0xCFFFFFFFu);  // exponents up to 2^32, both signs
        if (!std::isfinite(x) || std::fabs(x) >= 2147483520.0f) continue;
        const int64_t r = vsa_round_f32(x), e = exact_round(x);
        if (double(std::fabs(x) + 0.5f) == std::fabs(double(x)) + 0.5) {
            ASSERT_EQ(r, e) << x;
            exact++;
        } else {
            ASSERT_TRUE(r == e || r == e + (x < 0 ? -1 : 1)) << x;
        }
    }
    EXPECT_GT(exact, 100000);
    // the short form for a range the caller proves gives the same integers
    for (int i = 0; i < 2000000; i++) {
        const float x = bits_to_float(rng() & 0xCFFFFFFFu);
        if (!std::isfinite(x) || std::fabs(x) >= 2147483520.0f) continue;
        ASSERT_EQ(vsa_round_f32_in_range(x), vsa_round_f32(x)) << x;
    }
    EXPECT_EQ(vsa_round_f32_in_range(-0.0f), 0);
    EXPECT_EQ(vsa_round_f32_in_range(-2.5f), -3);
}

TEST(Math, U64ToFloatIsTheCConversion)
{
    const uint64_t edge[] = {0u, 1u, 0xFFFFFFFFu, 0x100000000u, 0x100000001u, 0x1000000FFu, 0x180000000u,
                             (UINT64_C(1) << 53) + 1u, (UINT64_C(0x1000001) << 20), (UINT64_C(0x1000003) << 20),
                             (UINT64_C(0x1000001) << 20) + 1u, (UINT64_C(0x1000003) << 20) - 1u, UINT64_MAX,
                             UINT64_MAX >> 1, UINT64_C(1) << 63, (UINT64_C(1) << 62) - 1u};
    for (uint64_t v : edge) EXPECT_EQ(vsa_u64_to_f32_sticky(v), float(v)) << v;
    std::mt19937_64 rng(5);
    for (int i = 0; i < 2000000; i++) {
        const uint64_t v = rng() >> (rng() % 64);  // every bit length
        ASSERT_EQ(vsa_u64_to_f32_sticky(v), float(v)) << v;
        ASSERT_EQ(vsa_u64_to_f32(v), float(v)) << v;
    }
}

TEST(Math, FloatToU64IsTheCConversion)
{
    EXPECT_EQ(vsa_f32_to_u64(0.0f), 0u);
    EXPECT_EQ(vsa_f32_to_u64(0.99f), 0u);
    EXPECT_EQ(vsa_f32_to_u64(-3.0f), 0u);
    EXPECT_EQ(vsa_f32_to_u64(NAN), 0u);
    EXPECT_EQ(vsa_f32_to_u64(4294967296.0f), UINT64_C(4294967296));
    EXPECT_EQ(vsa_f32_to_u64(18446742974197923840.0f), UINT64_C(18446742974197923840));  // below 2^64
    std::mt19937 rng(7);
    for (int i = 0; i < 2000000; i++) {
        const float x = bits_to_float(rng() & 0x7FFFFFFFu);
        if (!(x < 18446744073709551616.0f)) continue;  // the stated range [0, 2^64)
        ASSERT_EQ(vsa_f32_to_u64(x), uint64_t(x)) << x;
    }
}

TEST(Math, IntegerHelpers)
{
    EXPECT_EQ(vsa_abs32u(INT32_MIN), UINT32_C(2147483648));
    EXPECT_EQ(vsa_abs32u(-5), 5u);
    EXPECT_EQ(vsa_abs32u(INT32_MAX), uint32_t(INT32_MAX));
    {
        std::mt19937 rng(11);
        const uint32_t lims[] = {0u, 1u, 2u, 167u, 1000000u, 0x7FFFFFFEu, 0x7FFFFFFFu};
        for (uint32_t lim : lims)
            for (int i = 0; i < 200000; i++) {
                const int32_t x = (i < 8) ? std::array<int32_t, 8>{INT32_MIN, INT32_MAX, 0, -1, 1, int32_t(lim),
                                                                     -int32_t(lim), -int32_t(lim) - 1}[size_t(i)]
                                          : int32_t(rng());
                ASSERT_EQ(vsa_abs_exceeds32(x, lim) != 0, std::llabs(int64_t(x)) > int64_t(lim)) << x << " " << lim;
            }
    }
    EXPECT_EQ(vsa_sat_add_i32(INT32_MAX, 1), INT32_MAX);
    EXPECT_EQ(vsa_sat_add_i32(INT32_MIN, -1), INT32_MIN);
    EXPECT_EQ(vsa_sat_add_i32(-5, 3), -2);
    EXPECT_EQ(vsa_sat_add_u32(UINT32_MAX - 1u, 5u), UINT32_MAX);
    EXPECT_EQ(vsa_sat_mul_u32(65536u, 65536u), UINT32_MAX);
    EXPECT_EQ(vsa_sat_mul_u32(65535u, 65537u), 4294967295u);
    EXPECT_EQ(vsa_popcount32(0xF0F0u), 8u);
    EXPECT_EQ(vsa_lowest_bit(0x28u), 3u);
    EXPECT_EQ(vsa_lowest_bit(0u), 32u);
    EXPECT_EQ(vsa_bit_length32(0u), 0u);
    EXPECT_EQ(vsa_bit_length32(1u), 1u);
    EXPECT_EQ(vsa_bit_length32(0x80000000u), 32u);
    for (uint64_t v : {UINT64_C(0), UINT64_C(1), UINT64_C(2), UINT64_C(15), UINT64_C(16), UINT64_C(17),
                       (UINT64_C(1) << 62) - 1u, UINT64_C(1) << 61}) {
        const uint64_t r = vsa_ceil_sqrt_u64(v);
        EXPECT_GE(r * r, v) << v;
        if (r > 0) {
            EXPECT_LT((r - 1) * (r - 1), v) << v;
        }
    }
    EXPECT_EQ(std::signbit(vsa_fabsf(-0.0f)), false);
    EXPECT_EQ(vsa_fabsf(-3.5f), 3.5f);
}

// The tick's range-check masks (SSE2 on this host, a loop on the MCU) against their
// definitions per channel in 64-bit arithmetic, on random values and the edges of
// the modulo-2^32 comparison.
TEST(Math, RangeMasksAreTheirDefinitions)
{
    std::mt19937 rng(23);
    const int32_t edge[] = {INT32_MIN, INT32_MIN + 1, -1, 0, 1, INT32_MAX - 1, INT32_MAX};
    auto pick = [&](int i) { return (i % 3 == 0) ? edge[rng() % 7] : int32_t(rng()); };
    for (int i = 0; i < 300000; i++) {
        int32_t x[VSA_NUM_CHANNELS], lo[VSA_NUM_CHANNELS], ref[VSA_NUM_CHANNELS], lim[VSA_NUM_CHANNELS];
        uint32_t span[VSA_NUM_CHANNELS];
        uint32_t want_out = 0, want_ex = 0;
        for (int c = 0; c < VSA_NUM_CHANNELS; c++) {
            x[c] = pick(i + c);
            lo[c] = (i % 5 == 0) ? int32_t(uint32_t(x[c]) - rng() % 3) : pick(i + c + 1);   // wraps, as the core's
            span[c] = (i % 7 == 0) ? uint32_t(rng() % 4) : uint32_t(rng());
            ref[c] = (i % 4 == 0) ? int32_t(uint32_t(x[c]) + rng() % 5 - 2u) : pick(i + 2 * c);
            lim[c] = int32_t(((i % 2) ? rng() % 8 : rng()) & 0x7FFFFFFFu);
            const uint64_t off = (uint64_t(uint32_t(x[c])) - uint32_t(lo[c])) & 0xFFFFFFFFu;  // x - lo modulo 2^32
            if (off > span[c]) want_out |= 1u << c;
            const int64_t d = int64_t(int32_t(uint32_t(x[c]) - uint32_t(ref[c])));             // x - ref modulo 2^32
            if (std::llabs(d) > int64_t(lim[c])) want_ex |= 1u << c;
        }
        ASSERT_EQ(vsa_outside_mask(x, lo, span), want_out) << i;
        ASSERT_EQ(vsa_exceeds_mask(x, ref, lim), want_ex) << i;
    }
}

}  // namespace
