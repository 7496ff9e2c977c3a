// exec_motion_test.cc -- motion safety of the executor state machine against
// simulated drives (exec_rig.h): absolute multi-turn positions and the legal
// route to the table's start, the step bound across loop stalls (20, 100,
// 500 ms), quick stop / freeze / fault reset, the C2 ramp and where restart
// ramps begin, following error against the target in force, watchdog and start
// timeout in command periods. Spec: SYSTEM.md "Executor", "Motion safety".
#include "exec_rig.h"
#include "vsa_crc32.h"
#include "vsa_profile.h"

using namespace vsatest;

namespace {

constexpr double kTwoPow64 = 18446744073709551616.0;

// A crank-like path starting where the reference crank table does (phi1 =
// 0.748, phi3 = -1.219 at u = 0); with `wind`, phi1 turns +1 and phi3 -1 per cycle.
std::vector<uint8_t> start_table(bool wind)
{
    Samples s;
    s.n = 2001;
    s.u.resize(s.n);
    s.phi.resize(s.n * 6);
    for (size_t r = 0; r < s.n; r++) {
        double u = (r + 1 == s.n) ? 1.0 : double(r) / double(s.n - 1), w = kTwoPi * u;
        double *p = &s.phi[r * 6];
        s.u[r] = u;
        p[0] = 0.748 + (wind ? w : 0.0) + 0.5 * std::sin(w);
        p[1] = 0.8 * std::sin(w + 1.0) - 0.2 * std::cos(2 * w) + 0.2;
        p[2] = -1.219 - (wind ? w : 0.0) + 0.3 * std::sin(2 * w);
        for (int j = 0; j < 3; j++) p[3 + j] = 0.78 + 0.45 * std::sin(w + 0.7 * j);
    }
    double lo[6] = {-4, -4, -4, -0.1, -0.1, -0.1}, hi[6] = {4, 4, 4, 1.67, 1.67, 1.67};
    if (wind) lo[0] = -1, hi[0] = 8, lo[2] = -8, hi[2] = 1;
    return build_custom(s, lo, hi);
}

// Ramp to RUN; returns the last ramp output of channel c (where the ramp ended).
int32_t ramp_to_run(Rig &r, int c, int32_t *lo = nullptr, int32_t *hi = nullptr)
{
    int32_t end = r.out.pos[c];
    if (lo) *lo = *hi = end;
    for (int i = 0; i < 100000 && r.out.mode != VSA_MODE_RUN; i++) {
        end = r.out.pos[c];
        if (lo) *lo = std::min(*lo, end), *hi = std::max(*hi, end);
        r.step();
    }
    EXPECT_EQ(r.out.mode, VSA_MODE_RUN);
    return end;
}

}  // namespace

// ---- absolute positions --------------------------------------------------

TEST(ExecAbsolute, StartBeyondPiTakesTheShortRouteToTheTable)
{
    // phi1 measured at 3.5 rad (absolute), table start 0.748: the ramp moves
    // -2.75 rad and ends at 0.748, not at 0.748 + 2 pi; phi3 at -3.5 rad ends at
    // -1.219. Both for a channel with angle limits (winding 0: straight, inside
    // the limits) and for a winding one (the nearest representative, m = 0).
    for (bool wind : {false, true}) {
        Rig r(start_table(wind), 0.0);
        double p0[6];
        vsa_ref_eval(&r.table, 0.0, p0, nullptr);
        ASSERT_NEAR(p0[0], 0.748, 1e-3);
        ASSERT_NEAR(p0[2], -1.219, 1e-3);
        r.plant[0] = C(3.5);
        r.plant[2] = C(-3.5);
        r.step(VSA_REQ_START);
        ASSERT_EQ(r.out.mode, VSA_MODE_RAMP) << vsa_exec_strerror(r.out.reject_reason);
        EXPECT_NEAR(R(r.ex.ramp_dist[0]), p0[0] - 3.5, 1e-5) << "wind " << wind;
        EXPECT_NEAR(R(r.ex.ramp_dist[2]), p0[2] + 3.5, 1e-5);
        Rig copy = r;
        int32_t lo, hi;
        int32_t end0 = ramp_to_run(r, 0, &lo, &hi);
        EXPECT_EQ(end0, C(p0[0])) << "ends at the table's start";
        EXPECT_GE(lo, C(p0[0]) - 1) << "straight: never beyond the two ends";
        EXPECT_LE(hi, C(3.5));
        int32_t lo2, hi2;
        int32_t end2 = ramp_to_run(copy, 2, &lo2, &hi2);
        EXPECT_EQ(end2, C(p0[2]));
        EXPECT_GE(lo2, C(-3.5));
        EXPECT_LE(hi2, C(p0[2]) + 1);
        EXPECT_EQ(r.out.faults, 0u);
    }
}

TEST(ExecAbsolute, WindingJointTurnsAwayGoesToTheNearestRepresentative)
{
    for (int turns : {5, -7, 1000}) {
        Rig r('B', 0.0);
        const int32_t start = r.plant[0];
        const int32_t off = (turns > 0) ? -C(0.3) : C(0.4);
        r.plant[0] = vsa_pos_add(start, turns * VSA_POS_PER_TURN + off);
        r.step(VSA_REQ_START);
        ASSERT_EQ(r.out.mode, VSA_MODE_RAMP) << vsa_exec_strerror(r.out.reject_reason);
        EXPECT_EQ(r.ex.ramp_dist[0], -off);
        EXPECT_EQ(ramp_to_run(r, 0), vsa_pos_add(start, turns * VSA_POS_PER_TURN)) << turns << " turns";
    }
}

TEST(ExecAbsolute, WindingJointRunsAcrossTheCounterWrap)
{
    // 2047.9 turns: the int32 counter wraps modulo 2^32 a few cycles on (as a
    // CiA 402 drive's does); commands stay continuous and inside the limits.
    Rig r('B', 0.0);
    r.plant[0] = INT32_MAX - C(0.6);
    r.step(VSA_REQ_START);
    ASSERT_EQ(r.out.mode, VSA_MODE_RAMP) << vsa_exec_strerror(r.out.reject_reason);
    EXPECT_LT(std::abs(r.ex.ramp_dist[0]), VSA_POS_PER_TURN / 2 + 1);
    ramp_to_run(r, 0);
    bool wrapped = false;
    int64_t moved = 0;
    int32_t prev = r.out.pos[0];
    r.max_step = 0;
    for (int i = 0; i < 8000; i++) {
        r.step();
        ASSERT_EQ(r.out.faults, 0u) << "tick " << i;
        if (prev > 0 && r.out.pos[0] < 0) wrapped = true;
        moved += vsa_pos_diff(r.out.pos[0], prev);
        prev = r.out.pos[0];
    }
    EXPECT_TRUE(wrapped);
    EXPECT_LE(r.max_step, r.ex.step_max[0]);
    // one turn per cycle: phi1 = -pi + 2 pi u + 0.4 sin(2 pi u), within 0.4 / (2 pi) turn of u
    const double u = double(r.out.phase_q) / kTwoPow64;
    EXPECT_NEAR(double(moved) / VSA_POS_PER_TURN, double(r.out.cycles) + u, 0.07);
    EXPECT_GE(r.out.cycles, 3u);
}

TEST(ExecAbsolute, MeasuredRangeIsCheckedOnAbsoluteValues)
{
    // A joint with angle limits measured one turn away from a legal angle: a
    // wrapped value would look legal; the absolute one is not.
    Rig r('A', 0.0);
    const int32_t legal = r.plant[1];
    r.plant[1] = vsa_pos_add(legal, VSA_POS_PER_TURN);
    r.step(VSA_REQ_START);
    EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_OUT_OF_LIMITS);
    EXPECT_EQ(r.out.fault_channel, 1);
    EXPECT_EQ(r.out.mode, VSA_MODE_IDLE);
    // and while running: a jump of exactly one turn in a measurement
    r.plant[1] = legal;
    r.step(VSA_REQ_START);
    ASSERT_EQ(r.out.mode, VSA_MODE_RAMP);
    ramp_to_run(r, 1);
    for (int i = 0; i < 200; i++) r.step();
    r.stuck = true;
    r.plant[0] = vsa_pos_add(r.plant[0], -VSA_POS_PER_TURN);
    r.step();
    EXPECT_EQ(r.out.mode, VSA_MODE_QUICK_STOP);
    EXPECT_TRUE(r.out.faults & VSA_FAULT_MEAS_RANGE);
    EXPECT_EQ(r.out.fault_channel, 0);
}

// ---- stalls: the step bound and the overrun policy ------------------------

struct StallResult {
    int64_t max_call_step;     // largest per-call command step, counts
    int64_t max_cmd_step;      // largest step between consecutive commands sent
    int64_t old_policy_step;   // the step the old loop (one core tick per lost tick) would have sent
    uint32_t faults;
    uint8_t mode_after;
    uint64_t slipped;
};

// 250 Hz loop, 125 Hz commands, a period 2 % above the shortest (some channel
// near vmax = 10 rad/s), the loop stalled once for stall_ms mid-cycle.
static StallResult stall_run(int stall_ms)
{
    Rig r('B', 0.0);
    r.cfg.tick_ns = 4000000;
    r.cfg.cmd_period_ticks = 2;
    r.cfg.slew_ticks = 250;
    r.cfg.ramp_min_ticks = 25;
    for (int32_t &v : r.cfg.vmax) v = C(10.0);
    r.init();
    uint64_t pmin = vsa_exec_min_period_ns(&r.table, r.cfg.vmax, r.cfg.tick_ns);
    r.step(VSA_REQ_START, pmin * 102 / 100);
    EXPECT_EQ(r.out.accepted, VSA_REQ_START);
    r.run_until(VSA_MODE_RUN, 100000);
    while (r.out.cycles < 2) r.step();
    // stall where phi3 moves fastest (u = 0.75: phi3' = -2 pi (1 - 0.5 cos 4 pi u) peaks)
    while (r.out.phase_q < uint64_t(0.75 * kTwoPow64)) r.step();
    StallResult s = {};
    r.max_step = 0;
    int32_t last_cmd[6];
    std::memcpy(last_cmd, r.out.pos, sizeof last_cmd);
    if (!r.in.cmd_tick) {  // make the stalled call a command call
        r.step();
        std::memcpy(last_cmd, r.out.pos, sizeof last_cmd);
    }
    const uint32_t lost = uint32_t(stall_ms) * 1000000u / r.cfg.tick_ns;
    {
        // the old loop stepped the phase once per lost tick, then sent one command
        int64_t worst = 0;
        uint64_t q = r.ex.phase.q + (lost + 2) * r.ex.phase.f;
        for (int c = 0; c < 6; c++) worst = std::max<int64_t>(worst, std::llabs(vsa_pos_diff(r.path_at(q, c), last_cmd[c])));
        s.old_policy_step = worst;
    }
    for (int i = 0; i < 2000; i++) {
        if (i == 1) r.elapsed = 1 + lost;  // the wake-up after the stall
        r.step();
        if (r.in.cmd_tick && r.out.enable) {
            for (int c = 0; c < 6; c++)
                s.max_cmd_step = std::max<int64_t>(s.max_cmd_step, std::llabs(vsa_pos_diff(r.out.pos[c], last_cmd[c])));
            std::memcpy(last_cmd, r.out.pos, sizeof last_cmd);
        }
        for (int c = 0; c < 6; c++) EXPECT_LE(std::abs(r.out.vel[c]), r.cfg.vmax[c] + 1);
        if (i == 1) {
            EXPECT_EQ(r.out.slipped_ticks, lost);
        }
    }
    s.max_call_step = r.max_step;
    s.faults = r.out.faults;
    s.mode_after = r.out.mode;
    s.slipped = r.ex.diag.slipped_ticks;
    EXPECT_EQ(r.ex.diag.late_calls, 1u);
    EXPECT_EQ(r.ex.diag.max_slip, lost);
    EXPECT_LE(s.max_call_step, r.ex.step_max[0]) << "the step bound holds on every call";
    EXPECT_LE(s.max_cmd_step, int64_t(r.cfg.cmd_period_ticks) * r.ex.step_max[0]) << "and between commands";
    // the old policy would have broken it: the test could fail
    EXPECT_GT(s.old_policy_step, 2 * int64_t(r.cfg.cmd_period_ticks) * r.ex.step_max[0]);
    char names[64];
    std::printf("stall %3d ms: largest step between commands %.4f rad (bound vmax * T_cmd = %.4f rad; "
                "old loop: %.4f rad), slipped %llu ticks, faults %s, then %s\n",
                stall_ms, R(s.max_cmd_step), R(int64_t(r.cfg.cmd_period_ticks) * r.ex.step_max[0]),
                R(s.old_policy_step), (unsigned long long)s.slipped, vsa_fault_names(s.faults, names, sizeof names),
                vsa_mode_name(s.mode_after));
    return s;
}

TEST(ExecStall, ShortStallSlipsThePhaseWithoutAStep)
{
    // 20 ms = 5 ticks = 2.5 command periods <= overrun_periods (4): runs on
    StallResult s = stall_run(20);
    EXPECT_EQ(s.faults, 0u);
    EXPECT_EQ(s.mode_after, VSA_MODE_RUN);
    EXPECT_EQ(s.slipped, 5u);
}

TEST(ExecStall, LongStallsQuickStopWithAnOverrunFault)
{
    for (int ms : {100, 500}) {
        StallResult s = stall_run(ms);
        EXPECT_EQ(s.faults, VSA_FAULT_OVERRUN) << ms << " ms";
        EXPECT_EQ(s.mode_after, VSA_MODE_HOLD);
    }
}

TEST(ExecStall, OverrunThresholdIsExact)
{
    for (uint32_t extra : {0u, 1u}) {
        Rig r('A', 0.0);
        r.start_and_run(500);
        r.elapsed = 1 + r.ex.overrun_ticks + extra;
        r.step();
        EXPECT_EQ(r.out.faults, extra ? VSA_FAULT_OVERRUN : 0u);
        EXPECT_EQ(r.out.mode, extra ? VSA_MODE_QUICK_STOP : VSA_MODE_RUN);
        EXPECT_EQ(r.ex.diag.overrun_trips, extra);
    }
    Rig r('A', 0.0);
    EXPECT_EQ(r.ex.overrun_ticks, r.cfg.overrun_periods * r.cfg.cmd_period_ticks);
    EXPECT_GE(r.cfg.overrun_periods, 3u);
    EXPECT_LE(r.cfg.overrun_periods, 5u);
    r.elapsed = 0;  // a second call within the tick counts as one
    r.step();
    EXPECT_EQ(r.out.slipped_ticks, 0u);
    EXPECT_EQ(r.ex.diag.late_calls, 0u);
}

TEST(ExecStall, StepGuardFreezesOnAnImpossibleStep)
{
    // White box: corrupt the last command so the next path command would step;
    // the guard (checked last) must freeze on the last command instead of sending it.
    Rig r('A', 0.0);
    r.start_and_run(300);
    r.ex.cmd_pos[1] = vsa_pos_add(r.ex.cmd_pos[1], 10 * r.ex.step_max[1]);
    const int32_t held = r.ex.cmd_pos[1];
    r.step();
    EXPECT_EQ(r.out.faults, VSA_FAULT_STEP);
    EXPECT_EQ(r.out.fault_channel, 1);
    EXPECT_EQ(r.out.mode, VSA_MODE_HOLD);
    EXPECT_EQ(r.out.stop, VSA_STOP_FREEZE);
    EXPECT_EQ(r.out.pos[1], held);
    for (int c = 0; c < 6; c++) EXPECT_EQ(r.out.vel[c], 0);
    EXPECT_EQ(r.ex.diag.step_trips, 1u);
}

// The command checks on a path set-point: a table whose interpolant leaves its
// limits between knots, and one that understates its largest slope. The tick
// skips the checks its segment bounds prove (vsa_exec.c, path_setpoint); these
// are the cases where they must not be skipped.
TEST(ExecChecks, PathLeavingItsLimitsBetweenKnotsFreezes)
{
    // limits 1e-6 rad beyond the samples: the interpolant's overshoot (up to the
    // 1e-4 rad tolerance) leaves them somewhere in the cycle
    Samples s = path_samples('A');
    double lo[6], hi[6];
    for (int c = 0; c < 6; c++) {
        lo[c] = 1e9, hi[c] = -1e9;
        for (size_t k = 0; k < s.n; k++) lo[c] = std::min(lo[c], s.phi[k * 6 + c]), hi[c] = std::max(hi[c], s.phi[k * 6 + c]);
        lo[c] -= 1e-6, hi[c] += 1e-6;
    }
    Rig r(build_custom(s, lo, hi), 0.0);
    r.cfg.limit_margin = 0;
    r.init();
    r.start_and_run();
    int proven = 0, ticks = 0;
    vsa_exec_output last = r.out;
    while (r.out.mode == VSA_MODE_RUN && ticks < 10000) {
        last = r.out;
        r.step();
        proven += __builtin_popcount(r.ex.tick_lim_proven);
        ticks++;
    }
    ASSERT_EQ(r.out.mode, VSA_MODE_HOLD) << "the overshoot went unnoticed for " << ticks << " ticks";
    EXPECT_EQ(r.out.faults, VSA_FAULT_POS_LIMIT);
    EXPECT_EQ(r.out.stop, VSA_STOP_FREEZE);
    const int c = r.out.fault_channel;
    ASSERT_GE(c, 0);
    EXPECT_EQ(r.out.pos[c], last.pos[c]) << "the last command that passed";
    const int32_t v = vsa_pos_diff(r.path_at(r.ex.phase.q, c), r.ex.turn[c]);
    EXPECT_TRUE(v < r.ex.ch[c].pos_min || v > r.ex.ch[c].pos_max) << "the path itself is outside there";
    EXPECT_GT(proven, 2 * ticks) << "most channels' checks were proven by their segments on the way";
}

TEST(ExecChecks, TableUnderstatingItsSlopeTripsTheSpeedLimit)
{
    // max |dphi/du| lowered to the largest knot slope (the interpolant's peak
    // lies between knots), the CRC made right: the reader accepts it, the
    // period check believes it, and the speed check must catch the real peak
    std::vector<uint8_t> buf = build_table('A');
    vsa_table t;
    ASSERT_EQ(vsa_table_open(&t, buf.data(), buf.size(), nullptr), VSA_TABLE_OK);
    int worst = -1;
    double ratio = 1.0;
    uint32_t knot_max[6] = {0};
    for (int c = 0; c < 6; c++) {
        for (uint32_t i = 0; i < t.knot_count; i++)
            knot_max[c] = std::max<uint32_t>(knot_max[c], uint32_t(std::abs(vsa_table_slope(&t, i, unsigned(c)))));
        const double q = double(t.ch[c].max_slope) / knot_max[c];
        if (q > ratio) ratio = q, worst = c;
    }
    ASSERT_GE(worst, 0);
    ASSERT_GT(ratio, 1.0 + 1e-4) << "the path needs a peak speed between knots";
    vsa_table_put_le32(buf.data() + VSA_TABLE_FILE_HEADER_SIZE + VSA_TABLE_CHANNEL_DESC_SIZE * worst + VSA_COFF_MAX_SLOPE,
                 knot_max[worst]);
    vsa_table_put_le32(buf.data() + buf.size() - 4, vsa_crc32(buf.data(), buf.size() - 4));
    Rig r(buf, 0.0);
    // vmax of that channel just what the stated slope needs at the 2 s period
    r.cfg.vmax[worst] = int32_t(std::ceil(knot_max[worst] * 0.5 * (1.0 + 1e-5)));
    r.init();
    r.start_and_run();
    int ticks = 0;
    while (r.out.mode == VSA_MODE_RUN && ticks < 10000) r.step(), ticks++;
    ASSERT_EQ(r.out.mode, VSA_MODE_HOLD) << "a speed above vmax went unnoticed for " << ticks << " ticks";
    EXPECT_EQ(r.out.faults, VSA_FAULT_SPEED_LIMIT);
    EXPECT_EQ(r.out.fault_channel, worst);
    EXPECT_EQ(r.out.stop, VSA_STOP_FREEZE);
    for (int c = 0; c < 6; c++) EXPECT_EQ(r.out.vel[c], 0);
}

// ---- stops ----------------------------------------------------------------

TEST(ExecStop, HoldQuickStopsAlongThePathWithBoundedDeceleration)
{
    Rig r('B', 0.0);
    for (int32_t &a : r.cfg.amax) a = C(30.0);
    r.init();
    r.start_and_run(1500, 1000000000ull);
    // the path's own acceleration at this rate: over a whole cycle
    r.max_dvel = 0;
    for (int i = 0; i < 1000; i++) r.step();
    const int32_t run_dvel = r.max_dvel;
    const float rate0 = r.out.rate;
    double slope = 0;
    for (int c = 0; c < 6; c++) slope = std::max(slope, double(r.ex.ch[c].max_slope));
    const double T_pred = 1.5 * slope * rate0 / r.cfg.amax[0];  // s: 1.5 v / amax
    r.max_dvel = 0;
    r.step(VSA_REQ_HOLD);
    EXPECT_EQ(r.out.accepted, VSA_REQ_HOLD);
    EXPECT_EQ(r.out.mode, VSA_MODE_QUICK_STOP);
    EXPECT_EQ(r.out.stop, VSA_STOP_QUICK);
    int n = 0;
    float prev_rate = rate0;
    while (r.out.mode == VSA_MODE_QUICK_STOP) {
        for (int c = 0; c < 6; c++) ASSERT_EQ(r.out.pos[c], r.path_at(r.out.phase_q, c)) << "on the path, tick " << n;
        ASSERT_LE(r.out.rate, prev_rate) << "the rate only falls";
        prev_rate = r.out.rate;
        r.step();
        ASSERT_LT(++n, 100000);
    }
    EXPECT_EQ(r.out.mode, VSA_MODE_HOLD);
    EXPECT_GT(n, 10) << "a controlled stop, not a freeze";
    EXPECT_LE(n, int(T_pred / r.tick_s()) + 2);
    // deceleration: the path's own acceleration plus at most amax
    EXPECT_LE(r.max_dvel, run_dvel + r.cfg.amax[0] * r.tick_s() + 2);
    EXPECT_EQ(r.out.enable, 1);
    EXPECT_EQ(r.out.faults, 0u);
    EXPECT_EQ(r.out.stop, VSA_STOP_QUICK);
    int32_t held[6];
    std::memcpy(held, r.out.pos, sizeof held);
    for (int i = 0; i < 50; i++) r.step();
    for (int c = 0; c < 6; c++) {
        EXPECT_EQ(r.out.pos[c], held[c]);
        EXPECT_EQ(r.out.vel[c], 0);
    }
    EXPECT_EQ(r.ex.diag.quick_stops, 1u);
    std::printf("quick stop from %.3f cycles/s: %d ticks (bound 1.5 v / amax = %.0f ticks), largest speed change "
                "%.3f rad/s per tick (path alone %.3f, amax * tick %.3f)\n",
                rate0, n, T_pred / r.tick_s(), R(r.max_dvel), R(run_dvel), R(r.cfg.amax[0]) * r.tick_s());
}

TEST(ExecStop, QuickStopInTheRampStaysOnTheRampsLine)
{
    Rig r('A', 0.3);
    r.step(VSA_REQ_START);
    ASSERT_EQ(r.out.mode, VSA_MODE_RAMP);
    const uint32_t len = r.ex.ramp_len;
    for (uint32_t i = 0; i < len / 3; i++) r.step();
    int32_t from[6], dist[6];
    std::memcpy(from, r.ex.ramp_from, sizeof from);
    std::memcpy(dist, r.ex.ramp_dist, sizeof dist);
    r.max_dvel = 0;
    r.step(VSA_REQ_HOLD);
    ASSERT_EQ(r.out.mode, VSA_MODE_QUICK_STOP);
    while (r.out.mode == VSA_MODE_QUICK_STOP) {
        double f0 = double(vsa_pos_diff(r.out.pos[0], from[0])) / dist[0];
        for (int c = 0; c < 6; c++) {
            double f = double(vsa_pos_diff(r.out.pos[c], from[c])) / dist[c];
            ASSERT_GE(f, -1e-5);
            ASSERT_LE(f, 1 + 1e-5);
            ASSERT_NEAR(f, f0, 2.0 / std::abs(dist[c])) << "all channels at the same fraction: on the line";
        }
        r.step();
    }
    ASSERT_EQ(r.out.mode, VSA_MODE_HOLD);
    // the ramp's own acceleration (fraction * amax) plus the stop's (amax)
    EXPECT_LE(r.max_dvel, (1 + r.cfg.ramp_speed_fraction) * r.cfg.amax[0] * r.tick_s() + 2);
    // resume: from the last command, no step, onto the path
    int32_t last[6];
    std::memcpy(last, r.out.pos, sizeof last);
    r.max_step = 0;
    r.step(VSA_REQ_RESUME);
    ASSERT_EQ(r.out.mode, VSA_MODE_RAMP);
    for (int c = 0; c < 6; c++) EXPECT_EQ(r.ex.ramp_from[c], last[c]);
    ramp_to_run(r, 0);
    EXPECT_LE(r.max_step, r.ex.step_max[0]);
}

TEST(ExecStop, FreezeStopsTheSetPointAtOnceAndNeedsAReset)
{
    Rig r('A', 0.0);
    r.start_and_run(700);
    int32_t last[6];
    std::memcpy(last, r.out.pos, sizeof last);
    r.step(VSA_REQ_FREEZE);
    EXPECT_EQ(r.out.mode, VSA_MODE_HOLD);
    EXPECT_EQ(r.out.stop, VSA_STOP_FREEZE);
    EXPECT_EQ(r.out.faults, VSA_FAULT_FREEZE);
    for (int c = 0; c < 6; c++) {
        EXPECT_EQ(r.out.pos[c], last[c]);
        EXPECT_EQ(r.out.vel[c], 0);
    }
    // the runtime keeps sending FREEZE while the bus is down: the reset keeps the fault
    r.step(VSA_REQ_FREEZE | VSA_REQ_FAULT_RESET | VSA_REQ_RESUME);
    EXPECT_EQ(r.out.faults, VSA_FAULT_FREEZE);
    EXPECT_EQ(r.out.rejected, VSA_REQ_RESUME);
    EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_FAULT_ACTIVE);
    r.step(VSA_REQ_RESUME);  // the bus is back, but no reset yet
    EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_FAULT_ACTIVE);
    r.step(VSA_REQ_FAULT_RESET);
    EXPECT_EQ(r.out.faults, 0u);
    EXPECT_EQ(r.out.mode, VSA_MODE_HOLD);
    r.step(VSA_REQ_RESUME);
    EXPECT_EQ(r.out.mode, VSA_MODE_RAMP);
    EXPECT_GE(r.run_until(VSA_MODE_RUN, 10000), 0);
    EXPECT_EQ(r.ex.diag.freezes, 1u);
}

TEST(ExecStop, FaultResetIsSeparateFromResume)
{
    Rig r('A', 0.0);
    r.start_and_run(400);
    r.faulty = 1;
    r.step();
    r.faulty = 0;
    ASSERT_GE(r.run_until(VSA_MODE_HOLD, 10000), 0);
    EXPECT_EQ(r.out.faults, VSA_FAULT_JOINT);
    // the condition is gone, but RESUME alone neither clears the fault nor moves
    int32_t held[6];
    std::memcpy(held, r.out.pos, sizeof held);
    r.step(VSA_REQ_RESUME);
    EXPECT_EQ(r.out.rejected, VSA_REQ_RESUME);
    EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_FAULT_ACTIVE);
    EXPECT_EQ(r.out.mode, VSA_MODE_HOLD);
    EXPECT_EQ(r.out.faults, VSA_FAULT_JOINT);
    // FAULT_RESET clears it and moves nothing
    r.step(VSA_REQ_FAULT_RESET);
    EXPECT_EQ(r.out.accepted, VSA_REQ_FAULT_RESET);
    EXPECT_EQ(r.out.faults, 0u);
    for (int i = 0; i < 50; i++) {
        ASSERT_EQ(r.out.mode, VSA_MODE_HOLD);
        for (int c = 0; c < 6; c++) {
            ASSERT_EQ(r.out.pos[c], held[c]);
            ASSERT_EQ(r.out.vel[c], 0);
        }
        r.step();
    }
    r.step(VSA_REQ_RESUME);
    EXPECT_EQ(r.out.accepted, VSA_REQ_RESUME);
    EXPECT_EQ(r.out.mode, VSA_MODE_RAMP);
}

TEST(ExecStop, StopDuringAQuickStopDisablesOnceStanding)
{
    Rig r('A', 0.0);
    r.start_and_run(1200);
    r.step(VSA_REQ_HOLD);
    ASSERT_EQ(r.out.mode, VSA_MODE_QUICK_STOP);
    r.step(VSA_REQ_STOP);
    EXPECT_EQ(r.out.mode, VSA_MODE_QUICK_STOP) << "keeps decelerating, enabled";
    EXPECT_EQ(r.out.enable, 1);
    ASSERT_GE(r.run_until(VSA_MODE_IDLE, 10000), 1);
    EXPECT_EQ(r.out.enable, 0);
    EXPECT_EQ(r.out.stop, VSA_STOP_NONE);
}

// ---- the ramp -------------------------------------------------------------

TEST(ExecRamp, StartRampIsC2WithinTheAccelerationLimit)
{
    Rig r('A', 0.3);
    r.step(VSA_REQ_START);
    ASSERT_EQ(r.out.mode, VSA_MODE_RAMP);
    const double ar = r.cfg.amax[0] * r.cfg.ramp_speed_fraction;  // counts/s^2
    // with 0.3 rad per channel at 20 rad/s, the acceleration sets the length
    const double T = r.ex.ramp_len * r.tick_s();
    EXPECT_NEAR(T, std::sqrt(VSA_PROFILE_QUINTIC_PEAK_DD * C(0.3) / ar), 3 * r.tick_s());
    int32_t dv_first = -1, dv_max = 0;
    for (int k = 0; r.out.mode == VSA_MODE_RAMP; k++) {
        r.step();
        if (k == 0) dv_first = std::abs(r.out.vel[0]);  // from 0 at the START call
        dv_max = std::max(dv_max, std::abs(r.out.vel[0] - r.prev.vel[0]));
    }
    ASSERT_EQ(r.out.mode, VSA_MODE_RUN);
    // acceleration continuous: starts at 0 (a smoothstep would change the speed
    // by 6 d / T^2 per second from the first tick)
    EXPECT_LT(dv_first, 0.1 * VSA_PROFILE_QUINTIC_PEAK_DD * C(0.3) / (T * T) * r.tick_s());
    EXPECT_LE(dv_max, ar * r.tick_s() * 1.001 + 2);
    EXPECT_GT(dv_max, ar * r.tick_s() * 0.95) << "the shortest ramp: at the bound";
}

TEST(ExecRamp, ResumeStartsFromTheLastCommandNotTheMeasurement)
{
    Rig r('A', 0.0);
    r.kind = Plant::Lag;
    r.start_and_run(900);
    r.step(VSA_REQ_HOLD);
    ASSERT_GE(r.run_until(VSA_MODE_HOLD, 10000), 0);
    for (int i = 0; i < 100; i++) r.step();
    // the arm sits 0.04 rad off the held command (load, compliance), within the window
    r.stuck = true;
    r.plant[1] = vsa_pos_add(r.ex.cmd_pos[1], C(0.04));
    r.step();
    ASSERT_EQ(r.out.faults, 0u);
    int32_t last[6];
    std::memcpy(last, r.out.pos, sizeof last);
    r.max_step = 0;
    r.step(VSA_REQ_RESUME);
    ASSERT_EQ(r.out.mode, VSA_MODE_RAMP);
    for (int c = 0; c < 6; c++) EXPECT_EQ(r.ex.ramp_from[c], last[c]) << c;
    EXPECT_LE(std::abs(vsa_pos_diff(r.out.pos[1], last[1])), r.ex.step_max[1]);
    EXPECT_GT(C(0.04), r.ex.step_max[1]) << "starting from the measurement would have stepped";
    r.stuck = false;
    ramp_to_run(r, 1);
    EXPECT_LE(r.max_step, r.ex.step_max[1]);
    EXPECT_EQ(r.ex.diag.step_trips, 0u);
}

TEST(ExecRamp, DisabledDriveIsEnabledAgainWhereItIsAndResumesWithoutAStep)
{
    Rig r('A', 0.0);
    r.start_and_run(900);
    // joint 2 (channels 1 and 4) faults and its drive disables itself
    r.faulty = 2;
    r.disabled = 2;
    r.step();
    EXPECT_EQ(r.out.mode, VSA_MODE_QUICK_STOP);
    ASSERT_GE(r.run_until(VSA_MODE_HOLD, 10000), 0);
    // disabled, it sags; its commands follow it, and it is not compared
    r.stuck = true;
    r.plant[1] = vsa_pos_add(r.plant[1], C(0.3));
    r.plant[4] = vsa_pos_add(r.plant[4], -C(0.1));
    const int32_t held0 = r.out.pos[0];
    r.step();
    EXPECT_EQ(r.out.pos[1], r.plant[1]);
    EXPECT_EQ(r.out.pos[4], r.plant[4]);
    EXPECT_EQ(r.out.pos[0], held0) << "the other joints hold";
    EXPECT_EQ(r.out.faults, VSA_FAULT_JOINT) << "no following or step fault for a disabled drive";
    r.faulty = 0;
    r.step(VSA_REQ_FAULT_RESET | VSA_REQ_RESUME);
    EXPECT_EQ(r.out.faults, 0u);
    EXPECT_EQ(r.out.rejected, VSA_REQ_RESUME);
    EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_DISABLED) << "not while the drive is disabled";
    // the runtime enables it again with its target at out.pos, where it is
    r.disabled = 0;
    r.stuck = false;
    r.step();
    const int32_t sagged = r.out.pos[1];
    EXPECT_EQ(sagged, r.in.meas[1]);
    r.max_step = 0;
    r.step(VSA_REQ_RESUME);
    ASSERT_EQ(r.out.accepted, VSA_REQ_RESUME) << vsa_exec_strerror(r.out.reject_reason);
    EXPECT_EQ(r.ex.ramp_from[1], sagged) << "the re-enabled joint starts where it is";
    EXPECT_EQ(r.ex.ramp_from[0], held0) << "the others from their last command";
    ramp_to_run(r, 1);
    EXPECT_LE(r.max_step, r.ex.step_max[1]);
    EXPECT_EQ(r.out.faults, 0u);
}

TEST(ExecRamp, StartWaitsForEveryDriveEnabled)
{
    Rig r('A', 0.0);
    r.disabled = 4;
    r.step(VSA_REQ_START);
    for (int i = 0; i < 50; i++) r.step();
    EXPECT_EQ(r.out.mode, VSA_MODE_WAIT_FEEDBACK);
    EXPECT_EQ(r.out.missing_mask, 4);
    r.disabled = 0;
    r.step();
    EXPECT_EQ(r.out.mode, VSA_MODE_RAMP);
}

TEST(ExecRamp, StartFromStoppedRampsFromTheLastCommand)
{
    Rig r('A', 0.0);
    r.start_and_run();
    r.step(VSA_REQ_STOP_NOW);
    ASSERT_GE(r.run_until(VSA_MODE_STOPPED, 10000), 0);
    r.stuck = true;
    r.plant[0] = vsa_pos_add(r.plant[0], C(0.03));
    r.step();
    int32_t last0 = r.out.pos[0];
    r.step(VSA_REQ_START);
    ASSERT_EQ(r.out.mode, VSA_MODE_RAMP);
    EXPECT_EQ(r.ex.ramp_from[0], last0);
}

// ---- monitoring ---------------------------------------------------------------

TEST(ExecMonitor, FollowingErrorIsMeasuredAgainstTheTargetInForce)
{
    // Drives whose feedback shows the target of two commands ago, exactly: the
    // error against the target in force is 0; against the current command it
    // is the path's motion over those two periods.
    Rig r('B', 0.0);
    r.kind = Plant::Delay;
    r.delay = 2;
    r.start_and_run(0, 1000000000ull);
    int64_t err = 0, bias = 0;
    for (int i = 0; i < 3000; i++) {
        r.step();
        ASSERT_EQ(r.out.faults, 0u) << "tick " << i;
        for (int c = 0; c < 6; c++) {
            err = std::max<int64_t>(err, std::llabs(r.out.follow_err[c]));
            bias = std::max<int64_t>(bias, std::llabs(vsa_pos_diff(r.in.meas[c], r.out.pos[c])));
        }
    }
    EXPECT_EQ(err, 0);
    EXPECT_GT(bias, C(0.03)) << "the bias of comparing with the current command";
    // a tight window: the right comparison passes, the biased one trips
    for (int lie : {0, 1}) {
        Rig t('B', 0.0);
        t.kind = Plant::Delay;
        t.delay = 2;
        t.cfg.following_floor = C(0.01);
        t.cfg.following_periods = 1;
        t.init();
        if (lie) t.age_override = 0;
        t.step(VSA_REQ_START, 1000000000ull);
        for (int i = 0; i < 6000 && t.out.faults == 0; i++) t.step();
        EXPECT_EQ(t.out.faults, lie ? VSA_FAULT_FOLLOWING : 0u) << "age told " << (lie ? "wrong" : "right");
    }
}

TEST(ExecMonitor, FollowingMonitorIsOnByDefaultWithTheDerivedWindow)
{
    Rig r('A', 0.0);
    vsa_exec_config def;
    vsa_exec_config_default(&def);
    for (int c = 0; c < 6; c++) EXPECT_EQ(def.following_window[c], 0) << "derived by default";
    r.start_and_run();
    // W = floor + periods * T_cmd * max|dphi/du| / P (the ramp here is of length 0)
    const double T_cmd = r.cfg.cmd_period_ticks * r.tick_s();
    for (int c = 0; c < 6; c++) {
        double v = r.table.ch[c].max_abs_slope * VSA_COUNTS_PER_RAD / 2.0;
        EXPECT_NEAR(r.ex.follow_window[c], r.cfg.following_floor + r.cfg.following_periods * T_cmd * v, 2) << c;
    }
    for (int i = 0; i < 300; i++) r.step();
    r.stuck = true;  // the drives stop following
    int n = r.run_until(VSA_MODE_QUICK_STOP, 5000);
    ASSERT_GT(n, 0);
    EXPECT_TRUE(r.out.faults & VSA_FAULT_FOLLOWING);
    EXPECT_GE(r.out.fault_channel, 0);
    EXPECT_EQ(r.ex.diag.following_trips, 1u);
    // it tripped as soon as the command had moved one window away from the stuck drive
    const int c = r.out.fault_channel;
    EXPECT_GT(std::llabs(r.out.follow_err[c]), r.ex.follow_window[c]);
    EXPECT_LT(std::llabs(r.out.follow_err[c]), r.ex.follow_window[c] + 2 * r.ex.step_max[c] * r.cfg.cmd_period_ticks);
}

TEST(ExecMonitor, OldSamplesAreNotComparedButCounted)
{
    Rig r('A', 0.0);
    r.age_override = VSA_FOLLOW_HISTORY;
    r.start_and_run(100);
    EXPECT_GT(r.ex.diag.following_unchecked, 100u);
    EXPECT_EQ(r.out.faults, 0u);
}

TEST(ExecMonitor, WatchdogCountsCommandPeriods)
{
    for (uint32_t per : {2u, 4u}) {
        for (uint32_t stall : {1u, 5u}) {
            Rig r('A', 0.0);
            r.cfg.cmd_period_ticks = per;
            r.init();
            EXPECT_GE(r.cfg.watchdog_periods, 3u);
            EXPECT_LE(r.cfg.watchdog_periods, 5u);
            r.start_and_run(500);
            r.silent = 4;
            int calls = 0;
            while (r.out.mode == VSA_MODE_RUN && calls < 1000) {
                r.elapsed = stall;  // a slow loop: the age is wall-clock ticks
                r.step();
                calls++;
            }
            const uint32_t limit = r.cfg.watchdog_periods * per;
            EXPECT_EQ(r.out.mode, VSA_MODE_QUICK_STOP);
            EXPECT_EQ(r.out.faults & VSA_FAULT_WATCHDOG, VSA_FAULT_WATCHDOG);
            EXPECT_EQ(uint32_t(calls), limit / stall + 1) << "period " << per << " stall " << stall;
        }
    }
}

TEST(ExecMonitor, StartTimeoutNamesTheMissingJoint)
{
    Rig r('A', 0.0);
    r.silent = 2;  // joint 2 silent from the start
    r.step(VSA_REQ_START);
    EXPECT_EQ(r.out.accepted, VSA_REQ_START);
    const uint32_t limit = r.cfg.start_timeout_periods * r.cfg.cmd_period_ticks;
    uint32_t calls = 0;
    while (r.out.mode == VSA_MODE_WAIT_FEEDBACK && calls < 10 * limit) {
        EXPECT_EQ(r.out.missing_mask, 2);
        r.step();
        calls++;
    }
    EXPECT_EQ(calls, limit + 1);
    EXPECT_EQ(r.out.mode, VSA_MODE_IDLE);
    EXPECT_EQ(r.out.rejected, VSA_REQ_START);
    EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_START_TIMEOUT);
    EXPECT_EQ(r.out.missing_mask, 2);
    EXPECT_EQ(r.out.faults, VSA_FAULT_START_TIMEOUT);
    EXPECT_EQ(r.ex.diag.start_timeouts, 1u);
    // the joint is back: a new START clears the fault and runs
    r.silent = 0;
    r.step(VSA_REQ_START);
    EXPECT_EQ(r.out.faults, 0u);
    EXPECT_GE(r.run_until(VSA_MODE_RUN, 100000), 0);
}
