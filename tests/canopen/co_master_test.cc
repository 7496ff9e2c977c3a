// The CANopen master (executor/canopen/co_master) against the device side it
// will meet on the bus: the simulated CiA 402 drives of firmware_sim (drive.c on
// co_device), connected by an in-memory bus in simulated time. Start sequence
// (every object written and read back, in order, before anything is enabled),
// refusals named by node, object and abort code, CiA 402 sequencing, fault
// reset as its own step, heartbeat, NMT and EMCY faults, feedback numbering by
// the own SYNC echo, CSP targets. Built plain and with ASan+UBSan
// (tests/canopen/build.mk).
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>
#include <vector>

extern "C" {
#include "../../executor/canopen/co_master.h"
#include "../../executor/canopen/co_names.h"
#include "../../executor/core/vsa_units.h"
#include "../../firmware_sim/drive.h"
}

namespace {

std::string read_eds()
{
    FILE *f = fopen("executor/protocol/vsa_drive.eds", "rb");
    if (!f) return std::string();
    std::string s;
    char buf[4096];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, f)) > 0) s.append(buf, n);
    fclose(f);
    return s;
}

struct Sent {
    uint64_t t_us;
    int from;        // -1 master, else drive index
    co_frame f;
};

// One bus: the master and up to three drives (nodes 1..3); every frame reaches
// every other participant in the order it was sent, the master's own frames
// also come back to it first (the own echo), as on CAN with
// CAN_RAW_RECV_OWN_MSGS.
struct Bus {
    co_master m;
    co_master_config cfg;
    co_txq mq, dq;
    drive d[3];
    bool present[3] = {true, true, true};
    uint64_t t_us = 0;
    std::vector<Sent> log;
    std::vector<co_mrx> rx;                                        // what the master made of each frame
    std::function<bool(int, const co_frame &)> drop;               // drop a frame of drive k
    std::function<void(int)> after_drive;                          // run after a drive handled a frame
    bool master_hb = true;                                         // false: the master's heartbeats are lost

    explicit Bus(bool start = true, std::function<void(co_master_config &)> tweak = nullptr)
    {
        static const std::string eds = read_eds();
        EXPECT_FALSE(eds.empty()) << "run from the repository root";
        co_master_config_default(&cfg);
        if (tweak) tweak(cfg);
        const char *e = co_master_init(&m, &cfg);
        EXPECT_EQ(e, nullptr) << e;
        co_txq_init(&mq);
        co_txq_init(&dq);
        for (int k = 0; k < 3; ++k) {
            char err[256];
            double init[2] = {0.1 * (k + 1), -0.2 * (k + 1)};
            EXPECT_EQ(drive_init(&d[k], (uint8_t)(k + 1), eds.data(), eds.size(), init, 10.0, 0.005, err, sizeof err), 0)
                << err;
        }
        if (start) co_master_start(&m, t_us, &mq);
    }

    double ts() const { return (double)t_us * 1e-6; }

    void from_drive(int k)
    {
        co_frame f;
        while (co_txq_pop(&dq, &f)) {
            if (drop && drop(k, f)) continue;
            if (co_classify(f.id, nullptr, nullptr) == CO_KIND_HB && d[k].hb_lost) continue;
            log.push_back({t_us, k, f});
            unsigned idx;
            rx.push_back(co_master_on_frame(&m, &f, 0, t_us, &mq, &idx));
            for (int j = 0; j < 3; ++j)
                if (j != k && present[j]) {
                    drive_on_frame(&d[j], &f, ts(), &dq);
                    from_drive(j);
                }
        }
    }

    // a frame of the master on the bus: its own echo first, then every drive
    void master_send(const co_frame &f)
    {
        if (!master_hb && co_classify(f.id, nullptr, nullptr) == CO_KIND_HB) return;
        log.push_back({t_us, -1, f});
        unsigned idx;
        (void)co_master_on_frame(&m, &f, 1, t_us, &mq, &idx);
        for (int k = 0; k < 3; ++k)
            if (present[k]) {
                drive_on_frame(&d[k], &f, ts(), &dq);
                if (after_drive) after_drive(k);
                from_drive(k);
            }
    }

    void flush_master()
    {
        co_frame f;
        while (co_txq_pop(&mq, &f)) master_send(f);
    }

    // advance simulated time by dt_us in 250 us steps (the simulator's step)
    void run(uint64_t dt_us, bool poll_master = true)
    {
        uint64_t end = t_us + dt_us;
        while (t_us < end) {
            uint64_t step = end - t_us < 250 ? end - t_us : 250;
            t_us += step;
            for (int k = 0; k < 3; ++k)
                if (present[k]) {
                    drive_step(&d[k], ts(), (double)step * 1e-6, &dq);
                    from_drive(k);
                }
            if (poll_master) co_master_poll(&m, t_us, &mq);
            flush_master();
        }
    }

    template <class F> bool run_until(F cond, uint64_t timeout_us)
    {
        uint64_t end = t_us + timeout_us;
        while (t_us < end) {
            if (cond()) return true;
            run(250);
        }
        return cond();
    }

    bool start_all(uint64_t timeout_us = 3000000)
    {
        return run_until([&] { return co_master_started(&m, nullptr) != 0; }, timeout_us) &&
               co_master_started(&m, nullptr) == 1;
    }

    // one command period: SYNC, the period's time, then the targets
    void period(const int32_t (*pos)[2] = nullptr, uint64_t period_us = 2000)
    {
        co_frame s;
        co_master_sync_frame(&s);
        master_send(s);
        co_master_sync_sent(&m, 0);
        run(period_us / 2);
        for (unsigned k = 0; k < m.cfg.n_nodes; ++k) {
            int32_t p[2], v[2] = {0, 0};
            for (int a = 0; a < 2; ++a) p[a] = pos ? pos[k][a] : m.node[k].pos[a];
            co_master_targets(&m, k, p, v, &mq);
        }
        flush_master();
        run(period_us - period_us / 2);
    }

    void want_all(co402_want w)
    {
        for (unsigned k = 0; k < m.cfg.n_nodes; ++k)
            for (unsigned a = 0; a < 2; ++a) co_master_want(&m, k, a, w);
    }

    bool all_in(co402_state s)
    {
        for (unsigned k = 0; k < m.cfg.n_nodes; ++k)
            for (unsigned a = 0; a < 2; ++a)
                if (m.node[k].state[a] != s) return false;
        return true;
    }

    // command periods until every axis is in state s (targets = the measured positions)
    bool periods_until(co402_state s, int max_periods)
    {
        for (int i = 0; i < max_periods; ++i) {
            if (all_in(s)) return true;
            period();
        }
        return all_in(s);
    }

    // the last frame drive k sent with this id (id 0: none)
    co_frame last_sent(int k, uint32_t id) const
    {
        co_frame f{};
        for (const Sent &s : log)
            if (s.from == k && s.f.id == id) f = s.f;
        return f;
    }

    int count(std::function<bool(const Sent &)> pred) const
    {
        int n = 0;
        for (const Sent &s : log) n += pred(s) ? 1 : 0;
        return n;
    }
};

bool is_sdo_req(const Sent &s, uint8_t node) { return s.from == -1 && s.f.id == CO_ID_SDO_RX(node); }

uint16_t cw_of(const co_frame &f, unsigned a) { return co_get_u16(&f.data[2 * a]); }

TEST(CoMaster, RefusesConfigurationsItCannotSend)
{
    co_master m;
    co_master_config c;
    co_master_config_default(&c);
    c.node_id[1] = 1;
    EXPECT_STREQ(co_master_init(&m, &c), "node ids must be distinct");
    co_master_config_default(&c);
    c.sync_us = 333;   // 333 us is no 1..255 x 10^-3..-6 s
    EXPECT_NE(co_master_init(&m, &c), nullptr);
    c.sync_us = 500;   // 5 x 10^-4 s
    EXPECT_EQ(co_master_init(&m, &c), nullptr);
    EXPECT_EQ(m.interp_value, 5);
    EXPECT_EQ(m.interp_index, -4);
    c.sync_us = 2000;
    EXPECT_EQ(co_master_init(&m, &c), nullptr);
    EXPECT_EQ(m.interp_value, 2);
    EXPECT_EQ(m.interp_index, -3);
    c.hb_timeout_ms = c.hb_ms;
    EXPECT_NE(co_master_init(&m, &c), nullptr);
    co_master_config_default(&c);
    c.node_id[0] = 127;   // the master's own id
    EXPECT_NE(co_master_init(&m, &c), nullptr);
}

TEST(CoMaster, StartWritesAndReadsBackEveryObjectInOrderBeforeEnabling)
{
    Bus b;
    ASSERT_TRUE(b.start_all());
    printf("start of 3 drives (%u configuration steps each) took %.1f ms of bus time\n", b.m.n_steps, b.t_us / 1000.0);
    for (int k = 0; k < 3; ++k) {
        uint8_t node = (uint8_t)(k + 1);
        EXPECT_EQ(b.m.node[k].phase, CO_MN_OPERATIONAL);
        EXPECT_EQ(b.d[k].dev.nmt, CO_NMT_OPERATIONAL);
        // the drive's dictionary holds the last value written to each entry
        for (unsigned i = 0; i < b.m.n_steps; ++i) {
            const co_mstep *s = co_master_step_at(&b.m, i);
            bool last = !s->check;
            for (unsigned j = i + 1; j < b.m.n_steps && last; ++j) {
                const co_mstep *t = co_master_step_at(&b.m, j);
                last = !(t->index == s->index && t->sub == s->sub && !t->check);
            }
            if (!last) continue;
            const co_od_entry *e = co_od_find(&b.d[k].od, s->index, s->sub);
            ASSERT_NE(e, nullptr) << std::hex << s->index;
            EXPECT_EQ(e->value, s->value + (s->add_node ? node : 0u)) << std::hex << s->index << ":" << (int)s->sub;
        }
        EXPECT_EQ(co_od_get(&b.d[k].od, 0x6060, 0), 8);
        EXPECT_EQ(co_od_get(&b.d[k].od, 0x6860, 0), 8);
        EXPECT_EQ(co_od_get(&b.d[k].od, 0x60C2, 2), -3);
        EXPECT_EQ(co_od_get(&b.d[k].od, 0x1016, 1), (127 << 16) | 300);
        EXPECT_EQ(co_od_get(&b.d[k].od, 0x1400, 5), 50);
        // on the bus: reset communication, the boot-up, then per step a write and its read (or a
        // read), in order, then start. (The drive's own power-on boot-up may come first and start a
        // configuration that the reset's boot-up starts again: counted from the last boot-up.)
        size_t boot_at = 0;
        for (size_t i = 0; i < b.log.size(); ++i)
            if (b.log[i].from == k && b.log[i].f.id == CO_ID_HB(node) && b.log[i].f.data[0] == CO_NMT_BOOTUP &&
                b.log[i].t_us < 1000)
                boot_at = i;
        std::vector<co_sdo_msg> req;
        size_t reset_at = SIZE_MAX, start_at = SIZE_MAX, last_sdo = 0;
        for (size_t i = 0; i < b.log.size(); ++i) {
            const Sent &s = b.log[i];
            if (i < boot_at && is_sdo_req(s, node)) continue;
            if (s.from == -1 && s.f.id == CO_ID_NMT && s.f.data[1] == node) {
                if (s.f.data[0] == CO_NMT_CS_RESET_COMM && reset_at == SIZE_MAX) reset_at = i;
                if (s.f.data[0] == CO_NMT_CS_START) start_at = i;
            }
            if (is_sdo_req(s, node)) {
                co_sdo_msg msg;
                ASSERT_EQ(co_sdo_decode(&s.f, 1, &msg), CO_OK);
                req.push_back(msg);
                last_sdo = i;
            }
        }
        ASSERT_LT(reset_at, start_at);
        EXPECT_LT(last_sdo, start_at);
        size_t r = 0;
        for (unsigned i = 0; i < b.m.n_steps; ++i) {
            const co_mstep *s = co_master_step_at(&b.m, i);
            if (!s->check) {
                ASSERT_LT(r, req.size());
                EXPECT_EQ(req[r].cmd, CO_SDO_REQ_DOWNLOAD_INIT);
                EXPECT_EQ(req[r].index, s->index);
                EXPECT_EQ(req[r].sub, s->sub);
                EXPECT_EQ(req[r].len, s->size);
                r++;
            }
            ASSERT_LT(r, req.size());
            EXPECT_EQ(req[r].cmd, CO_SDO_REQ_UPLOAD_INIT);
            EXPECT_EQ(req[r].index, s->index);
            EXPECT_EQ(req[r].sub, s->sub);
            r++;
        }
        EXPECT_EQ(r, req.size()) << "no other SDO request";
        // nothing that enables an axis before the start: no RPDO at all before NMT start
        for (size_t i = 0; i < start_at; ++i)
            EXPECT_NE(co_classify(b.log[i].f.id, nullptr, nullptr), CO_KIND_RPDO);
    }
    EXPECT_EQ(b.m.n_steps, 68u);
}

TEST(CoMaster, RefusedWriteFailsTheStartNamingNodeObjectAndAbortCode)
{
    Bus b;
    b.d[1].fi.refuse_index = 0x6065;
    b.d[1].fi.refuse_sub = 0;
    b.d[1].fi.refuse_code = 0x08000020;
    unsigned k = 99;
    ASSERT_TRUE(b.run_until([&] { return co_master_started(&b.m, &k) == -1; }, 3000000));
    EXPECT_EQ(k, 1u);
    const co_master_node &n = b.m.node[1];
    EXPECT_EQ(n.phase, CO_MN_FAILED);
    EXPECT_EQ(n.fail, CO_MFAIL_ABORT);
    EXPECT_EQ(n.fail_index, 0x6065);
    EXPECT_EQ(n.fail_sub, 0);
    EXPECT_EQ(n.fail_code, 0x08000020u);
    EXPECT_TRUE(n.faults & CO_MF_CONFIG);
    EXPECT_TRUE(co_master_take_events(&b.m, 1) & CO_ME_FAILED);
    EXPECT_NE(b.d[1].dev.nmt, CO_NMT_OPERATIONAL) << "a node that failed is not started";
    // the other nodes went on
    b.run(200000);
    EXPECT_EQ(b.m.node[0].phase, CO_MN_OPERATIONAL);
    EXPECT_EQ(b.m.node[2].phase, CO_MN_OPERATIONAL);
}

TEST(CoMaster, WrongReadBackFailsTheStart)
{
    Bus b;
    // drive 1 keeps 11 ms of following error time out whatever it is told (a drive that rounds)
    b.after_drive = [&](int k) {
        co_od_entry *e = co_od_find(&b.d[k].od, 0x6866, 0);
        if (k == 0 && e && e->value == 10) e->value = 11;
    };
    unsigned k = 99;
    ASSERT_TRUE(b.run_until([&] { return co_master_started(&b.m, &k) == -1; }, 3000000));
    EXPECT_EQ(k, 0u);
    EXPECT_EQ(b.m.node[0].fail, CO_MFAIL_READBACK);
    EXPECT_EQ(b.m.node[0].fail_index, 0x6866);
    EXPECT_EQ(b.m.node[0].fail_value, 11u);
    EXPECT_EQ(b.m.node[0].fail_expected, 10u);
}

TEST(CoMaster, ADriveOfAnotherProfileFailsTheCheck)
{
    Bus b(false);
    co_od_entry *e = co_od_find(&b.d[2].od, 0x1000, 0);
    e->value = e->dflt = 0x00020191;   // CiA 401, not a drive
    co_master_start(&b.m, b.t_us, &b.mq);
    unsigned k = 99;
    ASSERT_TRUE(b.run_until([&] { return co_master_started(&b.m, &k) == -1; }, 3000000));
    EXPECT_EQ(k, 2u);
    EXPECT_EQ(b.m.node[2].fail, CO_MFAIL_CHECK);
    EXPECT_EQ(b.m.node[2].fail_index, 0x1000);
    EXPECT_EQ(b.m.node[2].fail_value, 0x00020191u);
}

TEST(CoMaster, ANodeThatNeverBootsFailsAfterTheBootTimeout)
{
    Bus b(false);
    b.present[2] = false;
    co_master_start(&b.m, b.t_us, &b.mq);
    unsigned k = 99;
    ASSERT_TRUE(b.run_until([&] { return co_master_started(&b.m, &k) == -1; }, 3000000));
    EXPECT_EQ(k, 2u);
    EXPECT_EQ(b.m.node[2].fail, CO_MFAIL_NO_BOOT);
    EXPECT_TRUE(b.m.node[2].faults & CO_MF_BOOT);
    EXPECT_GE(b.t_us, 2000000u);
    EXPECT_LT(b.t_us, 2010000u);
    int resets = b.count([](const Sent &s) {
        return s.from == -1 && s.f.id == 0 && s.f.data[0] == CO_NMT_CS_RESET_COMM && s.f.data[1] == 3;
    });
    EXPECT_EQ(resets, 4) << "reset communication at 0, 0.5, 1.0, 1.5 s";
}

TEST(CoMaster, TwoDevicesWithOneNodeIdFailTheStartBeforeAnythingIsWritten)
{
    Bus b(false);
    static const std::string eds = read_eds();
    char err[256];
    double init[2] = {0, 0};
    ASSERT_EQ(drive_init(&b.d[2], 1, eds.data(), eds.size(), init, 10.0, 0.005, err, sizeof err), 0);   // a second node 1
    co_master_start(&b.m, b.t_us, &b.mq);
    unsigned k = 99;
    ASSERT_TRUE(b.run_until([&] { return co_master_started(&b.m, &k) == -1; }, 3000000));
    EXPECT_EQ(k, 0u);
    EXPECT_EQ(b.m.node[0].fail, CO_MFAIL_DUPLICATE);
    EXPECT_LT(b.t_us, 100000u);
    int writes = b.count([](const Sent &s) { return is_sdo_req(s, 1) && (s.f.data[0] & 0xE0) == 0x20; });
    EXPECT_EQ(writes, 0) << "the first steps only read";
}

TEST(CoMaster, AnUnansweredSdoIsTriedTwiceThenFails)
{
    Bus b;
    b.drop = [](int k, const co_frame &f) { return k == 1 && f.id == CO_ID_SDO_TX(2); };
    unsigned k = 99;
    ASSERT_TRUE(b.run_until([&] { return co_master_started(&b.m, &k) == -1; }, 3000000));
    EXPECT_EQ(k, 1u);
    EXPECT_EQ(b.m.node[1].fail, CO_MFAIL_TIMEOUT);
    EXPECT_EQ(b.m.node[1].fail_index, 0x1000);
    EXPECT_EQ(b.m.node[1].fail_code, CO_ABORT_TIMEOUT);
    uint64_t boot_us = 0;
    for (const Sent &s : b.log)
        if (s.from == 1 && s.f.id == CO_ID_HB(2) && s.f.data[0] == CO_NMT_BOOTUP) boot_us = s.t_us;
    EXPECT_EQ(b.count([boot_us](const Sent &s) { return is_sdo_req(s, 2) && s.f.data[0] == 0x40 && s.t_us >= boot_us; }), 2);
}

TEST(CoMaster, SequencerWalksOneTransitionAtATime)
{
    Bus b;
    ASSERT_TRUE(b.start_all());
    // disabled (the default want): Shutdown, Ready to switch on (power stage off)
    ASSERT_TRUE(b.periods_until(CO402_READY_TO_SWITCH_ON, 100));
    size_t from = 0;
    b.want_all(CO402_WANT_ENABLED);
    uint64_t t0 = b.t_us;
    ASSERT_TRUE(b.periods_until(CO402_OPERATION_ENABLED, 100));
    printf("Switch on disabled -> Operation enabled in %.1f ms\n", (b.t_us - t0) / 1000.0);
    // from Switch on disabled every axis passed Ready to switch on and Switched on, in that
    // order; the controlwords were Shutdown, Switch on, Enable operation; never a fault reset
    for (int k = 0; k < 3; ++k)
        for (unsigned a = 0; a < 2; ++a) {
            std::vector<co402_state> seen;
            std::vector<uint16_t> cws;
            for (size_t i = from; i < b.log.size(); ++i) {
                const Sent &s = b.log[i];
                if (s.from == k && s.f.id == CO_ID_TPDO(1, k + 1)) {
                    co402_state st = co402_state_of(cw_of(s.f, a));
                    if (seen.empty() || seen.back() != st) seen.push_back(st);
                }
                if (s.from == -1 && s.f.id == CO_ID_RPDO(1, k + 1)) {
                    uint16_t c = cw_of(s.f, a);
                    EXPECT_FALSE(c & CO402_CW_FAULT_RESET);
                    if (cws.empty() || cws.back() != c) cws.push_back(c);
                }
            }
            std::vector<co402_state> want_states = {CO402_READY_TO_SWITCH_ON, CO402_SWITCHED_ON,
                                                    CO402_OPERATION_ENABLED};
            if (!seen.empty() && seen.front() == CO402_SWITCH_ON_DISABLED) seen.erase(seen.begin());
            EXPECT_EQ(seen, want_states) << "node " << k + 1 << " axis " << a + 1;
            std::vector<uint16_t> want_cw = {CO402_CW_SHUTDOWN, CO402_CW_SWITCH_ON, CO402_CW_ENABLE_OPERATION};
            if (!cws.empty() && cws.front() == CO402_CW_DISABLE_VOLTAGE) cws.erase(cws.begin());
            EXPECT_EQ(cws, want_cw) << "node " << k + 1 << " axis " << a + 1;
        }
    // disable: Shutdown -> Ready to switch on (power off, brake)
    b.want_all(CO402_WANT_DISABLED);
    ASSERT_TRUE(b.periods_until(CO402_READY_TO_SWITCH_ON, 100));
    // enable again, then quick stop: Quick stop active, then (option code 2) Switch on disabled
    b.want_all(CO402_WANT_ENABLED);
    ASSERT_TRUE(b.periods_until(CO402_OPERATION_ENABLED, 100));
    // (moving at 2.5 rad/s, so the quick stop ramp lasts 25 ms at 100 rad/s^2)
    int32_t p[3][2], x0[3][2];
    for (int k = 0; k < 3; ++k)
        for (int a = 0; a < 2; ++a) x0[k][a] = b.m.node[k].pos[a];
    for (int i = 1; i <= 50; ++i) {
        for (int k = 0; k < 3; ++k)
            for (int a = 0; a < 2; ++a) p[k][a] = x0[k][a] + vsa_pos_from_rad(0.005 * i);
        b.period(p);
    }
    b.want_all(CO402_WANT_QUICK_STOP);
    // Quick stop active while the ramp lasts, then (option code 2) Switch on disabled; quick
    // stop wanted is "disabled" outside Operation enabled: then Shutdown, Ready to switch on
    std::vector<co402_state> seen = {CO402_OPERATION_ENABLED};
    for (int i = 0; i < 200; ++i) {
        b.period(p);
        co402_state st = (co402_state)b.m.node[0].state[0];
        if (seen.empty() || seen.back() != st) seen.push_back(st);
    }
    std::vector<co402_state> want_qs = {CO402_OPERATION_ENABLED, CO402_QUICK_STOP_ACTIVE, CO402_SWITCH_ON_DISABLED,
                                        CO402_READY_TO_SWITCH_ON};
    EXPECT_EQ(seen, want_qs);
    EXPECT_TRUE(b.all_in(CO402_READY_TO_SWITCH_ON));
}

TEST(CoMaster, AFaultIsLeftOnlyByAnExplicitResetWithOneEdge)
{
    Bus b;
    ASSERT_TRUE(b.start_all());
    b.want_all(CO402_WANT_ENABLED);
    ASSERT_TRUE(b.periods_until(CO402_OPERATION_ENABLED, 100));
    (void)co_master_take_events(&b.m, 0);
    b.d[0].fi.fault_at = b.ts();
    b.d[0].fi.fault_until = b.ts() + 0.2;
    b.d[0].fi.fault_code = 0x5000;
    for (int i = 0; i < 500; ++i) b.period();   // 1 s with ENABLE wanted
    const co_master_node &n = b.m.node[0];
    EXPECT_EQ(n.state[0], CO402_FAULT);
    EXPECT_EQ(n.state[1], CO402_FAULT);
    EXPECT_EQ(n.emcy.code, 0x5000);
    EXPECT_STREQ(co_emcy_name(n.emcy.code), "DEVICE_HARDWARE");
    EXPECT_TRUE(n.emcy.reg & 0x01);
    EXPECT_EQ(n.faults & (CO_MF_EMCY | CO_MF_AXIS), CO_MF_EMCY | CO_MF_AXIS);
    EXPECT_TRUE(co_master_take_events(&b.m, 0) & CO_ME_EMCY);
    auto edges = [&] {
        return b.count([](const Sent &s) {
            return s.from == -1 && s.f.id == CO_ID_RPDO(1, 1) && (cw_of(s.f, 0) & CO402_CW_FAULT_RESET);
        });
    };
    EXPECT_EQ(edges(), 0) << "enable wanted, never a fault reset by itself";
    EXPECT_EQ(b.m.node[1].faults, 0u);
    co_master_fault_reset(&b.m, 0, b.t_us, &b.mq);
    ASSERT_TRUE(b.periods_until(CO402_OPERATION_ENABLED, 200));
    EXPECT_EQ(edges(), 1);
    EXPECT_EQ(b.m.node[0].faults, 0u);
    EXPECT_EQ(b.m.node[0].emcy.code, 0x0000) << "the drive's error reset EMCY";
    // a reset while the cause persists: one edge, the fault stays
    b.d[0].fi.fault_at = b.ts();
    b.d[0].fi.fault_until = -1;
    for (int i = 0; i < 100; ++i) b.period();
    co_master_fault_reset(&b.m, 0, b.t_us, &b.mq);
    for (int i = 0; i < 500; ++i) b.period();
    EXPECT_EQ(edges(), 2);
    EXPECT_EQ(b.m.node[0].state[0], CO402_FAULT);
    EXPECT_TRUE(b.m.node[0].faults & CO_MF_AXIS);
}

TEST(CoMaster, HeartbeatLossIsAFaultUntilTheHeartbeatIsBack)
{
    Bus b;
    ASSERT_TRUE(b.start_all());
    (void)co_master_take_events(&b.m, 1);
    b.d[1].fi.hb_loss_at = b.ts();
    uint64_t t0 = b.t_us;
    ASSERT_TRUE(b.run_until([&] { return (b.m.node[1].faults & CO_MF_HEARTBEAT) != 0; }, 1000000));
    double ms = (b.t_us - t0) / 1000.0;
    printf("heartbeat loss seen after %.1f ms (consumer time 300 ms, heartbeat 100 ms)\n", ms);
    EXPECT_GT(ms, 300.0);
    EXPECT_LE(ms, 400.5);
    EXPECT_TRUE(co_master_take_events(&b.m, 1) & CO_ME_HB_LOST);
    EXPECT_EQ(b.m.node[0].faults, 0u);
    b.d[1].fi.hb_loss_at = -1;
    ASSERT_TRUE(b.run_until([&] { return b.m.node[1].faults == 0; }, 300000));
    EXPECT_TRUE(co_master_take_events(&b.m, 1) & CO_ME_HB_BACK);
}

TEST(CoMaster, NmtLossIsAFaultAndTheResetConfiguresAndStartsTheNodeAgain)
{
    Bus b;
    ASSERT_TRUE(b.start_all());
    b.want_all(CO402_WANT_ENABLED);
    ASSERT_TRUE(b.periods_until(CO402_OPERATION_ENABLED, 100));
    b.d[2].fi.nmt_loss_at = b.ts();
    for (int i = 0; i < 100; ++i) b.period();
    const co_master_node &n = b.m.node[2];
    EXPECT_TRUE(n.faults & CO_MF_NMT);
    EXPECT_EQ(n.nmt, CO_NMT_PREOP);
    EXPECT_EQ(n.emcy.code, 0x8100) << "the drive's reaction 0x6007 = 1: Fault";
    EXPECT_FALSE(co_master_enabled(&b.m, 2));
    uint32_t configs = n.configs;
    co_master_fault_reset(&b.m, 2, b.t_us, &b.mq);
    ASSERT_TRUE(b.periods_until(CO402_OPERATION_ENABLED, 500));
    EXPECT_EQ(n.configs, configs + 1);
    EXPECT_EQ(n.faults, 0u);
    EXPECT_EQ(b.d[2].dev.nmt, CO_NMT_OPERATIONAL);
}

TEST(CoMaster, ADriveThatLosesTheMasterStopsItself)
{
    {   // the targets stop (the loop stalls): the RPDO1 deadline 0x1400:05 = 50 ms
        Bus b;
        ASSERT_TRUE(b.start_all());
        b.want_all(CO402_WANT_ENABLED);
        ASSERT_TRUE(b.periods_until(CO402_OPERATION_ENABLED, 100));
        b.run(100000);
        EXPECT_EQ(b.d[0].fsa[0].state, CO402_FAULT);
        EXPECT_EQ(b.m.node[0].emcy.code, 0x8250);
        EXPECT_STREQ(co_emcy_name(0x8250), "RPDO_TIMEOUT");
    }
    {   // the master's heartbeat stops, PDOs go on: 0x1016:01 = 300 ms, reaction 0x6007 = 1
        Bus b;
        ASSERT_TRUE(b.start_all());
        b.want_all(CO402_WANT_ENABLED);
        ASSERT_TRUE(b.periods_until(CO402_OPERATION_ENABLED, 100));
        b.master_hb = false;
        for (int i = 0; i < 250; ++i) b.period();
        EXPECT_EQ(b.d[1].fsa[1].state, CO402_FAULT);
        EXPECT_EQ(b.m.node[1].emcy.code, 0x8130);
    }
}

// The drives started and five SYNCs answered; drive 2's last TPDO1 (id 0: none).
static co_frame running_five_syncs(Bus &b)
{
    EXPECT_TRUE(b.start_all());
    for (int i = 0; i < 5; ++i) b.period();
    return b.last_sent(1, CO_ID_TPDO(0, 2));
}

TEST(CoMaster, FeedbackBelongsToTheSyncBeforeItOnTheBus)
{
    Bus b;
    ASSERT_TRUE(b.start_all());
    // a TPDO1 before any SYNC: its SYNC is unknown
    co_frame t;
    t.id = CO_ID_TPDO(0, 1);
    t.dlc = 8;
    for (int i = 0; i < 8; ++i) t.data[i] = (uint8_t)i;
    unsigned k;
    EXPECT_EQ(co_master_on_frame(&b.m, &t, 0, b.t_us, &b.mq, &k), CO_MRX_STALE);
    for (int i = 0; i < 5; ++i) b.period();
    EXPECT_EQ(b.m.sync_echoed, 5u);
    for (int j = 0; j < 3; ++j) {
        EXPECT_EQ(b.m.node[j].pos_sync, 5u);
        int32_t want = vsa_pos_from_rad(0.1 * (j + 1));
        EXPECT_LE(std::abs(vsa_pos_diff(b.m.node[j].pos[0], want)), 1);
    }
    // the same TPDO1 twice for one SYNC: a second node with that id
    const Sent *last = nullptr;
    for (const Sent &s : b.log)
        if (s.from == 0 && s.f.id == CO_ID_TPDO(0, 1)) last = &s;
    ASSERT_NE(last, nullptr);
    EXPECT_EQ(co_master_on_frame(&b.m, &last->f, 0, b.t_us, &b.mq, &k), CO_MRX_DUPLICATE);
    EXPECT_EQ(k, 0u);
    // a drive that misses a SYNC's interval and answers it late, just before its answer to
    // the next: the two in one interval are a late answer, not a second node
    b.drop = [](int j, const co_frame &f) { return j == 1 && f.id == CO_ID_TPDO(0, 2); };
    b.period();
    b.drop = nullptr;
    co_frame late = b.log.back().f;
    for (const Sent &s : b.log)
        if (s.from == 1 && s.f.id == CO_ID_TPDO(0, 2)) late = s.f;
    b.period();
    EXPECT_EQ(co_master_on_frame(&b.m, &late, 0, b.t_us, &b.mq, &k), CO_MRX_LATE);
    EXPECT_EQ(k, 1u);
    EXPECT_EQ(b.m.node[1].pos_sync, 7u);
    b.period();
    EXPECT_EQ(b.m.node[1].pos_sync, 8u);
    // an echo that will not come: the TPDO1s after it are stale until the next echo
    co_frame s;
    co_master_sync_frame(&s);
    for (int j = 0; j < 3; ++j) drive_on_frame(&b.d[j], &s, b.ts(), &b.dq);   // on the bus, but not echoed
    co_master_sync_sent(&b.m, 1);
    size_t rx0 = b.rx.size();
    for (int j = 0; j < 3; ++j) b.from_drive(j);
    ASSERT_EQ(b.rx.size() - rx0, 3u);
    for (size_t i = rx0; i < b.rx.size(); ++i) EXPECT_EQ(b.rx[i], CO_MRX_STALE);
    b.period();
    EXPECT_EQ(b.m.sync_echoed, 10u);
    EXPECT_EQ(b.m.node[2].pos_sync, 10u);
}

TEST(CoMaster, ADriveOneSyncBehindForAWhileCatchesUpWithoutADuplicate)
{
    // A drive whose host stalls answers each SYNC one interval late for a while,
    // then two in one interval to catch up: late answers, not a second node. The
    // SYNC it missed stays to its credit until the catch-up uses it (seen on vcan
    // in the HIL VM: vsafw one SYNC behind for a few periods, then caught up,
    // counted a duplicate in 3 of 16 periods: a quick stop with DUPLICATE_NODE).
    Bus b;
    const co_frame tp = running_five_syncs(b);
    ASSERT_EQ(tp.id, CO_ID_TPDO(0, 2));
    unsigned k;
    uint32_t dup0 = b.m.duplicate;
    b.drop = [](int j, const co_frame &f) { return j == 1 && f.id == CO_ID_TPDO(0, 2); };
    b.period();                                // SYNC 6: no answer of drive 2 in its interval
    for (int i = 0; i < 3; ++i) {              // SYNCs 7..9: only the answer to the SYNC before
        b.period();
        EXPECT_EQ(co_master_on_frame(&b.m, &tp, 0, b.t_us, &b.mq, &k), CO_MRX_POSITION);
    }
    b.drop = nullptr;
    b.period();                                // SYNC 10: its own answer, and the one to SYNC 9
    EXPECT_EQ(co_master_on_frame(&b.m, &tp, 0, b.t_us, &b.mq, &k), CO_MRX_LATE);
    EXPECT_EQ(b.m.duplicate, dup0);
    EXPECT_EQ(b.m.node[1].pos_sync, 10u);
    // caught up, the credit used: a second TPDO1 in one interval is a second node again
    b.period();
    EXPECT_EQ(co_master_on_frame(&b.m, &tp, 0, b.t_us, &b.mq, &k), CO_MRX_DUPLICATE);
}

TEST(CoMaster, ADriveTwelveSyncsBehindCatchesUpOverThreeIntervalsWithoutADuplicate)
{
    // A drive whose host stalls for twelve SYNCs answers them in bursts over the
    // next intervals (seen on vcan in the HIL VM beside two CPU hogs: the firmware
    // simulator up to 12 SYNCs behind, all three drives, then caught up in bursts;
    // with 4, then 8, SYNCs carried from one interval to the next a DUPLICATE). A
    // drive that has not answered once an interval for a while keeps up to
    // CO_MASTER_STALL_CARRY.
    Bus b;
    ASSERT_TRUE(b.start_all());
    for (int i = 0; i < 5; ++i) b.period();
    std::vector<co_frame> held;
    bool capture = true;
    b.drop = [&](int j, const co_frame &f) {
        if (!capture || j != 1 || f.id != CO_ID_TPDO(0, 2)) return false;
        held.push_back(f);
        return true;
    };
    for (int i = 0; i < 12; ++i) b.period();   // SYNCs 6..17: drive 2 stalled
    ASSERT_EQ(held.size(), 12u);
    size_t next = 0, upto = 0;
    std::vector<co_mrx> got;
    b.after_drive = [&](int k) {               // right after the SYNC, before the drive's own answer
        if (k != 1) return;
        for (unsigned i; next < upto; ++next) got.push_back(co_master_on_frame(&b.m, &held[next], 0, b.t_us, &b.mq, &i));
    };
    upto = 2;
    b.period();                                // SYNC 18: two of the twelve, its own answer still held
    upto = 7;
    b.period();                                // SYNC 19: five more, its own still held
    capture = false;
    upto = 14;
    b.period();                                // SYNC 20: the last five, the own answers to 18 and 19, then its own
    b.after_drive = nullptr;
    ASSERT_EQ(got.size(), 14u);
    for (size_t i = 0; i < got.size(); ++i)
        EXPECT_EQ(got[i], (i == 0 || i == 2 || i == 7) ? CO_MRX_POSITION : CO_MRX_LATE) << i;
    EXPECT_EQ(b.m.duplicate, 0u);
    EXPECT_EQ(b.m.late, 12u);                  // eleven of the held ones after the first in an interval, and its own
    EXPECT_EQ(b.m.node[1].pos_sync, 20u);
    // caught up: a second TPDO1 in one interval is a second node again
    b.period();
    unsigned k;
    EXPECT_EQ(co_master_on_frame(&b.m, &held[0], 0, b.t_us, &b.mq, &k), CO_MRX_DUPLICATE);
}

TEST(CoMaster, ASecondNodeOnASteadyBusIsMaskedForAtMostTheLateCarry)
{
    // Six TPDO1 of drive 2 lost (six intervals without one), then it answers once an
    // interval: after CO_MASTER_STEADY_INTERVALS of that, only CO_MASTER_LATE_CARRY of
    // the six are carried on, so a second node that appears then (one extra TPDO1 an
    // interval) is late for that many intervals and a duplicate after.
    Bus b;
    const co_frame tp = running_five_syncs(b);
    ASSERT_EQ(tp.id, CO_ID_TPDO(0, 2));
    b.drop = [](int j, const co_frame &f) { return j == 1 && f.id == CO_ID_TPDO(0, 2); };
    for (int i = 0; i < 6; ++i) b.period();
    b.drop = nullptr;
    for (unsigned i = 0; i < CO_MASTER_STEADY_INTERVALS + 2u; ++i) b.period();
    EXPECT_GE(b.m.node[1].steady, CO_MASTER_STEADY_INTERVALS);
    uint32_t late0 = b.m.late, dup0 = b.m.duplicate;
    unsigned k;
    std::vector<co_mrx> extra;
    for (unsigned i = 0; i < CO_MASTER_LATE_CARRY + 2u; ++i) {
        b.period();
        extra.push_back(co_master_on_frame(&b.m, &tp, 0, b.t_us, &b.mq, &k));
    }
    for (unsigned i = 0; i < extra.size(); ++i)
        EXPECT_EQ(extra[i], i < CO_MASTER_LATE_CARRY ? CO_MRX_LATE : CO_MRX_DUPLICATE) << i;
    EXPECT_EQ(b.m.late - late0, CO_MASTER_LATE_CARRY);
    EXPECT_EQ(b.m.duplicate - dup0, 2u);
}

TEST(CoMaster, AFirstAnswerAfterTheSecondSyncIsLateNotADuplicate)
{
    // A drive's first TPDO1 may answer SYNC 1 and reach the bus only after SYNC 2,
    // its answer to SYNC 2 right behind it (seen on vcan in the HIL VM: the firmware
    // simulator slow at the first SYNC, the executor naming a duplicated node). The
    // SYNCs before a node's first answer are to its credit, as missed ones are later.
    Bus b;
    ASSERT_TRUE(b.start_all());
    ASSERT_EQ(b.m.sync_echoed, 0u);
    co_frame late{};
    b.drop = [&](int j, const co_frame &f) {
        if (j != 1 || f.id != CO_ID_TPDO(0, 2)) return false;
        late = f;
        return true;
    };
    b.period();                                // SYNC 1: drive 2's answer held back
    b.drop = nullptr;
    ASSERT_EQ(late.id, CO_ID_TPDO(0, 2));
    EXPECT_FALSE(b.m.node[1].pos_seen);
    co_mrx first = CO_MRX_NONE;
    bool sent = false;
    b.after_drive = [&](int k) {               // after SYNC 2 is on the bus, before drive 2 answers it
        if (k != 1 || sent) return;
        sent = true;
        unsigned i;
        first = co_master_on_frame(&b.m, &late, 0, b.t_us, &b.mq, &i);
    };
    b.period();                                // SYNC 2
    b.after_drive = nullptr;
    EXPECT_EQ(first, CO_MRX_POSITION);         // taken for SYNC 2, SYNC 1 to its credit
    EXPECT_EQ(b.m.duplicate, 0u);              // its own answer to SYNC 2: late, taken
    EXPECT_EQ(b.m.late, 1u);
    EXPECT_EQ(b.m.node[1].pos_sync, 2u);
    // the credit used, a second TPDO1 in one interval is a second node again
    b.period();
    unsigned k;
    EXPECT_EQ(co_master_on_frame(&b.m, &late, 0, b.t_us, &b.mq, &k), CO_MRX_DUPLICATE);
}

TEST(CoMaster, FramesOfAnotherMasterAndMalformedFramesAreNamed)
{
    Bus b;
    ASSERT_TRUE(b.start_all());
    unsigned k;
    auto rx = [&](uint32_t id, uint8_t dlc, int own = 0) {
        co_frame f;
        f.id = id;
        f.dlc = dlc;
        for (int i = 0; i < 8; ++i) f.data[i] = 0;
        return co_master_on_frame(&b.m, &f, own, b.t_us, &b.mq, &k);
    };
    EXPECT_EQ(rx(CO_ID_SYNC, 0), CO_MRX_OTHER_MASTER);
    EXPECT_EQ(rx(CO_ID_SYNC, 0, 1), CO_MRX_NONE);
    EXPECT_EQ(rx(CO_ID_NMT, 2), CO_MRX_OTHER_MASTER);
    EXPECT_EQ(rx(CO_ID_RPDO(0, 2), 8), CO_MRX_OTHER_MASTER);
    EXPECT_EQ(k, 1u);
    EXPECT_EQ(rx(CO_ID_RPDO(0, 9), 8), CO_MRX_FOREIGN);
    EXPECT_EQ(rx(CO_ID_TPDO(0, 9), 8), CO_MRX_FOREIGN);
    EXPECT_EQ(rx(CO_ID_TPDO(0, 1), 4), CO_MRX_BAD);
    EXPECT_EQ(rx(CO_ID_TPDO(1, 1), 2), CO_MRX_BAD);
    EXPECT_EQ(rx(CO_ID_EMCY(3), 5), CO_MRX_BAD);
    EXPECT_EQ(rx(CO_ID_HB(2), 2), CO_MRX_BAD);
    EXPECT_EQ(rx(CO_ID_SDO_TX(1), 7), CO_MRX_BAD);
    EXPECT_EQ(rx(0x7E5, 1), CO_MRX_FOREIGN);
    EXPECT_EQ(b.m.node[0].faults | b.m.node[1].faults | b.m.node[2].faults, 0u) << "none of these is a node fault";
}

TEST(CoMaster, TargetsTakeEffectAtTheNextSyncAndAreFollowed)
{
    Bus b;
    ASSERT_TRUE(b.start_all());
    b.want_all(CO402_WANT_ENABLED);
    ASSERT_TRUE(b.periods_until(CO402_OPERATION_ENABLED, 100));
    int32_t x0[3][2], p[3][2];
    for (int k = 0; k < 3; ++k)
        for (int a = 0; a < 2; ++a) x0[k][a] = p[k][a] = b.m.node[k].pos[a];
    // one step of 1000 counts on node 1 axis 1: the drive's target changes at the SYNC after it, not before
    p[0][0] = x0[0][0] + 1000;
    co_frame s;
    co_master_sync_frame(&s);
    b.master_send(s);
    co_master_sync_sent(&b.m, 0);
    for (int k = 0; k < 3; ++k) co_master_targets(&b.m, k, p[k], p[k], &b.mq);
    b.flush_master();
    b.run(1000);
    EXPECT_EQ(b.d[0].target_counts[0], x0[0][0]) << "not before the SYNC";
    b.master_send(s);
    co_master_sync_sent(&b.m, 0);
    EXPECT_EQ(b.d[0].target_counts[0], x0[0][0] + 1000) << "at the SYNC";
    // a ramp of 0.5 rad over 100 periods on every axis, then rest: the actual follows
    for (int i = 1; i <= 130; ++i) {
        for (int k = 0; k < 3; ++k)
            for (int a = 0; a < 2; ++a)
                p[k][a] = x0[k][a] + vsa_pos_from_rad(0.005 * (i < 100 ? i : 100)) * (a ? -1 : 1);
        b.period(p);
    }
    for (int k = 0; k < 3; ++k)
        for (int a = 0; a < 2; ++a)
            EXPECT_LT(std::abs(vsa_pos_diff(b.m.node[k].pos[a], p[k][a])) * VSA_RAD_PER_COUNT, 1e-3);
    EXPECT_TRUE(b.all_in(CO402_OPERATION_ENABLED));
}

TEST(CoMaster, VelocityOffsetGoesInRpdo3WhenConfigured)
{
    Bus b(true, [](co_master_config &c) { c.velocity_offset = 1; });
    ASSERT_TRUE(b.start_all());
    EXPECT_EQ(b.m.n_steps, 74u);
    EXPECT_EQ(co_od_get(&b.d[0].od, 0x1402, 1), 0x401);
    int32_t p[2] = {b.m.node[0].pos[0], b.m.node[0].pos[1]}, v[2] = {12345, -54321};
    co_master_targets(&b.m, 0, p, v, &b.mq);
    b.flush_master();
    co_frame s;
    co_master_sync_frame(&s);
    b.master_send(s);
    EXPECT_EQ(co_od_get(&b.d[0].od, 0x60B1, 0), 12345);
    EXPECT_EQ(co_od_get(&b.d[0].od, 0x68B1, 0), -54321);
}

TEST(CoMaster, HeartbeatProducedAndShutdownDisablesEveryAxis)
{
    Bus b;
    ASSERT_TRUE(b.start_all());
    auto hbs = [&](uint8_t st) {
        return b.count([st](const Sent &s) { return s.from == -1 && s.f.id == CO_ID_HB(127) && s.f.data[0] == st; });
    };
    EXPECT_EQ(hbs(CO_NMT_BOOTUP), 1);
    int op0 = hbs(CO_NMT_OPERATIONAL);
    b.run(1000000);
    EXPECT_EQ(hbs(CO_NMT_OPERATIONAL) - op0, 10) << "every 100 ms";
    b.want_all(CO402_WANT_ENABLED);
    ASSERT_TRUE(b.periods_until(CO402_OPERATION_ENABLED, 100));
    co_master_shutdown(&b.m, &b.mq);
    b.flush_master();
    b.run(20000);
    for (int k = 0; k < 3; ++k) {
        EXPECT_EQ(b.d[k].fsa[0].state, CO402_SWITCH_ON_DISABLED);
        EXPECT_EQ(b.d[k].fsa[1].state, CO402_SWITCH_ON_DISABLED);
        EXPECT_EQ(b.d[k].dev.nmt, CO_NMT_PREOP);
    }
}

}  // namespace
