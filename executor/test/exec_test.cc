// exec_test.cc -- the executor state machine against a simulated plant: start-up
// ramp, cycles, winding, period change, stops, hold on faults, resume, hot swap,
// refusals, counters. Spec: SYSTEM.md "Executor".
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "test_paths.h"
#include "vsa_exec.h"

using namespace vsatest;

namespace {

struct Rig {
    std::vector<uint8_t> buf;
    vsa_table table;
    vsa_exec_config cfg;
    vsa_exec ex;
    vsa_exec_input in;
    vsa_exec_output out, prev;
    double plant[6];
    bool lag = false;  // first-order lag plant instead of perfect tracking
    uint8_t silent = 0, faulty = 0;
    double max_dvel = 0;  // largest per-tick change of commanded speed (outside HOLD)

    explicit Rig(char which, double start_offset = 0.3)
    {
        buf = build_table(which);
        EXPECT_FALSE(buf.empty());
        EXPECT_EQ(vsa_table_open(&table, buf.data(), buf.size(), nullptr), VSA_TABLE_OK);
        vsa_exec_config_default(&cfg);
        for (double &v : cfg.vmax) v = 20.0;
        cfg.period_ns = 2000000000ull;
        init();
        double p[6];
        vsa_table_eval(&table, 0.0, p, nullptr);
        for (int c = 0; c < 6; c++) plant[c] = p[c] + start_offset * (c % 2 ? 1 : -1);
    }
    void init()
    {
        ASSERT_EQ(vsa_exec_init(&ex, &cfg, &table), VSA_EXEC_OK);
        std::memset(&in, 0, sizeof in);
        std::memset(&out, 0, sizeof out);
    }
    void step(uint32_t req = 0, uint64_t period = 0, const vsa_table *t = nullptr)
    {
        for (int c = 0; c < 6; c++) in.meas[c] = plant[c];
        in.fresh_mask = uint8_t(7 & ~silent);
        in.fault_mask = faulty;
        in.requests = req;
        in.period_ns = period;
        in.table = t;
        prev = out;
        vsa_exec_step(&ex, &in, &out);
        if (out.mode != VSA_MODE_HOLD && prev.mode != VSA_MODE_HOLD && prev.enable)
            for (int c = 0; c < 6; c++) max_dvel = std::max(max_dvel, std::fabs(out.vel[c] - prev.vel[c]));
        if (out.enable)
            for (int c = 0; c < 6; c++) plant[c] = lag ? plant[c] + 0.2 * (out.pos[c] - plant[c]) : out.pos[c];
    }
    int run_until(uint8_t mode, int max_ticks)
    {
        for (int i = 0; i < max_ticks; i++) {
            if (out.mode == mode) return i;
            step();
        }
        return -1;
    }
};

}  // namespace

TEST(Exec, NominalStartRampRunFollowsTheTable)
{
    Rig r('A');
    r.step(VSA_REQ_START);
    EXPECT_EQ(r.out.accepted, VSA_REQ_START);
    EXPECT_EQ(r.out.mode, VSA_MODE_RAMP);  // all joints already fresh
    // ramp: continuous from the measured position, speed-limited
    double vr = r.cfg.vmax[0] * r.cfg.ramp_speed_fraction;
    double last[6];
    std::memcpy(last, r.plant, sizeof last);
    int ramp_ticks = 0;
    while (r.out.mode == VSA_MODE_RAMP) {
        r.step();
        for (int c = 0; c < 6; c++) {
            ASSERT_LE(std::fabs(r.out.vel[c]), vr * (1 + 1e-9));
            ASSERT_LE(std::fabs(r.out.pos[c] - last[c]), vr * 1e-3 * (1 + 1e-9) + 1e-12);
            last[c] = r.out.pos[c];
        }
        ASSERT_LT(++ramp_ticks, 100000);
    }
    ASSERT_EQ(r.out.mode, VSA_MODE_RUN);
    r.max_dvel = 0;  // the ramp itself accelerates hard; measure from here
    // Three cycles; after the start slew the command is exactly the table.
    int wraps = 0;
    double worst = 0;
    for (int i = 0; i < 6500; i++) {
        r.step();
        wraps += r.out.cycle_wrapped;
        ASSERT_EQ(r.out.mode, VSA_MODE_RUN);
        ASSERT_EQ(r.out.faults, 0u);
        if (i > (int)r.cfg.slew_ticks) {
            double p[6], d[6];
            vsa_table_eval_q64(&r.table, r.ex.phase.q, p, d);
            for (int c = 0; c < 6; c++) {
                worst = std::max(worst, std::fabs(r.out.pos[c] - p[c]));
                EXPECT_NEAR(r.out.vel[c], d[c] * 0.5, 1e-9);  // period 2 s: du/dt = 0.5
            }
        }
    }
    EXPECT_EQ(worst, 0.0);
    EXPECT_EQ(wraps, 3);
    EXPECT_EQ(r.ex.diag.cycles, 3u);
    // Natural acceleration of this path at a 2 s period is ~0.04 rad/s per tick;
    // a jump in speed would be of the order of the speed itself (~3 rad/s).
    EXPECT_LT(r.max_dvel, 0.1) << "commanded speed must not jump";
}

TEST(Exec, WindingJointStaysContinuousAcrossCycles)
{
    Rig r('B', 0.0);
    r.step(VSA_REQ_START);
    r.run_until(VSA_MODE_RUN, 100000);
    double prev0 = r.out.pos[0], prev2 = r.out.pos[2], start0 = prev0;
    for (int i = 0; i < 2000 * 5; i++) {
        r.step();
        ASSERT_LT(std::fabs(r.out.pos[0] - prev0), 0.05) << "tick " << i;
        ASSERT_LT(std::fabs(r.out.pos[2] - prev2), 0.05);
        prev0 = r.out.pos[0];
        prev2 = r.out.pos[2];
    }
    // joint 1 turned forward about 5 times (plus the start slew's lag), joint 3 backward
    EXPECT_NEAR((r.out.pos[0] - start0) / kTwoPi, double(r.out.cycles) + r.out.phase, 0.15);
    EXPECT_GE(r.out.cycles, 4u);
    EXPECT_EQ(r.out.faults, 0u);
}

TEST(Exec, WindingJointStartsOnTheNearestTurn)
{
    Rig r('B', 0.0);
    r.plant[0] += 3 * kTwoPi + 0.2;  // the joint sits three turns further on
    r.step(VSA_REQ_START);
    ASSERT_EQ(r.out.mode, VSA_MODE_RAMP);
    int n = r.run_until(VSA_MODE_RUN, 100000);
    EXPECT_LT(n, 200) << "ramped 0.2 rad, not three turns";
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

static double period_change_max_dvel(uint32_t slew_ticks, double *steady)
{
    Rig r('A', 0.0);
    r.cfg.slew_ticks = slew_ticks;
    r.init();
    r.step(VSA_REQ_START);
    r.run_until(VSA_MODE_RUN, 100000);
    for (int i = 0; i < 3000; i++) r.step();
    r.max_dvel = 0;
    double maxdp = 0, prevp = r.out.pos[1];
    r.step(VSA_REQ_PERIOD, 1000000000ull);
    EXPECT_EQ(r.out.accepted, VSA_REQ_PERIOD);
    for (int i = 0; i < 3000; i++) {
        r.step();
        maxdp = std::max(maxdp, std::fabs(r.out.pos[1] - prevp));
        prevp = r.out.pos[1];
    }
    double during = r.max_dvel;
    r.max_dvel = 0;
    for (int i = 0; i < 1000; i++) r.step();  // one full cycle at the new period
    *steady = r.max_dvel;
    EXPECT_NEAR(r.out.rate, 1.0, 1e-9);
    EXPECT_LE(maxdp, r.table.ch[1].max_abs_slope * 1e-3 * 1.001);  // position never jumps
    EXPECT_EQ(r.ex.diag.period_changes, 1u);
    // too short while running: refused, the old period keeps running
    r.step(VSA_REQ_PERIOD, 10000000ull);
    EXPECT_EQ(r.out.rejected, VSA_REQ_PERIOD);
    EXPECT_EQ(r.out.mode, VSA_MODE_RUN);
    return during;
}

TEST(Exec, PeriodChangeMidRunHasNoJump)
{
    double steady, steady0;
    double slewed = period_change_max_dvel(1000, &steady);
    // the change adds little to the path's own acceleration at the faster period
    EXPECT_LT(slewed, 1.5 * steady) << "steady " << steady;
    // negative control: without a slew the speed does jump
    double stepped = period_change_max_dvel(0, &steady0);
    EXPECT_GT(stepped, 5 * steady0);
}

TEST(Exec, ControlledStopAtTheCycleBoundary)
{
    Rig r('A', 0.0);
    r.step(VSA_REQ_START);
    r.run_until(VSA_MODE_RUN, 100000);
    for (int i = 0; i < 1700; i++) r.step();
    r.max_dvel = 0;
    uint64_t landing = vsa_exec_stop_boundary(&r.ex);
    EXPECT_EQ(landing, r.out.cycles + 1);
    r.step(VSA_REQ_STOP);
    EXPECT_EQ(r.out.mode, VSA_MODE_STOPPING);
    int n = r.run_until(VSA_MODE_STOPPED, 20000);
    ASSERT_GT(n, 0);
    EXPECT_EQ(r.out.cycles, landing) << "stops on the predicted boundary";
    EXPECT_EQ(r.ex.phase.q, 0u) << "exactly at u = 0";
    double p0[6];
    vsa_table_eval(&r.table, 0.0, p0, nullptr);
    for (int c = 0; c < 6; c++) EXPECT_NEAR(r.out.pos[c], p0[c], 1e-12);
    EXPECT_LT(r.max_dvel, 0.05);
    for (int c = 0; c < 6; c++) EXPECT_EQ(r.out.vel[c], 0.0);
    EXPECT_EQ(r.out.enable, 1);
    // start again from the stop: short ramp, runs
    r.step(VSA_REQ_START);
    EXPECT_EQ(r.out.accepted, VSA_REQ_START);
    EXPECT_GE(r.run_until(VSA_MODE_RUN, 1000), 0);
}

TEST(Exec, StopRequestedLateInTheCycleLandsOnTheFollowingBoundary)
{
    Rig r('A', 0.0);
    r.step(VSA_REQ_START);
    r.run_until(VSA_MODE_RUN, 100000);
    // run to 0.9 of a cycle: 0.1 cycle left < stopping distance (slew 1 s at 0.5 cycle/s = 0.25 cycle)
    while (!(r.out.cycles == 2 && r.out.phase > 0.9)) r.step();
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
    r.step(VSA_REQ_START);
    r.run_until(VSA_MODE_RUN, 100000);
    for (int i = 0; i < 2500; i++) r.step();
    r.max_dvel = 0;
    r.step(VSA_REQ_STOP_NOW);
    int n = r.run_until(VSA_MODE_STOPPED, 5000);
    EXPECT_GE(n, 0);
    EXPECT_LE(n, (int)r.cfg.slew_ticks + 2);
    EXPECT_LT(r.max_dvel, 0.05);
    r.step(VSA_REQ_STOP);
    EXPECT_EQ(r.out.mode, VSA_MODE_IDLE);
    EXPECT_EQ(r.out.enable, 0);
}

TEST(Exec, SilentJointLeadsToHoldWithinTheWatchdogTime)
{
    Rig r('A', 0.0);
    r.step(VSA_REQ_START);
    r.run_until(VSA_MODE_RUN, 100000);
    for (int i = 0; i < 1500; i++) r.step();
    r.silent = 2;  // joint 2 stops answering
    int n = r.run_until(VSA_MODE_HOLD, 1000);
    EXPECT_EQ(n, (int)r.cfg.watchdog_ticks + 1);
    EXPECT_TRUE(r.out.faults & VSA_FAULT_WATCHDOG);
    EXPECT_EQ(r.ex.diag.watchdog_trips, 1u);
    double held[6];
    std::memcpy(held, r.out.pos, sizeof held);
    for (int i = 0; i < 100; i++) r.step();
    for (int c = 0; c < 6; c++) {
        EXPECT_EQ(r.out.pos[c], held[c]);
        EXPECT_EQ(r.out.vel[c], 0.0);
    }
    // resume refused while the joint is silent, accepted when it is back
    r.step(VSA_REQ_RESUME);
    EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_FAULT_ACTIVE);
    r.silent = 0;
    r.step();
    r.step(VSA_REQ_RESUME);
    EXPECT_EQ(r.out.accepted, VSA_REQ_RESUME);
    EXPECT_EQ(r.out.faults, 0u);
    EXPECT_GE(r.run_until(VSA_MODE_RUN, 10000), 0);
    EXPECT_EQ(r.ex.diag.holds, 1u);
}

TEST(Exec, JointFaultFlagAndBadInputHoldAtOnce)
{
    Rig r('A', 0.0);
    r.step(VSA_REQ_START);
    r.run_until(VSA_MODE_RUN, 100000);
    r.faulty = 4;
    r.step();
    EXPECT_EQ(r.out.mode, VSA_MODE_HOLD);
    EXPECT_TRUE(r.out.faults & VSA_FAULT_JOINT);
    r.faulty = 0;
    r.step(VSA_REQ_RESUME);
    r.run_until(VSA_MODE_RUN, 10000);
    r.plant[4] = NAN;
    r.step();
    EXPECT_EQ(r.out.mode, VSA_MODE_HOLD);
    EXPECT_TRUE(r.out.faults & VSA_FAULT_BAD_INPUT);
    for (int c = 0; c < 6; c++) EXPECT_TRUE(std::isfinite(r.out.pos[c]));
    char names[64];
    EXPECT_STREQ(vsa_fault_names(r.out.faults, names, sizeof names), "BAD_INPUT");
}

TEST(Exec, MeasurementOutsideTheLimitsHoldsAtOnce)
{
    // A sensor that reports the impossible (an encoder jump, a wrong zero): the
    // command is fine, the measurement lies beyond the table's limits.
    Rig r('A', 0.0);
    r.step(VSA_REQ_START);
    r.run_until(VSA_MODE_RUN, 100000);
    for (int i = 0; i < 300; i++) r.step();
    ASSERT_EQ(r.out.mode, VSA_MODE_RUN);
    const vsa_channel_info &ci = r.table.ch[4];
    r.plant[4] = ci.pos_max + r.cfg.meas_margin * 0.5;  // within the margin: tolerated
    r.step();
    r.plant[4] = ci.pos_max + r.cfg.meas_margin * 0.5;
    r.step();
    EXPECT_EQ(r.out.mode, VSA_MODE_RUN);
    EXPECT_EQ(r.out.faults, 0u);
    r.plant[4] = ci.pos_max + r.cfg.meas_margin * 1.5;
    double held[6];
    std::memcpy(held, r.out.pos, sizeof held);
    r.step();
    EXPECT_EQ(r.out.mode, VSA_MODE_HOLD);
    EXPECT_EQ(r.out.faults, VSA_FAULT_MEAS_RANGE);
    EXPECT_EQ(r.out.fault_channel, 4);
    for (int c = 0; c < 6; c++) {
        EXPECT_EQ(r.out.pos[c], held[c]);  // the last command that passed the checks
        EXPECT_EQ(r.out.vel[c], 0.0);
    }
    EXPECT_EQ(r.ex.diag.meas_range_trips, 1u);
    char names[64];
    EXPECT_STREQ(vsa_fault_names(r.out.faults, names, sizeof names), "MEAS_RANGE");
    // no resume while the measurement is still impossible
    r.plant[4] = ci.pos_max + 1.0;
    r.step(VSA_REQ_RESUME);
    EXPECT_EQ(r.out.mode, VSA_MODE_HOLD);
    EXPECT_EQ(r.out.rejected, VSA_REQ_RESUME);
    EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_OUT_OF_LIMITS);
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
    r.step(VSA_REQ_START);
    r.run_until(VSA_MODE_RUN, 100000);
    for (int i = 0; i < 4500; i++) r.step();  // two cycles and more: the crank turned twice
    EXPECT_EQ(r.out.mode, VSA_MODE_RUN);
    EXPECT_EQ(r.out.faults, 0u);
    EXPECT_GT(std::fabs(r.plant[wc]), r.table.ch[wc].pos_max + 1.0);
}

TEST(Exec, TrackingErrorLeadsToHold)
{
    Rig r('A', 0.0);
    for (double &t : r.cfg.tracking_limit) t = 0.05;
    r.init();
    r.step(VSA_REQ_START);
    r.run_until(VSA_MODE_RUN, 100000);
    for (int i = 0; i < 500; i++) r.step();
    EXPECT_EQ(r.out.mode, VSA_MODE_RUN);
    r.plant[3] += 0.2;  // a stuck or pushed actuator
    r.lag = true;
    r.step();
    EXPECT_EQ(r.out.mode, VSA_MODE_HOLD);
    EXPECT_TRUE(r.out.faults & VSA_FAULT_TRACKING);
    EXPECT_EQ(r.out.fault_channel, 3);
}

TEST(Exec, OperatorHoldAndStartFromArbitraryPosition)
{
    Rig r('A', 0.2);
    for (int c = 0; c < 3; c++) r.plant[c] += 1.0;  // primary joints more than a radian off
    r.step(VSA_REQ_HOLD);
    EXPECT_EQ(r.out.reject_reason, VSA_EXEC_ERR_STATE);  // nothing to hold in IDLE
    r.step(VSA_REQ_START);
    EXPECT_EQ(r.out.accepted, VSA_REQ_START) << vsa_exec_strerror(r.out.reject_reason);
    for (int i = 0; i < 50; i++) r.step();
    ASSERT_EQ(r.out.mode, VSA_MODE_RAMP);
    r.step(VSA_REQ_HOLD);
    EXPECT_EQ(r.out.mode, VSA_MODE_HOLD);
    EXPECT_TRUE(r.out.faults & VSA_FAULT_HOLD_REQUEST);
    r.step(VSA_REQ_RESUME);
    EXPECT_EQ(r.out.mode, VSA_MODE_RAMP);
    EXPECT_GE(r.run_until(VSA_MODE_RUN, 100000), 0);
}

TEST(Exec, RefusesToStartOutsideTheLimits)
{
    Rig r('A', 0.0);
    r.plant[4] = 3.0;  // VSA actuator far beyond its 1.67 rad limit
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
    r.silent = 0;
    r.step();
    EXPECT_EQ(r.out.mode, VSA_MODE_RAMP);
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
    r.step(VSA_REQ_START);
    r.run_until(VSA_MODE_RUN, 100000);
    for (int i = 0; i < 1200; i++) r.step();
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
    EXPECT_LT(r.max_dvel, 0.05);
}

TEST(Exec, CountersOnlyGoUpAndConfigIsChecked)
{
    Rig r('A', 0.0);
    vsa_exec_diag d0 = r.ex.diag;
    r.step(VSA_REQ_START);
    r.run_until(VSA_MODE_RUN, 100000);
    r.faulty = 1;
    r.step();
    r.faulty = 0;
    r.step(VSA_REQ_RESUME);
    vsa_exec_diag d1 = r.ex.diag;
    EXPECT_GT(d1.ticks, d0.ticks);
    EXPECT_GE(d1.requests_accepted, 2u);
    EXPECT_EQ(d1.joint_fault_trips, 1u);
    EXPECT_EQ(d1.starts, 1u);
    vsa_exec_config bad = r.cfg;
    bad.vmax[2] = 0;
    vsa_exec ex2;
    EXPECT_EQ(vsa_exec_init(&ex2, &bad, &r.table), VSA_EXEC_ERR_CONFIG);
    bad = r.cfg;
    bad.tick_ns = 0;
    EXPECT_EQ(vsa_exec_init(&ex2, &bad, &r.table), VSA_EXEC_ERR_CONFIG);
    bad = r.cfg;
    bad.meas_margin = -0.01;
    EXPECT_EQ(vsa_exec_init(&ex2, &bad, &r.table), VSA_EXEC_ERR_CONFIG);
    bad.meas_margin = NAN;
    EXPECT_EQ(vsa_exec_init(&ex2, &bad, &r.table), VSA_EXEC_ERR_CONFIG);
    EXPECT_EQ(vsa_exec_init(&ex2, &r.cfg, nullptr), VSA_EXEC_ERR_NULL);
    EXPECT_STREQ(vsa_mode_name(VSA_MODE_RUN), "RUN");
    EXPECT_STREQ(vsa_mode_name(99), "?");
}

TEST(Exec, RunsAtTheShortestAllowedPeriodWithoutSpeedFaults)
{
    // max|dphi/du| in the table is exact, so running at exactly the shortest
    // period the speed limits allow never trips the speed check, and a period
    // 0.5 % shorter is refused.
    for (char which : {'A', 'B'}) {
        Rig r(which, 0.0);
        for (double &v : r.cfg.vmax) v = 6.0;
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
            for (int c = 0; c < 6; c++) peak = std::max(peak, std::fabs(r.out.vel[c]) / r.cfg.vmax[c]);
        }
        EXPECT_GT(peak, 0.99) << "some channel reaches its speed limit";
        EXPECT_LE(peak, 1.0);
    }
}
