// exec_test.cc -- the executor state machine against simulated drives
// (exec_rig.h): start-up ramp, cycles, winding, period change, normal stops,
// reactions to faults, resume, hot swap, refusals, counters; positions in counts.
// Spec: SYSTEM.md "Executor". The safe-motion items (absolute positions, stalls,
// quick stop and freeze, C2 ramp, monitoring) are in exec_motion_test.cc.
#include "exec_rig.h"

using namespace vsatest;

TEST(Exec, NominalStartRampRunFollowsTheTable)
{
    Rig r('A');
    r.step(VSA_REQ_START);
    EXPECT_EQ(r.out.accepted, VSA_REQ_START);
    EXPECT_EQ(r.out.mode, VSA_MODE_RAMP);  // all joints already fresh
    // ramp: continuous from the measured position, speed-limited
    const double vr = r.cfg.vmax[0] * r.cfg.ramp_speed_fraction;
    int32_t last[6];
    std::memcpy(last, r.plant, sizeof last);
    for (int c = 0; c < 6; c++) EXPECT_EQ(r.out.pos[c], last[c]) << "the ramp starts at the measurement";
    int ramp_ticks = 0;
    while (r.out.mode == VSA_MODE_RAMP) {
        r.step();
        for (int c = 0; c < 6; c++) {
            ASSERT_LE(std::abs(r.out.vel[c]), vr * (1 + 1e-6) + 1);
            ASSERT_LE(std::abs(vsa_pos_diff(r.out.pos[c], last[c])), vr * r.tick_s() + 1);
            last[c] = r.out.pos[c];
        }
        ASSERT_LT(++ramp_ticks, 100000);
    }
    ASSERT_EQ(r.out.mode, VSA_MODE_RUN);
    r.max_dvel = 0;  // the ramp itself accelerates; measure from here
    // Three cycles; after the start slew the command is the table as the float32
    // cursor evaluates it: within one count of the double reference (the
    // evaluation's error budget, vsa_interp.c), the speed likewise.
    int wraps = 0;
    int64_t worst = 0;
    double worst_vel = 0;
    for (int i = 0; i < 6500; i++) {
        r.step();
        wraps += r.out.cycle_wrapped;
        ASSERT_EQ(r.out.mode, VSA_MODE_RUN);
        ASSERT_EQ(r.out.faults, 0u);
        if (i > (int)r.cfg.slew_ticks) {
            double p[6], d[6];
            vsa_ref_eval_q64(&r.table, r.ex.phase.q, p, d);
            for (int c = 0; c < 6; c++) {
                worst = std::max<int64_t>(worst, std::llabs(vsa_pos_diff(r.out.pos[c], C(p[c]))));
                // period 2 s: du/dt = 0.5; the speed is rounded to whole counts/s
                double want = d[c] * VSA_COUNTS_PER_RAD * 0.5;
                worst_vel = std::max(worst_vel, std::fabs(r.out.vel[c] - want) - std::fabs(want) * 1e-6);
            }
        }
    }
    EXPECT_LE(worst, 1);
    EXPECT_LE(worst_vel, 0.5);
    EXPECT_EQ(wraps, 3);
    EXPECT_EQ(r.ex.diag.cycles, 3u);
    // Natural acceleration of this path at a 2 s period is ~0.04 rad/s per tick;
    // a jump in speed would be of the order of the speed itself (~3 rad/s).
    EXPECT_LT(r.max_dvel, C(0.1)) << "commanded speed must not jump";
}

TEST(Exec, WindingJointStaysContinuousAcrossCycles)
{
    Rig r('B', 0.0);
    r.start_and_run();
    int32_t prev0 = r.out.pos[0], prev2 = r.out.pos[2];
    int64_t moved0 = 0;
    for (int i = 0; i < 2000 * 5; i++) {
        r.step();
        ASSERT_LT(std::abs(vsa_pos_diff(r.out.pos[0], prev0)), C(0.05)) << "tick " << i;
        ASSERT_LT(std::abs(vsa_pos_diff(r.out.pos[2], prev2)), C(0.05));
        moved0 += vsa_pos_diff(r.out.pos[0], prev0);
        prev0 = r.out.pos[0];
        prev2 = r.out.pos[2];
    }
    // joint 1 turned forward about 5 times (plus the start slew's lag), joint 3 backward
    const double u = double(r.out.phase_q) / 18446744073709551616.0;
    EXPECT_NEAR(double(moved0) / VSA_POS_PER_TURN, double(r.out.cycles) + u, 0.15);
    EXPECT_GE(r.out.cycles, 4u);
    EXPECT_EQ(r.out.faults, 0u);
}

TEST(Exec, WindingJointStartsOnTheNearestTurn)
{
    Rig r('B', 0.0);
    const int32_t start0 = r.plant[0];
    r.plant[0] = vsa_pos_add(r.plant[0], 3 * VSA_POS_PER_TURN + C(0.2));  // three turns further on
    r.step(VSA_REQ_START);
    ASSERT_EQ(r.out.mode, VSA_MODE_RAMP);
    EXPECT_EQ(r.ex.ramp_dist[0], -C(0.2)) << "ramps 0.2 rad back, not three turns";
    int n = r.run_until(VSA_MODE_RUN, 100000);
    EXPECT_GT(n, 0);
    EXPECT_LE(n, int(r.ex.ramp_len) + 1);
    EXPECT_EQ(r.prev.pos[0], vsa_pos_add(start0, 3 * VSA_POS_PER_TURN)) << "ends on the table three turns on";
}

TEST(Exec, RefusesAPeriodTooShortForTheActuators)
{
    Rig r('A');
    uint64_t pmin = vsa_exec_min_period_ns(&r.table, r.cfg.vmax, r.cfg.tick_ns);
    int ch;
    EXPECT_EQ(vsa_exec_check_period(&r.table, r.cfg.vmax, r.cfg.tick_ns, pmin, &ch), VSA_EXEC_OK);
    EXPECT_EQ(vsa_exec_check_period(&r.table, r.cfg.vmax, r.cfg.tick_ns, pmin - 1000, &ch),
              VSA_EXEC_ERR_PERIOD_TOO_SHORT);
    EXPECT_GE(ch, 0);
    r.step(VSA_REQ_START, pmin / 2);
    EXPECT_EQ(r.out.rejected, VSA_REQ_START);
    EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_PERIOD_TOO_SHORT);
    EXPECT_EQ(r.out.mode, VSA_MODE_IDLE);
    EXPECT_EQ(r.out.enable, 0);
    r.step(VSA_REQ_START, 1000);  // less than 4 ticks
    EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_PERIOD_RANGE);
    EXPECT_EQ(r.ex.diag.requests_rejected, 2u);
}

static int32_t period_change_max_dvel(uint32_t slew_ticks, int32_t *steady)
{
    Rig r('A', 0.0);
    r.cfg.slew_ticks = slew_ticks;
    r.init();
    r.start_and_run(3000);
    r.max_dvel = 0;
    int64_t maxdp = 0;
    int32_t prevp = r.out.pos[1];
    r.step(VSA_REQ_PERIOD, 1000000000ull);
    EXPECT_EQ(r.out.accepted, VSA_REQ_PERIOD);
    for (int i = 0; i < 3000; i++) {
        r.step();
        maxdp = std::max<int64_t>(maxdp, std::llabs(vsa_pos_diff(r.out.pos[1], prevp)));
        prevp = r.out.pos[1];
    }
    int32_t during = r.max_dvel;
    r.max_dvel = 0;
    for (int i = 0; i < 1000; i++) r.step();  // one full cycle at the new period
    *steady = r.max_dvel;
    EXPECT_NEAR(r.out.rate, 1.0, 1e-6);
    // position never jumps: at most the path's speed at the new period, plus a count of rounding
    EXPECT_LE(maxdp, r.table.ch[1].max_abs_slope * VSA_COUNTS_PER_RAD * 1e-3 * 1.001 + 1);
    EXPECT_EQ(r.ex.diag.period_changes, 1u);
    // too short while running: refused, the old period keeps running
    r.step(VSA_REQ_PERIOD, 10000000ull);
    EXPECT_EQ(r.out.rejected, VSA_REQ_PERIOD);
    EXPECT_EQ(r.out.mode, VSA_MODE_RUN);
    return during;
}

TEST(Exec, PeriodChangeMidRunHasNoJump)
{
    int32_t steady, steady0;
    int32_t slewed = period_change_max_dvel(1000, &steady);
    // the change adds little to the path's own acceleration at the faster period
    EXPECT_LT(slewed, 1.5 * steady) << "steady " << steady;
    // negative control: without a slew the speed does jump
    int32_t stepped = period_change_max_dvel(0, &steady0);
    EXPECT_GT(stepped, 5 * steady0);
}

TEST(Exec, ControlledStopAtTheCycleBoundary)
{
    Rig r('A', 0.0);
    r.start_and_run(1700);
    r.max_dvel = 0;
    uint64_t landing = vsa_exec_stop_boundary(&r.ex);
    EXPECT_EQ(landing, r.out.cycles + 1);
    r.step(VSA_REQ_STOP);
    EXPECT_EQ(r.out.mode, VSA_MODE_STOPPING);
    EXPECT_EQ(r.out.stop, VSA_STOP_NORMAL);
    int n = r.run_until(VSA_MODE_STOPPED, 20000);
    ASSERT_GT(n, 0);
    EXPECT_EQ(r.out.cycles, landing) << "stops on the predicted boundary";
    EXPECT_EQ(r.ex.phase.q, 0u) << "exactly at u = 0";
    double p0[6];
    vsa_ref_eval(&r.table, 0.0, p0, nullptr);
    for (int c = 0; c < 6; c++) EXPECT_EQ(r.out.pos[c], C(p0[c]));
    EXPECT_LT(r.max_dvel, C(0.05));
    for (int c = 0; c < 6; c++) EXPECT_EQ(r.out.vel[c], 0);
    EXPECT_EQ(r.out.enable, 1);
    // start again from the stop: short ramp, runs
    r.step(VSA_REQ_START);
    EXPECT_EQ(r.out.accepted, VSA_REQ_START);
    EXPECT_GE(r.run_until(VSA_MODE_RUN, 1000), 0);
}

TEST(Exec, StopRequestedLateInTheCycleLandsOnTheFollowingBoundary)
{
    Rig r('A', 0.0);
    r.start_and_run();
    // run to 0.9 of a cycle: 0.1 cycle left < stopping distance (slew 1 s at 0.5 cycle/s = 0.25 cycle)
    const uint64_t q09 = uint64_t(0.9 * 18446744073709551616.0);
    while (!(r.out.cycles == 2 && r.out.phase_q > q09)) r.step();
    uint64_t landing = vsa_exec_stop_boundary(&r.ex);
    EXPECT_EQ(landing, 4u);
    r.step(VSA_REQ_STOP);
    ASSERT_GE(r.run_until(VSA_MODE_STOPPED, 20000), 0);
    EXPECT_EQ(r.out.cycles, landing);
    EXPECT_EQ(r.ex.phase.q, 0u);
}

TEST(Exec, ControlledStopNow)
{
    Rig r('A', 0.0);
    r.start_and_run(2500);
    r.max_dvel = 0;
    r.step(VSA_REQ_STOP_NOW);
    int n = r.run_until(VSA_MODE_STOPPED, 5000);
    EXPECT_GE(n, 0);
    EXPECT_LE(n, (int)r.cfg.slew_ticks + 2);
    EXPECT_LT(r.max_dvel, C(0.05));
    r.step(VSA_REQ_STOP);
    EXPECT_EQ(r.out.mode, VSA_MODE_IDLE);
    EXPECT_EQ(r.out.enable, 0);
}

TEST(Exec, SilentJointQuickStopsWithinTheWatchdogTime)
{
    Rig r('A', 0.0);
    r.start_and_run(1500);
    r.silent = 2;  // joint 2 stops answering
    int n = r.run_until(VSA_MODE_QUICK_STOP, 1000);
    EXPECT_EQ(n, int(r.cfg.watchdog_periods * r.cfg.cmd_period_ticks) + 1);
    EXPECT_TRUE(r.out.faults & VSA_FAULT_WATCHDOG);
    EXPECT_EQ(r.ex.diag.watchdog_trips, 1u);
    ASSERT_GE(r.run_until(VSA_MODE_HOLD, 1000), 0);
    int32_t held[6];
    std::memcpy(held, r.out.pos, sizeof held);
    for (int i = 0; i < 100; i++) r.step();
    for (int c = 0; c < 6; c++) {
        EXPECT_EQ(r.out.pos[c], held[c]);
        EXPECT_EQ(r.out.vel[c], 0);
    }
    // resume refused while the fault is latched; a reset while the joint is silent keeps it
    r.step(VSA_REQ_RESUME);
    EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_FAULT_ACTIVE);
    r.step(VSA_REQ_FAULT_RESET);
    EXPECT_TRUE(r.out.faults & VSA_FAULT_WATCHDOG);
    r.silent = 0;
    r.step();
    r.step(VSA_REQ_FAULT_RESET | VSA_REQ_RESUME);
    EXPECT_EQ(r.out.accepted, VSA_REQ_FAULT_RESET | VSA_REQ_RESUME);
    EXPECT_EQ(r.out.faults, 0u);
    EXPECT_GE(r.run_until(VSA_MODE_RUN, 10000), 0);
    EXPECT_EQ(r.ex.diag.quick_stops, 1u);
}

TEST(Exec, JointFaultFlagQuickStopsAtOnce)
{
    Rig r('A', 0.0);
    r.start_and_run(300);
    r.faulty = 4;
    r.step();
    EXPECT_EQ(r.out.mode, VSA_MODE_QUICK_STOP);
    EXPECT_EQ(r.out.stop, VSA_STOP_QUICK);
    EXPECT_EQ(r.out.faults, VSA_FAULT_JOINT);
    char names[64];
    EXPECT_STREQ(vsa_fault_names(r.out.faults, names, sizeof names), "JOINT");
    r.faulty = 0;
    ASSERT_GE(r.run_until(VSA_MODE_HOLD, 10000), 0);
    r.step(VSA_REQ_FAULT_RESET | VSA_REQ_RESUME);
    EXPECT_GE(r.run_until(VSA_MODE_RUN, 10000), 0);
}

TEST(Exec, MeasurementOutsideTheLimitsQuickStopsAtOnce)
{
    // A sensor that reports the impossible (an encoder jump, a wrong zero): the
    // command is fine, the measurement lies beyond the table's limits.
    Rig r('A', 0.0);
    r.start_and_run(300);
    ASSERT_EQ(r.out.mode, VSA_MODE_RUN);
    const int32_t vmax4 = r.ex.ch[4].pos_max;
    // the drives hold still, so the test's pushes stay in place; the following
    // monitor (which would see the push too) is off to isolate the range check
    r.stuck = true;
    for (int32_t &w : r.ex.follow_window) w = -1;
    r.plant[4] = vmax4 + r.cfg.meas_margin / 2;  // within the margin: tolerated
    r.step();
    r.step();
    EXPECT_EQ(r.out.mode, VSA_MODE_RUN);
    EXPECT_EQ(r.out.faults & VSA_FAULT_MEAS_RANGE, 0u);
    r.plant[4] = vmax4 + r.cfg.meas_margin * 3 / 2;
    r.step();
    EXPECT_EQ(r.out.mode, VSA_MODE_QUICK_STOP);
    EXPECT_TRUE(r.out.faults & VSA_FAULT_MEAS_RANGE);
    EXPECT_EQ(r.out.fault_channel, 4);
    EXPECT_EQ(r.ex.diag.meas_range_trips, 1u);
    ASSERT_GE(r.run_until(VSA_MODE_HOLD, 10000), 0);
    // no resume while the measurement is still impossible: the reset keeps the fault
    r.plant[4] = vmax4 + C(1.0);
    r.step(VSA_REQ_FAULT_RESET | VSA_REQ_RESUME);
    EXPECT_EQ(r.out.mode, VSA_MODE_HOLD);
    EXPECT_TRUE(r.out.faults & VSA_FAULT_MEAS_RANGE);
    EXPECT_EQ(r.out.rejected, VSA_REQ_RESUME);
    EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_FAULT_ACTIVE);
}

TEST(Exec, WindingChannelMeasurementIsNotRangeChecked)
{
    // A winding channel's limits bound phi(u) within a cycle, not the angle: a
    // crank measured many turns on is not out of range.
    Rig r('B', 0.0);
    int wc = -1;
    for (int c = 0; c < 6; c++)
        if (r.table.ch[c].winding != 0) wc = c;
    ASSERT_GE(wc, 0);
    r.start_and_run();
    for (int i = 0; i < 4500; i++) r.step();  // two cycles and more: the crank turned twice
    EXPECT_EQ(r.out.mode, VSA_MODE_RUN);
    EXPECT_EQ(r.out.faults, 0u);
    EXPECT_GT(std::abs(r.plant[wc]), r.ex.ch[wc].pos_max + C(1.0));
}

TEST(Exec, OperatorHoldAndStartFromArbitraryPosition)
{
    Rig r('A', 0.2);
    for (int c = 0; c < 3; c++) r.plant[c] += C(1.0);  // primary joints more than a radian off
    r.step(VSA_REQ_HOLD);
    EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_STATE);  // nothing to hold in IDLE
    r.step(VSA_REQ_START);
    EXPECT_EQ(r.out.accepted, VSA_REQ_START) << vsa_exec_strerror(r.out.reject_reason);
    for (int i = 0; i < 50; i++) r.step();
    ASSERT_EQ(r.out.mode, VSA_MODE_RAMP);
    r.step(VSA_REQ_HOLD);
    EXPECT_EQ(r.out.mode, VSA_MODE_QUICK_STOP);
    ASSERT_GE(r.run_until(VSA_MODE_HOLD, 10000), 0);
    EXPECT_EQ(r.out.faults, 0u) << "an operator hold is no fault";
    EXPECT_EQ(r.out.stop, VSA_STOP_QUICK);
    r.step(VSA_REQ_RESUME);
    EXPECT_EQ(r.out.accepted, VSA_REQ_RESUME);
    EXPECT_EQ(r.out.mode, VSA_MODE_RAMP);
    EXPECT_GE(r.run_until(VSA_MODE_RUN, 100000), 0);
}

TEST(Exec, RefusesToStartOutsideTheLimits)
{
    Rig r('A', 0.0);
    r.plant[4] = C(3.0);  // VSA actuator far beyond its 1.67 rad limit
    r.step(VSA_REQ_START);
    EXPECT_EQ(r.out.mode, VSA_MODE_IDLE);
    EXPECT_EQ(r.out.rejected, VSA_REQ_START);
    EXPECT_EQ(r.out.accepted, 0u);
    EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_OUT_OF_LIMITS);
    EXPECT_EQ(r.out.fault_channel, 4);
}

TEST(Exec, WaitsForFeedbackFromEveryJoint)
{
    Rig r('A', 0.0);
    r.silent = 1;
    r.step(VSA_REQ_START);
    for (int i = 0; i < 200; i++) r.step();
    EXPECT_EQ(r.out.mode, VSA_MODE_WAIT_FEEDBACK);
    EXPECT_EQ(r.out.enable, 0);
    EXPECT_EQ(r.out.missing_mask, 1);
    r.silent = 0;
    r.step();
    EXPECT_EQ(r.out.mode, VSA_MODE_RAMP);
    EXPECT_EQ(r.out.missing_mask, 0);
}

TEST(Exec, HotSwapAtTheBoundaryOnlyWhenContinuous)
{
    Rig r('A', 0.0);
    // same path at another tolerance: continuous at u = 0 within 1e-4
    std::vector<uint8_t> b2 = build_table('A', 2e-5);
    vsa_table t2;
    ASSERT_EQ(vsa_table_open(&t2, b2.data(), b2.size(), nullptr), VSA_TABLE_OK);
    std::vector<uint8_t> b3 = build_table('B');
    vsa_table t3;
    ASSERT_EQ(vsa_table_open(&t3, b3.data(), b3.size(), nullptr), VSA_TABLE_OK);
    r.start_and_run(1200);
    r.step(VSA_REQ_SWAP_TABLE, 0, &t3);
    EXPECT_EQ(r.out.rejected, VSA_REQ_SWAP_TABLE);
    EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_TABLE_INCOMPATIBLE);
    r.step(VSA_REQ_SWAP_TABLE, 0, nullptr);
    EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_NO_TABLE);
    r.step(VSA_REQ_SWAP_TABLE, 0, &t2);
    EXPECT_EQ(r.out.accepted, VSA_REQ_SWAP_TABLE);
    EXPECT_EQ(r.ex.table, &r.table);  // not yet: waits for the boundary
    int swapped_at_wrap = -1;
    for (int i = 0; i < 4000 && swapped_at_wrap < 0; i++) {
        r.step();
        if (r.out.table_swapped) swapped_at_wrap = r.out.cycle_wrapped;
    }
    EXPECT_EQ(swapped_at_wrap, 1);
    EXPECT_EQ(r.ex.table, &t2);
    EXPECT_EQ(r.ex.diag.table_swaps, 1u);
    EXPECT_LT(r.max_dvel, C(0.05));
    EXPECT_EQ(r.out.faults, 0u);
}

TEST(Exec, CountersOnlyGoUpAndConfigIsChecked)
{
    Rig r('A', 0.0);
    vsa_exec_diag d0 = r.ex.diag;
    r.start_and_run();
    r.faulty = 1;
    r.step();
    r.faulty = 0;
    r.run_until(VSA_MODE_HOLD, 10000);
    r.step(VSA_REQ_FAULT_RESET | VSA_REQ_RESUME);
    vsa_exec_diag d1 = r.ex.diag;
    EXPECT_GT(d1.ticks, d0.ticks);
    EXPECT_GE(d1.requests_accepted, 3u);
    EXPECT_EQ(d1.joint_fault_trips, 1u);
    EXPECT_EQ(d1.fault_resets, 1u);
    EXPECT_EQ(d1.starts, 1u);
    vsa_exec_config bad = r.cfg;
    vsa_exec ex2;
    bad.vmax[2] = 0;
    EXPECT_EQ(vsa_exec_init(&ex2, &bad, &r.table), VSA_EXEC_ERR_CONFIG);
    bad = r.cfg;
    bad.amax[5] = -1;
    EXPECT_EQ(vsa_exec_init(&ex2, &bad, &r.table), VSA_EXEC_ERR_CONFIG);
    bad = r.cfg;
    bad.tick_ns = 0;
    EXPECT_EQ(vsa_exec_init(&ex2, &bad, &r.table), VSA_EXEC_ERR_CONFIG);
    bad = r.cfg;
    bad.cmd_period_ticks = 0;
    EXPECT_EQ(vsa_exec_init(&ex2, &bad, &r.table), VSA_EXEC_ERR_CONFIG);
    bad = r.cfg;
    bad.watchdog_periods = 0;
    EXPECT_EQ(vsa_exec_init(&ex2, &bad, &r.table), VSA_EXEC_ERR_CONFIG);
    bad = r.cfg;
    bad.meas_margin = -1;
    EXPECT_EQ(vsa_exec_init(&ex2, &bad, &r.table), VSA_EXEC_ERR_CONFIG);
    bad = r.cfg;
    bad.ramp_speed_fraction = NAN;
    EXPECT_EQ(vsa_exec_init(&ex2, &bad, &r.table), VSA_EXEC_ERR_CONFIG);
    bad = r.cfg;
    bad.ramp_min_ticks = 3;
    EXPECT_EQ(vsa_exec_init(&ex2, &bad, &r.table), VSA_EXEC_ERR_CONFIG);
    EXPECT_EQ(vsa_exec_init(&ex2, &r.cfg, nullptr), VSA_EXEC_ERR_NULL);
    EXPECT_STREQ(vsa_mode_name(VSA_MODE_RUN), "RUN");
    EXPECT_STREQ(vsa_mode_name(VSA_MODE_QUICK_STOP), "QUICK_STOP");
    EXPECT_STREQ(vsa_mode_name(99), "?");
    EXPECT_STREQ(vsa_stop_name(VSA_STOP_FREEZE), "FREEZE");
    EXPECT_STREQ(vsa_exec_strerror(VSA_EXEC_ERR_START_TIMEOUT),
                 "no feedback from every joint within the start timeout");
}

TEST(Exec, RunsAtTheShortestAllowedPeriodWithoutSpeedFaults)
{
    // max|dphi/du| in the table is exact, so running at exactly the shortest
    // period the speed limits allow never trips the speed check, and a period
    // 0.5 % shorter is refused.
    for (char which : {'A', 'B'}) {
        Rig r(which, 0.0);
        for (int32_t &v : r.cfg.vmax) v = C(6.0);
        r.init();
        uint64_t pmin = vsa_exec_min_period_ns(&r.table, r.cfg.vmax, r.cfg.tick_ns);
        r.step(VSA_REQ_START, pmin * 995 / 1000);
        EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_PERIOD_TOO_SHORT);
        r.step(VSA_REQ_START, pmin);
        EXPECT_EQ(r.out.accepted, VSA_REQ_START);
        r.run_until(VSA_MODE_RUN, 100000);
        double peak = 0;
        for (int i = 0; i < 3 * int(pmin / 1000000) + 2000; i++) {
            r.step();
            ASSERT_EQ(r.out.faults, 0u) << "tick " << i;
            for (int c = 0; c < 6; c++) peak = std::max(peak, std::abs(r.out.vel[c]) / double(r.cfg.vmax[c]));
        }
        EXPECT_GT(peak, 0.99) << "some channel reaches its speed limit";
        EXPECT_LE(peak, 1.0);
    }
}
