// interp_test.cc -- the cursor of the numeric profile (executor/core/vsa_interp.h):
// sequential and random access give the same bits, binary32 evaluation against
// the double reference within the error budget of vsa_interp.c, exact at knots,
// C1 across the wrap, O(1) movement in the executor's order, no cycle state.
// Spec: SYSTEM.md "Executor" (float32 on segment-local values, integer phase and
// turn counts) and "Lookup table" (C1, constant time per step).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>

#include "test_paths.h"

using namespace vsatest;

namespace {

struct Table {
    std::vector<uint8_t> buf;
    vsa_table t;
    explicit Table(char which, double tol = 1e-4)
    {
        buf = build_table(which, tol);
        EXPECT_FALSE(buf.empty());
        EXPECT_EQ(vsa_table_open(&t, buf.data(), buf.size(), nullptr), VSA_TABLE_OK);
    }
};

// The executor's phase sequence: 1 kHz ticks at a period of `ticks` ticks.
uint64_t tick_phase(uint64_t k, uint64_t ticks)
{
    unsigned __int128 num = (unsigned __int128)k << 64;
    return uint64_t(num / ticks);
}

}  // namespace

class Cursor : public ::testing::TestWithParam<char> {};

TEST_P(Cursor, SequentialAndRandomAccessGiveTheSameBits)
{
    Table T(GetParam());
    vsa_interp_cursor cur;
    ASSERT_EQ(vsa_interp_init(&cur, &T.t, 0), VSA_INTERP_OK);
    // three cycles at 1 kHz and 2 s, then random phases (seeks)
    std::mt19937_64 rng(5);
    for (uint64_t k = 0; k < 8000; k++) {
        const uint64_t q = (k < 6000) ? tick_phase(k, 2000) : rng();
        int32_t p[6], pr[6];
        float m[6], mr[6];
        vsa_interp_eval(&cur, q, p, m);
        vsa_interp_eval_at(&T.t, q, pr, mr);
        for (int c = 0; c < 6; c++) {
            ASSERT_EQ(p[c], pr[c]) << "tick " << k << " channel " << c;
            ASSERT_EQ(std::memcmp(&m[c], &mr[c], sizeof(float)), 0) << "tick " << k << " channel " << c;
        }
    }
}

TEST_P(Cursor, MovesInConstantTimeInTheExecutorsOrder)
{
    // executor order: one seek at init, then one advance per knot passed, also
    // across the wrap; a seek only for a jump
    Table T(GetParam());
    vsa_interp_cursor cur;
    ASSERT_EQ(vsa_interp_init(&cur, &T.t, 0), VSA_INTERP_OK);
    // at least two ticks in the shortest segment, so that no segment is skipped
    uint32_t shortest = UINT32_MAX;
    for (uint32_t i = 0; i < T.t.knot_count; i++) shortest = std::min(shortest, vsa_table_segment_length(&T.t, i));
    const uint64_t ticks = std::max<uint64_t>(2000, 2 * ((uint64_t(1) << 32) / shortest + 1));
    const int cycles = 5;
    for (uint64_t k = 0; k < uint64_t(cycles) * ticks; k++) vsa_interp_eval(&cur, tick_phase(k, ticks), nullptr, nullptr);
    EXPECT_EQ(cur.seeks, 1u);
    EXPECT_EQ(cur.advances, cycles * T.t.knot_count - 1);
    vsa_interp_eval(&cur, uint64_t(1) << 63, nullptr, nullptr);  // half a cycle ahead: a seek
    EXPECT_EQ(cur.seeks, 2u);
    // a fast phase (20 ticks per cycle) passes several knots per tick: seeks
    // bound the work, and the result is still the random-access one
    for (uint64_t k = 0; k < 100; k++) {
        int32_t p[6], pr[6];
        vsa_interp_eval(&cur, tick_phase(k, 20), p, nullptr);
        vsa_interp_eval_at(&T.t, tick_phase(k, 20), pr, nullptr);
        for (int c = 0; c < 6; c++) ASSERT_EQ(p[c], pr[c]);
    }
}

TEST_P(Cursor, Binary32WithinTheErrorBudgetOfTheDoubleReference)
{
    // vsa_interp.c, items (3) and (4): before rounding the cursor is within
    // vsa_ref_float_bound() of the exact interpolant; after rounding to a count
    // within that plus half a count (and u |x|).
    Table T(GetParam());
    vsa_interp_cursor cur;
    ASSERT_EQ(vsa_interp_init(&cur, &T.t, 0), VSA_INTERP_OK);
    std::mt19937_64 rng(9);
    double worst = 0, worst_bound = 0, worst_ratio = 0, worst_slope = 0;
    const int N = 400000;
    for (int k = 0; k < N; k++) {
        const uint64_t q = (k < N / 2) ? tick_phase(uint64_t(k), 3001) : rng();
        int32_t p[6];
        float m[6];
        double pd[6], md[6];
        vsa_interp_eval(&cur, q, p, m);
        vsa_ref_eval_q64(&T.t, q, pd, md);
        for (int c = 0; c < 6; c++) {
            const double exact = pd[c] * VSA_COUNTS_PER_RAD;
            const double bound = vsa_ref_float_bound(&T.t, cur.seg, c) + 0.5 + std::fabs(exact) * 6e-8;
            const double e = std::fabs(double(p[c]) - exact);
            ASSERT_LE(e, bound) << "phase " << q << " channel " << c;
            // what the float part alone adds beyond the unavoidable half count
            worst = std::max(worst, e - 0.5);
            worst_bound = std::max(worst_bound, bound - 0.5);
            worst_ratio = std::max(worst_ratio, (e - 0.5) / (bound - 0.5));
            const double ms = md[c] * VSA_COUNTS_PER_RAD;
            worst_slope = std::max(worst_slope, std::fabs(double(m[c]) - ms) / double(T.t.ch[c].max_slope));
        }
    }
    std::printf("  path %c: |cursor - exact| beyond half a count at most %.3g counts; a-priori bound %.3g counts; "
                "slope error %.2g of max |dphi/du|\n",
                GetParam(), worst, worst_bound, worst_slope);
    EXPECT_LT(worst_ratio, 1.0);
    // the slope feeds the speed forward: a part in 10^5 of the peak speed
    EXPECT_LT(worst_slope, 1e-5);
}

TEST_P(Cursor, ExactAtKnotsAndC1AcrossTheWrap)
{
    Table T(GetParam());
    const vsa_table &t = T.t;
    for (uint32_t i = 0; i < t.knot_count; i++) {
        int32_t p[6], P[6];
        float m[6];
        vsa_interp_eval_at(&t, uint64_t(vsa_table_knot_phase(&t, i)) << 32, p, m);
        vsa_table_positions(&t, i, P);
        for (int c = 0; c < 6; c++) {
            EXPECT_EQ(p[c], P[c]) << "knot " << i << " channel " << c;  // t = 0: exactly the stored count
            const double M = vsa_table_slope(&t, i, c);
            EXPECT_NEAR(m[c], M, 4e-7 * std::fabs(M) + 1e-3) << "knot " << i;
        }
    }
    // just before the wrap the position is P_0 + k turns, within the slope times
    // the phase left and the rounding; the slope is continuous
    int32_t p0[6], p1[6];
    float m0[6], m1[6];
    vsa_interp_eval_at(&t, 0, p0, m0);
    vsa_interp_eval_at(&t, uint64_t(0) - (uint64_t(1) << 32), p1, m1);  // 2^-32 cycle before the end
    for (int c = 0; c < 6; c++) {
        const int64_t closing = int64_t(p0[c]) + int64_t(t.ch[c].winding) * VSA_POS_PER_TURN;
        EXPECT_LE(std::llabs(closing - p1[c]), 2 + int64_t(t.ch[c].max_slope / 4294967296.0)) << c;
        EXPECT_NEAR(m1[c], m0[c], 1e-4 * std::fabs(m0[c]) + 10.0) << c;
    }
}

TEST_P(Cursor, OnlyTheTop32BitsOfThePhaseMatter)
{
    Table T(GetParam());
    std::mt19937_64 rng(13);
    for (int k = 0; k < 2000; k++) {
        const uint64_t q = rng();
        int32_t a[6], b[6];
        vsa_interp_eval_at(&T.t, q & ~uint64_t(0xFFFFFFFFu), a, nullptr);
        vsa_interp_eval_at(&T.t, q | 0xFFFFFFFFu, b, nullptr);
        for (int c = 0; c < 6; c++) ASSERT_EQ(a[c], b[c]);
    }
}

INSTANTIATE_TEST_SUITE_P(Paths, Cursor, ::testing::Values('A', 'B', 'C'));

TEST(Cursor, TurnsAreIntegersAndDoNotDegradeOverManyCycles)
{
    // The executor adds k turns per cycle as an int32 (vsa_pos_add): after a
    // million cycles of path B (joint 1 turns forward, joint 3 back) the
    // command at a phase is the first cycle's plus exactly k 2^20 N counts,
    // modulo 2^32; a binary32 angle would be 2^20 times coarser than a count by then.
    Table T('B');
    int32_t p[6];
    vsa_interp_eval_at(&T.t, uint64_t(0x123456789abcdef0ull), p, nullptr);
    const uint64_t N = 1000000;
    int32_t turn[6] = {0};
    for (int c = 0; c < 6; c++)
        for (uint64_t n = 0; n < N; n++) turn[c] = vsa_pos_add(turn[c], T.t.ch[c].winding * VSA_POS_PER_TURN);
    for (int c = 0; c < 6; c++) {
        const int32_t cmd = vsa_pos_add(p[c], turn[c]);
        const int64_t expect = int64_t(p[c]) + int64_t(T.t.ch[c].winding) * VSA_POS_PER_TURN * int64_t(N);
        EXPECT_EQ(vsa_pos_diff(cmd, int32_t(uint32_t(uint64_t(expect)))), 0) << c;
        EXPECT_EQ(vsa_pos_diff(cmd, p[c]) % VSA_POS_PER_TURN, 0) << c;  // the same angle, whole turns away
    }
    // and the float spacing that would have been: 2 pi N 2^-24 rad >> the tolerance
    EXPECT_GT(kTwoPi * double(N) / 16777216.0, 1e-4 * 1000);
}

TEST(Cursor, CompatibleAndBadArguments)
{
    Table A('A'), A2('A', 2e-4), B('B');
    int ch = 7;
    EXPECT_EQ(vsa_interp_compatible(&A.t, &A.t, 0, 0.0f, &ch), 1);
    EXPECT_EQ(ch, -1);
    // two tolerances of the same path: within a few times their sum at u = 0
    EXPECT_EQ(vsa_interp_compatible(&A.t, &A2.t, 60, 1e5f, &ch), 1);
    EXPECT_EQ(vsa_interp_compatible(&A.t, &B.t, 1u << 30, 1e9f, &ch), 0);
    EXPECT_EQ(ch, 0);  // windings differ
    vsa_table zero;
    std::memset(&zero, 0, sizeof zero);
    EXPECT_EQ(vsa_interp_compatible(&A.t, &zero, 1, 1.0f, &ch), 0);
    vsa_interp_cursor cur;
    EXPECT_EQ(vsa_interp_init(&cur, &zero, 0), VSA_INTERP_ERR_NULL);
    EXPECT_EQ(vsa_interp_init(&cur, nullptr, 0), VSA_INTERP_ERR_NULL);
    EXPECT_EQ(vsa_interp_init(nullptr, &A.t, 0), VSA_INTERP_ERR_NULL);
    int32_t p[6] = {1, 1, 1, 1, 1, 1};
    vsa_interp_eval_at(&zero, 0, p, nullptr);
    for (int c = 0; c < 6; c++) EXPECT_EQ(p[c], 0);
}
