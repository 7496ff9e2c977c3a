/* loop.c -- vsaexec's fixed-step loop; see loop.h. */
#define _GNU_SOURCE
#include "loop.h"

#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "../canopen/co_402.h"
#include "../core/vsa_interp.h"
#include "lcm_bridge.h"

#define ENABLE_TIMEOUT_PERIODS 25u
/* A FAULT_RESET waits this long for the drives to be fault-free and enabled after their fault reset. */
#define RESET_TIMEOUT_PERIODS 100u
/* Sends failing in a row for this many command periods' worth of SYNC and three
 * targets (ENOBUFS: the TX queue is full because the bus does not take frames)
 * freeze the arm with CAN_BUS. The count is in frames (x 4), so with RPDO3 mapped
 * (7 frames a period) it is reached in about 6 periods. With the default
 * watchdog (4 periods) the feedback watchdog trips first, as no SYNC reaches the
 * drives: quick stop with FEEDBACK_TIMEOUT, then the freeze names the bus. */
#define TX_FAIL_HOLD_PERIODS 10u
/* Feedback answered twice for one SYNC (two nodes use one joint's ID), or SYNC/CMD
 * frames of another node (a second executor), in this many of the last 16 command
 * periods means a duplicated node. One alone is not enough: CAN itself can
 * deliver a frame twice (an error in the last EOF bit makes the sender retransmit
 * a frame receivers already accepted). */
#define DUP_HOLD_PERIODS 3u

volatile int vsa_rt_in_loop;
static volatile sig_atomic_t g_signals;
static void on_signal(int s) { (void)s; g_signals++; }

int vx_loop_signalled(void) { return g_signals != 0; }

void vx_install_signals(void)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
}

static int64_t ts_ns(const struct timespec *t) { return (int64_t)t->tv_sec * 1000000000LL + t->tv_nsec; }
static struct timespec ns_ts(int64_t n)
{
    struct timespec t = {(time_t)(n / 1000000000LL), (long)(n % 1000000000LL)};
    return t;
}

/* ---------------------------------------------------------------- tables */
static void reconcile_tables(vsaexec *x)
{
    for (int i = 0; i < TS_SLOTS; ++i) {
        const vsa_table *t = &g_tables[i].table;
        int st = atomic_load(&g_tables[i].state);
        if (t == x->ex.table) {
            atomic_store(&g_tables[i].state, TS_ACTIVE);
            x->active_slot = i;
        } else if (t == x->ex.pending_table) {
            atomic_store(&g_tables[i].state, TS_PENDING);
        } else if (st == TS_ACTIVE || st == TS_PENDING) {
            atomic_store(&g_tables[i].state, TS_FREE);
        }
    }
}

/* ---------------------------------------------------------------- control */
static uint32_t req_bit(int cmd)
{
    switch (cmd) {
    case RT_CMD_START: return VSA_REQ_START;
    case RT_CMD_STOP: return VSA_REQ_STOP;
    case RT_CMD_HOLD: return VSA_REQ_HOLD;
    case RT_CMD_RESUME: return VSA_REQ_RESUME;
    case RT_CMD_PERIOD: return VSA_REQ_PERIOD;
    case RT_CMD_STOP_NOW: return VSA_REQ_STOP_NOW;
    case RT_CMD_SWAP_TABLE: return VSA_REQ_SWAP_TABLE;
    case RT_CMD_FAULT_RESET: return VSA_REQ_FAULT_RESET;
    default: return 0;
    }
}

static void answer(vsaexec *x, const rt_request *rq, int ok, const char *why)
{
    rt_result r;
    r.id = rq->id;
    r.command = rq->command;
    r.accepted = ok;
    snprintf(r.reason, sizeof r.reason, "%s", ok ? "ok" : why);
    if (ok) x->ctrl_accepted++;
    else x->ctrl_rejected++;
    (void)rt_res_ring_push(&x->res, &r);
}

/* "1,3" for the joints of a mask. */
static const char *joint_list(uint8_t mask, char *buf, size_t n)
{
    buf[0] = 0;
    for (unsigned j = 0; j < 3; ++j)
        if (mask & (1u << j)) snprintf(buf + strlen(buf), n - strlen(buf), "%s%u", buf[0] ? "," : "", j + 1);
    return buf;
}

/* Modes in which the drives are to be enabled: every enabled mode, and
 * WAIT_FEEDBACK, where the core waits for them to be (its command mirrors their
 * measurement, so enabling moves nothing). */
static int drives_wanted(uint8_t mode)
{
    return mode != VSA_MODE_IDLE;
}

/* The runtime's latched fault bits (exec_state_t FAULT_*) of a drive's fault causes (co_master.h CO_MF_*). */
static uint32_t rt_bits_of_node(uint32_t nf)
{
    return ((nf & CO_MF_NMT) ? RT_FAULT_NMT_STATE : 0u) | ((nf & CO_MF_HEARTBEAT) ? RT_FAULT_HEARTBEAT : 0u) |
           ((nf & CO_MF_EMCY) ? RT_FAULT_EMCY : 0u) | ((nf & (CO_MF_CONFIG | CO_MF_BOOT)) ? RT_FAULT_SDO_CONFIG : 0u);
}

/* The drives' faults and enable state into the core's input: any fault cause of
 * a drive is a joint fault (fault_mask: quick stop), its cause latched in
 * rt_faults for LCM; a drive whose axes are not both Operation enabled is
 * disabled (disabled_mask: the core neither checks its following error nor
 * restarts while it is). */
static void supervise_joints(vsaexec *x, vsa_exec_input *in)
{
    int enable_expected = drives_wanted(x->ex.mode);
    for (unsigned j = 0; j < 3; ++j) {
        uint8_t bit = (uint8_t)(1u << j);
        uint32_t nf = vx_can_io_node_faults(&x->io, j);
        if (nf) {
            in->fault_mask |= bit;
            x->rt_faults |= rt_bits_of_node(nf);
        }
        if (!x->io.have_fb[j]) continue;
        int enabled = vx_can_io_joint_enabled(&x->io, j);
        if (!enabled) in->disabled_mask |= bit;
        if (in->fresh_mask & bit) {
            if (enable_expected && !enabled && !nf && !x->reset_pending) {
                if (++x->not_enabled[j] == ENABLE_TIMEOUT_PERIODS)
                    vx_event(&x->ev, "joint %u does not enable (%s / %s)", j + 1,
                             co402_state_name((co402_state)x->io.m.node[j].state[0]),
                             co402_state_name((co402_state)x->io.m.node[j].state[1]));
            } else {
                x->not_enabled[j] = 0;
            }
        }
        if (x->not_enabled[j] >= ENABLE_TIMEOUT_PERIODS) in->fault_mask |= bit;
    }
}

static int32_t max_step_cmd(const vx_can_io *io)
{
    int32_t m = 0;
    for (unsigned c = 0; c < 6; ++c) m = io->step_cmd[c] > m ? io->step_cmd[c] : m;
    return m;
}

/* The runtime's own faults. A bus that does not take frames (bus-off, sends
 * failing) freezes the set-point: no controlled stop can reach the drives. A
 * duplicated node quick-stops (the bus works; which node answers is in doubt).
 * Both are latched here and asked of the core on every call (bus_requests)
 * until a FAULT_RESET clears them. */
static void supervise_bus(vsaexec *x, int busoff)
{
    vx_can_io *io = &x->io;
    if (busoff && !(x->rt_faults & RT_FAULT_CAN_BUS)) {
        x->rt_faults |= RT_FAULT_CAN_BUS;
        vx_event(&x->ev, "CAN bus-off reported: freeze at tick %llu", (unsigned long long)x->tick);
    }
    if (io->tx_fail_run >= TX_FAIL_HOLD_PERIODS * 4 && !(x->rt_faults & RT_FAULT_CAN_BUS)) {
        x->rt_faults |= RT_FAULT_CAN_BUS;
        vx_event(&x->ev, "CAN transmission failing (%u frames in a row since tick %llu: %s): freeze at tick %llu",
                 io->tx_fail_run, (unsigned long long)io->tx_fail_since,
                 io->tx_last_err == ENOBUFS ? "ENOBUFS, TX queue full" : strerror(io->tx_last_err),
                 (unsigned long long)x->tick);
    }
    if (io->lost_joints && !(x->rt_faults & RT_FAULT_CAN_BUS)) {
        char who[16];
        x->rt_faults |= RT_FAULT_CAN_BUS;
        /* short: an event is at most RT_EVENT_MAX characters */
        vx_event(&x->ev,
                 "CAN frames lost (%u failed from tick %llu, %s): joint(s) %s step %.4f > %.4f: freeze at tick %llu",
                 io->tx_fail_run, (unsigned long long)io->tx_fail_since,
                 io->tx_fail_run == 0 ? "none now" : io->tx_last_err == ENOBUFS ? "ENOBUFS" : strerror(io->tx_last_err),
                 joint_list(io->lost_joints, who, sizeof who), (double)io->lost_step * VSA_RAD_PER_COUNT,
                 vsa_pos_to_rad(max_step_cmd(io)), (unsigned long long)x->tick);
    }
    io->lost_joints = 0;
    io->lost_step = 0;
    unsigned dups = vx_can_io_dup_periods(io);
    if (dups >= DUP_HOLD_PERIODS && !(x->rt_faults & RT_FAULT_DUPLICATE_NODE)) {
        x->rt_faults |= RT_FAULT_DUPLICATE_NODE;
        vx_event(&x->ev, "duplicated node: %s in %u of the last 16 command periods: quick stop at tick %llu",
                 vx_can_io_dup_kind(io), dups, (unsigned long long)x->tick);
    }
}

/* What the latched bus faults ask of the core, after this call's FAULT_RESET
 * (if any) cleared those whose condition is gone. */
static void bus_requests(vsaexec *x, vsa_exec_input *in)
{
    vx_can_io *io = &x->io;
    /* While the bus fails the drives keep the targets they have (vx_can_io's
     * in_force), and the core, told they are not its to move (disabled), holds
     * its set-point at their measured positions: a RESUME after the FAULT_RESET
     * ramps from where they stand, not from where the set-point went while
     * its frames did not reach them. */
    io->bus_hold = (x->rt_faults & RT_FAULT_CAN_BUS) ? 1u : 0u;
    if (io->bus_hold) {
        in->requests |= VSA_REQ_FREEZE;
        in->disabled_mask |= (uint8_t)((1u << 3) - 1u);
    } else if (x->rt_faults & RT_FAULT_DUPLICATE_NODE) {
        in->requests |= VSA_REQ_HOLD;
    }
}

/* Clear the runtime's own faults whose condition is gone (FAULT_RESET). */
static void reset_runtime_faults(vsaexec *x)
{
    if (x->io.tx_fail_run == 0) x->rt_faults &= ~(uint32_t)RT_FAULT_CAN_BUS;
    if (vx_can_io_dup_periods(&x->io) == 0) x->rt_faults &= ~(uint32_t)RT_FAULT_DUPLICATE_NODE;
    x->rt_faults &= ~(uint32_t)RT_FAULT_STALE;
    uint32_t still = 0;
    for (unsigned j = 0; j < 3; ++j) still |= rt_bits_of_node(vx_can_io_node_faults(&x->io, j));
    x->rt_faults &= ~((uint32_t)(RT_FAULT_NMT_STATE | RT_FAULT_HEARTBEAT | RT_FAULT_EMCY | RT_FAULT_SDO_CONFIG) & ~still);
}

/* At most one control request per call. A FAULT_RESET with drives faulted or
 * not enabled first resets their faults (vx_can_io_send_targets: a drive that
 * left OPERATIONAL is configured and started again) and enables them, holding
 * where they are, and goes to the core once every drive is fault-free and
 * enabled, so the core sees their fault conditions gone. A RESUME during a
 * quick stop waits for it to stand (HOLD), then goes to the core. */
static int take_request(vsaexec *x, rt_request *rq)
{
    if (x->reset_pending) {
        if (vx_can_io_ready(&x->io)) {
            *rq = x->reset_req;
            x->reset_pending = 0;
            for (unsigned j = 0; j < 3; ++j) x->not_enabled[j] = 0;
            return 1;
        }
        if (++x->reset_wait > RESET_TIMEOUT_PERIODS * x->io.ticks_per_cmd) {
            x->reset_pending = 0;
            answer(x, &x->reset_req, 0, "a drive stays faulted or does not enable after the fault reset");
        }
        return 0;
    }
    if (x->resume_pending && x->ex.mode != VSA_MODE_QUICK_STOP) {
        *rq = x->resume_req;
        x->resume_pending = 0;
        return 1;
    }
    if (!rt_req_ring_pop(&x->req, rq)) return 0;
    if (rq->command == RT_CMD_RESUME && x->ex.mode == VSA_MODE_QUICK_STOP) {
        x->resume_pending = 1; /* "resume" means: go on once the quick stop stands (it is bounded) */
        x->resume_req = *rq;
        return 0;
    }
    if (rq->command == RT_CMD_FAULT_RESET && !vx_can_io_ready(&x->io) && x->ex.mode != VSA_MODE_IDLE) {
        x->reset_pending = 1; /* reset and enable the drives first (vx_can_io_send_targets) */
        x->reset_req = *rq;
        x->reset_wait = 0;
        return 0;
    }
    return 1;
}

/* Why the core refused a START, in words: the joints WAIT_FEEDBACK gave up on, or the core's reason. */
static void start_refusal(const vsaexec *x, char *why, size_t n)
{
    const vsa_exec_output *o = &x->out;
    char who[16];
    if (o->faults & VSA_FAULT_START_TIMEOUT)
        snprintf(why, n, "joint(s) %s not ready (no fresh feedback, a fault, or not enabled) within --start-timeout "
                 "%.3g s", joint_list(o->missing_mask, who, sizeof who), x->o.start_timeout_s);
    else
        snprintf(why, n, "%s", vsa_exec_strerror(o->reject_reason));
}

/* Answer the START the core took once the start has an outcome: the ramp began,
 * or WAIT_FEEDBACK gave up (the joints named). */
static void conclude_start(vsaexec *x)
{
    const vsa_exec_output *o = &x->out;
    if (!x->start_pending || o->mode == VSA_MODE_WAIT_FEEDBACK) return;
    x->start_pending = 0;
    if (o->mode != VSA_MODE_IDLE) {
        answer(x, &x->start_req, 1, "ok");
        return;
    }
    char why[RT_EVENT_MAX];
    start_refusal(x, why, sizeof why);
    vx_event(&x->ev, "start refused: %s", why);
    answer(x, &x->start_req, 0, why);
}

/* The names of the runtime's own latched faults, appended to buf. */
static void append_rt_fault_names(const vsaexec *x, char *buf, size_t n)
{
    static const struct { uint32_t bit; const char *name; } rtn[] = {
        {RT_FAULT_CAN_BUS, "CAN_BUS"}, {RT_FAULT_STALE, "STALE"}, {RT_FAULT_DUPLICATE_NODE, "DUPLICATE_NODE"},
        {RT_FAULT_NMT_STATE, "NMT_STATE"}, {RT_FAULT_HEARTBEAT, "HEARTBEAT"}, {RT_FAULT_EMCY, "EMCY"},
        {RT_FAULT_SDO_CONFIG, "SDO_CONFIG"}};
    for (unsigned k = 0; k < sizeof rtn / sizeof rtn[0]; ++k)
        if (x->rt_faults & rtn[k].bit) snprintf(buf + strlen(buf), n - strlen(buf), "%s%s", buf[0] ? "|" : "", rtn[k].name);
}

/* Answer the request the core just saw, with its verdict. */
static void conclude_request(vsaexec *x, const rt_request *rq, const vsa_exec_input *in)
{
    const vsa_exec_output *o = &x->out;
    uint32_t bit = req_bit(rq->command);
    char why[RT_EVENT_MAX];
    int ok = (o->accepted & bit) && !(o->rejected & bit);
    snprintf(why, sizeof why, "%s", vsa_exec_strerror(o->reject_reason));
    switch (rq->command) {
    case RT_CMD_SWAP_TABLE:
        if (!ok) {
            int ch = -1;
            if (o->reject_reason == VSA_EXEC_ERR_TABLE_INCOMPATIBLE &&
                !vsa_interp_compatible(x->ex.table, in->table, (uint32_t)x->cfg.swap_pos_tol, x->cfg.swap_slope_tol,
                                       &ch) &&
                ch >= 0)
                snprintf(why, sizeof why, "%s (channel phi%d at u = 0)", vsa_exec_strerror(o->reject_reason), ch + 1);
            atomic_store(&g_tables[rq->table_slot].state, TS_FREE);
            x->swaps_refused++;
            vx_event(&x->ev, "table swap refused: %s", why);
        } else {
            vx_event(&x->ev, "table swap accepted (CRC 0x%08x), switching at the cycle boundary", in->table->crc);
        }
        reconcile_tables(x);
        break;
    case RT_CMD_START:
        if (!ok) break;
        x->rt_faults = 0, x->operator_hold = 0, x->max_abs_track_err = 0;
        if (o->mode == VSA_MODE_WAIT_FEEDBACK) {
            x->start_pending = 1; /* answered by conclude_start */
            x->start_req = *rq;
            return;
        }
        break;
    case RT_CMD_RESUME:
        if (ok) x->operator_hold = 0, x->max_abs_track_err = 0;
        break;
    case RT_CMD_HOLD:
        if (ok) x->operator_hold = 1;
        break;
    case RT_CMD_FAULT_RESET:
        if (ok && (o->faults || x->rt_faults)) {
            char fb[96];
            vsa_fault_names(o->faults, fb, sizeof fb);
            append_rt_fault_names(x, fb, sizeof fb);
            snprintf(why, sizeof why, "faults still active: %s", fb);
            ok = 0;
        }
        if (ok) vx_event(&x->ev, "faults reset");
        break;
    default: break;
    }
    if (!ok && rq->command != RT_CMD_SWAP_TABLE) vx_event(&x->ev, "control command %d refused: %s", rq->command, why);
    else if (ok && rq->command == RT_CMD_PERIOD) vx_event(&x->ev, "period -> %.6g s", rq->value);
    answer(x, rq, ok, why);
}

/* Events for what the core's step changed: stale feedback, a table swapped, a mode change, a stall. */
static void report_step(vsaexec *x, uint8_t core_mode)
{
    const vsa_exec_output *o = &x->out;
    /* A watchdog trip while feedback keeps arriving, only too old: say so (FAULT_STALE). */
    if ((o->faults & VSA_FAULT_WATCHDOG) && !(x->rt_faults & RT_FAULT_STALE) && x->io.last_stale_tick &&
        x->tick - x->io.last_stale_tick <= 2u * x->ex.watchdog_ticks) {
        x->rt_faults |= RT_FAULT_STALE;
        vx_event(&x->ev, "feedback arrives but cannot be matched to a SYNC (stale): lost or delayed frames");
    }
    if (o->slipped_ticks > x->ex.overrun_ticks && drives_wanted(core_mode))
        vx_event(&x->ev, "loop stalled for %u ticks (%.1f ms): more than --overrun-periods %u", o->slipped_ticks,
                 o->slipped_ticks * x->cfg.tick_ns * 1e-6, x->cfg.overrun_periods);
    if (o->table_swapped) {
        reconcile_tables(x);
        vx_event(&x->ev, "table swapped at the cycle boundary (CRC 0x%08x)", x->ex.table->crc);
    }
    if (o->mode != core_mode) {
        char fb[160];
        vsa_fault_names(o->faults, fb, sizeof fb);
        append_rt_fault_names(x, fb, sizeof fb);
        /* The command period, numbered like SYNCs on the bus from 0, whose frames this
         * call read: a test tells the loop's reaction from the bus's delivery by it. */
        vx_event(&x->ev, "mode %s -> %s%s%s%s%s (period %lld)", vsa_mode_name(core_mode), vsa_mode_name(o->mode),
                 o->stop ? " stop " : "", o->stop ? vsa_stop_name(o->stop) : "", fb[0] ? " faults " : "", fb,
                 (long long)x->io.m.sync_sent - 1);
    }
    if (o->mode == VSA_MODE_RUN && o->cycles >= 1) {
        for (int c = 0; c < 6; ++c) {
            double e = vsa_pos_to_rad(o->follow_err[c]);
            if (e < 0) e = -e;
            if (e > x->max_abs_track_err) x->max_abs_track_err = e;
        }
    }
}

/* Per fresh joint, how many commands the core output after the one in force
 * when the joint sampled (the core's sample_age, vsa_exec.h). CSP
 * (executor/protocol/PROTOCOL.md "Timing"): the targets sent after SYNC m-1
 * are in force at SYNC m, where the drive samples its position. */
static void sample_ages(const vsaexec *x, vsa_exec_input *in)
{
    for (unsigned j = 0; j < 3; ++j) {
        if (!(in->fresh_mask & (1u << j))) continue;
        uint32_t in_force = x->cmd_seq_at_sync[(uint8_t)x->io.fb_sync[j]];
        uint32_t age = x->out.cmd_seq - in_force;
        in->sample_age[j] = (uint8_t)(age > 255u ? 255u : age);
    }
}

/* One call of the core per wake-up. elapsed: wall-clock ticks since the last
 * call (1 + the ticks a stall missed); period_ends: this call ends a command
 * period (its SYNC went out first thing after waking; its targets go out at
 * the end); extra_req: requests from the runtime itself (autostart, bounded
 * stop, signals). */
static void tick(vsaexec *x, uint32_t elapsed, int period_ends, uint32_t extra_req)
{
    vsa_exec_input in;
    memset(&in, 0, sizeof in);
    int busoff = 0;
    vx_can_io_receive(&x->io, x->tick, &in, &busoff);
    vx_can_io_meas_counts(&x->io, in.meas);
    uint8_t core_mode = x->ex.mode;
    supervise_joints(x, &in);
    supervise_bus(x, busoff);
    sample_ages(x, &in);
    in.requests |= extra_req;
    in.elapsed_ticks = elapsed;
    uint64_t now_tick = x->tick + elapsed;
    in.cmd_tick = (uint8_t)period_ends;

    rt_request rq;
    int have_rq = take_request(x, &rq);
    if (have_rq) {
        in.requests |= req_bit(rq.command);
        if (rq.command == RT_CMD_PERIOD) in.period_ns = (uint64_t)(rq.value * 1e9 + 0.5);
        if (rq.command == RT_CMD_SWAP_TABLE) in.table = &g_tables[rq.table_slot].table;
        if (rq.command == RT_CMD_RESUME && x->rt_faults) {
            in.requests &= ~VSA_REQ_RESUME; /* the runtime's own fault needs a FAULT_RESET first */
            answer(x, &rq, 0, "a fault is latched (send FAULT_RESET first)");
            have_rq = 0;
        }
        if (rq.command == RT_CMD_FAULT_RESET) reset_runtime_faults(x);
    }
    bus_requests(x, &in);

    vsa_exec_step(&x->ex, &in, &x->out);
    x->tick = now_tick;

    if (have_rq) conclude_request(x, &rq, &in);
    conclude_start(x);
    report_step(x, core_mode);
    if (period_ends) {
        vx_can_io_send_targets(&x->io, x->tick, &x->out, x->reset_pending);
        /* these targets take effect at the next SYNC */
        x->cmd_seq_at_sync[(uint8_t)(x->io.m.sync_sent + 1u)] = x->out.cmd_seq;
    }
    vx_snapshot(x);
}

int vx_loop_run(vsaexec *x, const char **end_reason_out)
{
    const vx_options *o = &x->o;
    vx_stats *st = &x->st;
    const int64_t tick_ns = x->cfg.tick_ns;
    struct timespec now_ts;
    clock_gettime(CLOCK_MONOTONIC, &now_ts);
    int64_t t0 = ts_ns(&now_ts), deadline = t0 + tick_ns, prev_wake = 0, prev_work = 0;
    int64_t end_ns = o->duration_s >= 0 ? t0 + (int64_t)(o->duration_s * 1e9) : INT64_MAX;
    int started = 0, stop_requested = 0, signal_seen = 0, exit_code = VX_EXIT_OK, stopping_for_exit = 0;
    int64_t signal_deadline = 0, hold_since = 0;
    int reached_run = 0;
    const char *end_reason = "running";
    x->run_started = 1;
    vsa_rt_in_loop = 1;
    for (;;) {
        struct timespec d = ns_ts(deadline);
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &d, NULL) == EINTR && !g_signals) {}
        clock_gettime(CLOCK_MONOTONIC, &now_ts);
        int64_t now = ts_ns(&now_ts);
        int64_t late = now - deadline;
        vx_hist_add(st->late_hist, &st->late_n, &st->late_max_ns, late);
        if (prev_wake) vx_hist_add(st->perr_hist, &st->perr_n, &st->perr_max_ns, (now - prev_wake) - tick_ns);
        prev_wake = now;
        /* Overrun policy (loop.h): one core call whatever was missed; the phase slips by the
         * missed ticks and the schedule keeps its grid, so no command step follows a stall. */
        uint64_t missed = late > 0 ? (uint64_t)(late / tick_ns) : 0;
        if (missed) {
            vx_stats_overrun(st, now, late, prev_work, missed);
            st->overruns += missed;
            if (missed > UINT32_MAX - 1) missed = UINT32_MAX - 1;
        }
        deadline += (int64_t)missed * tick_ns;
        /* SYNC first thing after waking when this call ends a command period: the
         * drives sample at it (executor/protocol/PROTOCOL.md "Timing") */
        uint32_t elapsed = (uint32_t)missed + 1u;
        int period_ends = vx_can_io_period_ends(&x->io, x->tick, elapsed);
        if (period_ends) vx_can_io_send_sync(&x->io, x->tick);

        uint32_t extra = 0;
        if (!started && !o->wait_start) {
            extra |= VSA_REQ_START;
            started = 1;
        }
        if (g_signals && !signal_seen) {
            signal_seen = 1;
            signal_deadline = now + 3000000000LL;
            end_reason = "signal";
            extra |= VSA_REQ_STOP_NOW;
            stopping_for_exit = 1;
            if (x->out.faults) exit_code = VX_EXIT_FAULT;
        }
        if (o->cycles > 0 && !stop_requested && x->out.mode == VSA_MODE_RUN &&
            vsa_exec_stop_boundary(&x->ex) >= (uint64_t)o->cycles) {
            /* the core's STOP stands exactly at u = 0 of that boundary (vsa_exec.h) */
            extra |= VSA_REQ_STOP;
            stop_requested = 1;
        }
        tick(x, elapsed, period_ends, extra);
        clock_gettime(CLOCK_MONOTONIC, &now_ts);
        prev_work = ts_ns(&now_ts) - now;
        if (prev_work > st->work_max_ns) st->work_max_ns = prev_work;

        /* ends */
        if (!o->wait_start && started && x->out.mode == VSA_MODE_IDLE && !stopping_for_exit &&
            (x->out.rejected & VSA_REQ_START)) {
            char why[RT_EVENT_MAX];
            start_refusal(x, why, sizeof why);
            fprintf(stderr, "vsaexec: refusing to start: %s\n", why);
            exit_code = VX_EXIT_START;
            end_reason = x->out.faults & VSA_FAULT_START_TIMEOUT ? "start_timeout" : "start_refused";
            break;
        }
        if (stopping_for_exit && (x->out.mode == VSA_MODE_IDLE || x->out.mode == VSA_MODE_STOPPED)) break;
        if (signal_seen && (g_signals > 1 || now > signal_deadline)) break;
        if (stop_requested && x->out.mode == VSA_MODE_STOPPED) {
            end_reason = "cycles_done";
            break;
        }
        if (x->out.mode == VSA_MODE_RUN) reached_run = 1;
        int stopped_by_fault = x->out.mode == VSA_MODE_HOLD || x->out.mode == VSA_MODE_QUICK_STOP;
        if (o->cycles > 0 && stopped_by_fault && !hold_since) hold_since = now;
        if (o->cycles > 0 && hold_since && now - hold_since > 500000000LL) {
            end_reason = "hold"; /* a bounded run that cannot complete */
            exit_code = VX_EXIT_FAULT;
            break;
        }
        if (now >= end_ns) {
            end_reason = "duration";
            if (x->out.faults) exit_code = VX_EXIT_FAULT;
            break;
        }
        deadline += tick_ns;
    }
    vsa_rt_in_loop = 0;
    if (!strcmp(end_reason, "cycles_done") && x->out.faults) exit_code = VX_EXIT_FAULT;
    if ((o->cycles > 0 || o->duration_s >= 0) && !reached_run && exit_code == VX_EXIT_OK && !signal_seen) {
        exit_code = VX_EXIT_FAULT; /* a bounded run that never reached RUN */
        if (!strcmp(end_reason, "duration")) end_reason = "duration_not_run";
    }
    if ((x->out.mode == VSA_MODE_HOLD || x->out.mode == VSA_MODE_QUICK_STOP) && exit_code == VX_EXIT_OK)
        exit_code = VX_EXIT_FAULT;
    *end_reason_out = end_reason;
    return exit_code;
}
