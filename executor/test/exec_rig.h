// exec_rig.h -- the executor state machine against simulated CiA 402 drives in
// cyclic synchronous position mode, for the exec tests. Spec: SYSTEM.md
// "Executor"; executor/protocol/PROTOCOL.md (CSP timing).
//
// The rig calls vsa_exec_step() once per tick, sends the output as the targets
// on every cmd_period_ticks-th call (in.cmd_tick), and each drive follows the
// targets it received:
//   Plant::Csp    position = the target in force (the newest target sent),
//   Plant::Lag    first-order lag toward the target in force (pos += 0.2 err per tick),
//   Plant::Delay  position = the target sent `delay` commands before the newest
//                 (a drive whose feedback is `delay` commands old).
// Every joint reports every tick (fresh) with the sample age the plant implies,
// unless silenced; positions are counts (vsa_units.h).
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <deque>
#include <vector>

#include "test_paths.h"
#include "vsa_exec.h"
#include "vsa_interp.h"
#include "vsa_ref.h"
#include "vsa_units.h"

namespace vsatest {

inline int32_t C(double rad) { return vsa_pos_from_rad(rad); }
inline double R(int64_t counts) { return double(counts) * VSA_RAD_PER_COUNT; }

// Table of path 'A' or 'B' (test_paths.h), or of any samples and limits.
inline std::vector<uint8_t> build_custom(const Samples &s, const double lo[6], const double hi[6])
{
    vsa_writer_params p;
    vsa_writer_params_default(&p);
    for (int c = 0; c < 6; c++) p.pos_min[c] = lo[c], p.pos_max[c] = hi[c];
    uint8_t *buf = nullptr;
    size_t len = 0;
    vsa_writer_report rep;
    if (vsa_table_build(s.u.data(), s.phi.data(), s.n, &p, &buf, &len, &rep) != VSA_WRITER_OK) return {};
    std::vector<uint8_t> v(buf, buf + len);
    vsa_writer_free(buf);
    return v;
}

enum class Plant { Csp, Lag, Delay };

struct Rig {
    std::vector<uint8_t> buf;
    vsa_table table;
    vsa_exec_config cfg;
    vsa_exec ex;
    vsa_exec_input in;
    vsa_exec_output out, prev;
    int32_t plant[6];
    Plant kind = Plant::Csp;
    unsigned delay = 2;               // Plant::Delay: commands
    int age_override = -1;            // >= 0: the sample age the rig reports, whatever the plant
    std::deque<std::vector<int32_t>> sent;  // targets sent, newest first
    uint8_t silent = 0, faulty = 0, disabled = 0;
    bool stuck = false;               // the drives stand still whatever they are sent
    uint64_t calls = 0;
    uint32_t elapsed = 1;             // for the next call only
    int32_t max_dvel = 0;             // largest per-call change of commanded speed (enabled, outside HOLD)
    int64_t max_step = 0;             // largest per-call |command step| between enabled outputs

    explicit Rig(char which, double start_offset = 0.3) : Rig(build_table(which), start_offset) {}
    Rig(std::vector<uint8_t> b, double start_offset = 0.3) : buf(std::move(b))
    {
        EXPECT_FALSE(buf.empty());
        EXPECT_EQ(vsa_table_open(&table, buf.data(), buf.size(), nullptr), VSA_TABLE_OK);
        vsa_exec_config_default(&cfg);
        for (int32_t &v : cfg.vmax) v = C(20.0);
        for (int32_t &a : cfg.amax) a = C(100.0);
        cfg.period_ns = 2000000000ull;
        init();
        double p[6];
        vsa_ref_eval(&table, 0.0, p, nullptr);
        for (int c = 0; c < 6; c++) plant[c] = C(p[c] + start_offset * (c % 2 ? 1 : -1));
    }
    void init()
    {
        ASSERT_EQ(vsa_exec_init(&ex, &cfg, &table), VSA_EXEC_OK);
        std::memset(&in, 0, sizeof in);
        std::memset(&out, 0, sizeof out);
        sent.clear();
    }
    uint8_t age() const
    {
        if (kind != Plant::Delay) return 0;
        return uint8_t(std::min<size_t>(delay, sent.empty() ? 0 : sent.size() - 1));
    }
    void step(uint32_t req = 0, uint64_t period = 0, const vsa_table *t = nullptr)
    {
        for (int c = 0; c < 6; c++) in.meas[c] = plant[c];
        in.fresh_mask = uint8_t(7 & ~silent);
        in.fault_mask = faulty;
        in.disabled_mask = disabled;
        in.requests = req;
        in.period_ns = period;
        in.table = t;
        in.elapsed_ticks = elapsed;
        in.cmd_tick = uint8_t(calls % cfg.cmd_period_ticks == 0);
        for (int j = 0; j < 3; j++) in.sample_age[j] = age_override >= 0 ? uint8_t(age_override) : age();
        prev = out;
        vsa_exec_step(&ex, &in, &out);
        calls++;
        elapsed = 1;
        if (out.enable && prev.enable) {
            for (int c = 0; c < 6; c++) max_step = std::max<int64_t>(max_step, std::llabs(vsa_pos_diff(out.pos[c], prev.pos[c])));
            if (out.mode != VSA_MODE_HOLD && prev.mode != VSA_MODE_HOLD)
                for (int c = 0; c < 6; c++) max_dvel = std::max(max_dvel, std::abs(out.vel[c] - prev.vel[c]));
        }
        if (!out.enable) {
            sent.clear();
            return;
        }
        if (in.cmd_tick) {
            sent.push_front(std::vector<int32_t>(out.pos, out.pos + 6));
            if (sent.size() > 16) sent.pop_back();
        }
        if (stuck || sent.empty()) return;
        const std::vector<int32_t> &target = (kind == Plant::Delay) ? sent[age()] : sent.front();
        for (int c = 0; c < 6; c++) {
            if (kind == Plant::Lag)
                plant[c] = vsa_pos_add(plant[c], int32_t(0.2 * vsa_pos_diff(target[c], plant[c])));
            else
                plant[c] = target[c];
        }
    }
    // START (at `period`, 0 = the configured one), ramp into RUN, run `ticks` more.
    void start_and_run(int ticks = 0, uint64_t period = 0)
    {
        step(VSA_REQ_START, period);
        ASSERT_GE(run_until(VSA_MODE_RUN, 100000), 0) << vsa_exec_strerror(out.reject_reason);
        for (int i = 0; i < ticks; i++) step();
    }
    int run_until(uint8_t mode, int max_ticks)
    {
        for (int i = 0; i < max_ticks; i++) {
            if (out.mode == mode) return i;
            step();
        }
        return -1;
    }
    // Table position (counts) of channel c at phase q, plus the channel's turns.
    int32_t path_at(uint64_t q, int c) const
    {
        int32_t p[6];
        vsa_interp_eval_at(ex.table, q, p, nullptr);
        return vsa_pos_add(p[c], ex.turn[c]);
    }
    double tick_s() const { return cfg.tick_ns * 1e-9; }
};

}  // namespace vsatest
