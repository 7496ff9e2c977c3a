/* loop.c -- vsaexec's fixed-step loop; see loop.h. */
#define _GNU_SOURCE
#include "loop.h"

#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "../core/vsa_interp.h"
#include "lcm_bridge.h"

#define ENABLE_TIMEOUT_PERIODS 25u
#define RESUME_TIMEOUT_PERIODS 100u
/* Sends failing this many command periods in a row (ENOBUFS: the TX queue is
 * full because the bus does not take frames) hold the arm: well before the
 * watchdog (50 ticks = 25 periods by default), so the cause is named. */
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

/* The runtime fault bits (RT_FAULT_*) of the master's fault causes of a drive
 * (co_master.h CO_MF_*); an axis in Fault is the core's JOINT fault. */
static uint32_t rt_bits_of_node(uint32_t nf)
{
    return ((nf & CO_MF_NMT) ? RT_FAULT_NMT_STATE : 0u) | ((nf & CO_MF_HEARTBEAT) ? RT_FAULT_HEARTBEAT : 0u) |
           ((nf & CO_MF_EMCY) ? RT_FAULT_EMCY : 0u) | ((nf & (CO_MF_CONFIG | CO_MF_BOOT)) ? RT_FAULT_SDO_CONFIG : 0u);
}

/* The drives' faults and enable state into the core's input (fault_mask): any
 * fault cause of a drive is a joint fault (hold), its cause latched in rt_faults. */
static void supervise_joints(vsaexec *x, int do_io, vsa_exec_input *in)
{
    uint8_t core_mode = x->ex.mode;
    int enable_expected = core_mode == VSA_MODE_RAMP || core_mode == VSA_MODE_RUN ||
                          core_mode == VSA_MODE_STOPPING || core_mode == VSA_MODE_STOPPED;
    for (unsigned j = 0; j < 3; ++j) {
        uint32_t nf = vx_can_io_node_faults(&x->io, j);
        if (nf) {
            in->fault_mask |= (uint8_t)(1u << j);
            x->rt_faults |= rt_bits_of_node(nf);
        }
        if (!x->io.have_fb[j]) continue;
        if (do_io && (in->fresh_mask & (1u << j))) {
            if (enable_expected && !vx_can_io_joint_enabled(&x->io, j)) {
                if (++x->not_enabled[j] == ENABLE_TIMEOUT_PERIODS)
                    vx_event(&x->ev, "joint %u does not enable (%s / %s)", j + 1,
                             co402_state_name((co402_state)x->io.m.node[j].state[0]),
                             co402_state_name((co402_state)x->io.m.node[j].state[1]));
            } else {
                x->not_enabled[j] = 0;
            }
        }
        if (x->not_enabled[j] >= ENABLE_TIMEOUT_PERIODS) in->fault_mask |= (uint8_t)(1u << j);
    }
}

/* The runtime's own faults: bus-off, sends failing, a duplicated node. Each holds
 * until a RESUME clears it: asked for on every tick until the core holds, so one
 * refused where there is nothing to hold yet (WAIT_FEEDBACK) holds on the core's
 * first active tick. */
static void supervise_bus(vsaexec *x, int busoff, vsa_exec_input *in)
{
    vx_can_io *io = &x->io;
    if (busoff && !(x->rt_faults & RT_FAULT_CAN_BUS)) {
        x->rt_faults |= RT_FAULT_CAN_BUS;
        vx_event(&x->ev, "CAN bus-off reported: hold at tick %llu", (unsigned long long)x->tick);
    }
    if (io->tx_fail_run >= TX_FAIL_HOLD_PERIODS * 4 && !(x->rt_faults & RT_FAULT_CAN_BUS)) {
        x->rt_faults |= RT_FAULT_CAN_BUS;
        vx_event(&x->ev, "CAN transmission failing (%u frames in a row since tick %llu: %s): hold at tick %llu",
                 io->tx_fail_run, (unsigned long long)io->tx_fail_since,
                 io->tx_last_err == ENOBUFS ? "ENOBUFS, TX queue full" : strerror(io->tx_last_err),
                 (unsigned long long)x->tick);
    }
    unsigned dups = vx_can_io_dup_periods(io);
    if (dups >= DUP_HOLD_PERIODS && !(x->rt_faults & RT_FAULT_DUPLICATE_NODE)) {
        x->rt_faults |= RT_FAULT_DUPLICATE_NODE;
        vx_event(&x->ev, "duplicated node: %s in %u of the last 16 command periods: hold at tick %llu",
                 vx_can_io_dup_kind(io), dups, (unsigned long long)x->tick);
    }
    if ((x->rt_faults & (RT_FAULT_CAN_BUS | RT_FAULT_DUPLICATE_NODE)) && x->ex.mode != VSA_MODE_HOLD)
        in->requests |= VSA_REQ_HOLD;
}

/* At most one control request per tick; a RESUME with drives faulted or not
 * enabled first resets their faults (vx_can_io_send_targets) and enables them,
 * and is passed on once every drive is fault-free and enabled. */
static int take_request(vsaexec *x, int do_io, rt_request *rq)
{
    if (x->resume_pending) {
        if (vx_can_io_ready(&x->io)) {
            *rq = x->resume_req;
            x->resume_pending = 0;
            for (unsigned j = 0; j < 3; ++j) x->not_enabled[j] = 0;
            return 1;
        }
        if (++x->resume_wait > RESUME_TIMEOUT_PERIODS * x->io.ticks_per_cmd) {
            x->resume_pending = 0;
            answer(x, &x->resume_req, 0, "a drive stays faulted or does not enable after the fault reset");
        }
        return 0;
    }
    if (!do_io || !rt_req_ring_pop(&x->req, rq)) return 0;
    if (rq->command == RT_CMD_RESUME && !vx_can_io_ready(&x->io) && x->ex.mode == VSA_MODE_HOLD) {
        x->resume_pending = 1; /* reset and enable the drives first (vx_can_io_send_targets) */
        x->resume_req = *rq;
        x->resume_wait = 0;
        return 0;
    }
    return 1;
}

/* Answer the request the core just saw, with its verdict. */
static void conclude_request(vsaexec *x, const rt_request *rq, const vsa_exec_input *in)
{
    const vsa_exec_output *o = &x->out;
    uint32_t bit = req_bit(rq->command);
    char why[RT_EVENT_MAX];
    int ok = (o->accepted & bit) && !(o->rejected & bit);
    snprintf(why, sizeof why, "%s", vsa_exec_strerror(o->reject_reason));
    if (rq->command == RT_CMD_SWAP_TABLE) {
        if (!ok) {
            int ch = -1;
            if (o->reject_reason == VSA_EXEC_ERR_TABLE_INCOMPATIBLE &&
                !vsa_table_compatible(x->ex.table, in->table, x->cfg.swap_pos_tol, x->cfg.swap_slope_tol, &ch) &&
                ch >= 0)
                snprintf(why, sizeof why, "%s (channel phi%d at u = 0)", vsa_exec_strerror(o->reject_reason), ch + 1);
            atomic_store(&g_tables[rq->table_slot].state, TS_FREE);
            x->swaps_refused++;
            vx_event(&x->ev, "table swap refused: %s", why);
        } else {
            vx_event(&x->ev, "table swap accepted (CRC 0x%08x), switching at the cycle boundary", in->table->crc);
        }
        reconcile_tables(x);
    } else if (ok && (rq->command == RT_CMD_RESUME || rq->command == RT_CMD_START)) {
        x->rt_faults = 0;
        x->operator_hold = 0;
        x->max_abs_track_err = 0;
    } else if (ok && rq->command == RT_CMD_HOLD) {
        x->operator_hold = 1;
    }
    if (!ok && rq->command != RT_CMD_SWAP_TABLE) vx_event(&x->ev, "control command %d refused: %s", rq->command, why);
    else if (ok && rq->command == RT_CMD_PERIOD) vx_event(&x->ev, "period -> %.6g s", rq->value);
    answer(x, rq, ok, why);
}

/* Events for what the core's step changed: stale feedback, a table swapped, a mode change. */
static void report_step(vsaexec *x, uint8_t core_mode)
{
    const vsa_exec_output *o = &x->out;
    /* A watchdog trip while feedback keeps arriving, only too old: say so (FAULT_STALE). */
    if ((o->faults & VSA_FAULT_WATCHDOG) && !(x->rt_faults & RT_FAULT_STALE) && x->io.last_stale_tick &&
        x->tick - x->io.last_stale_tick <= 2u * x->cfg.watchdog_ticks) {
        x->rt_faults |= RT_FAULT_STALE;
        vx_event(&x->ev, "feedback arrives but cannot be matched to a SYNC (stale): lost or delayed frames");
    }
    if (o->table_swapped) {
        reconcile_tables(x);
        vx_event(&x->ev, "table swapped at the cycle boundary (CRC 0x%08x)", x->ex.table->crc);
    }
    if (o->mode != core_mode) {
        /* the runtime's own holds go through the core's HOLD request: name their cause instead */
        char fb[160];
        uint32_t core_f = x->operator_hold ? o->faults : (o->faults & ~VSA_FAULT_HOLD_REQUEST);
        vsa_fault_names(core_f, fb, sizeof fb);
        static const struct { uint32_t bit; const char *name; } rtn[] = {
            {RT_FAULT_CAN_BUS, "CAN_BUS"}, {RT_FAULT_STALE, "STALE"}, {RT_FAULT_DUPLICATE_NODE, "DUPLICATE_NODE"},
            {RT_FAULT_NMT_STATE, "NMT_STATE"}, {RT_FAULT_HEARTBEAT, "HEARTBEAT"}, {RT_FAULT_EMCY, "EMCY"},
            {RT_FAULT_SDO_CONFIG, "SDO_CONFIG"}};
        for (unsigned k = 0; k < sizeof rtn / sizeof rtn[0]; ++k)
            if (x->rt_faults & rtn[k].bit)
                snprintf(fb + strlen(fb), sizeof fb - strlen(fb), "%s%s", fb[0] ? "|" : "", rtn[k].name);
        vx_event(&x->ev, "mode %s -> %s%s%s", vsa_mode_name(core_mode), vsa_mode_name(o->mode), fb[0] ? " faults " : "",
                 fb);
    }
    if (o->mode == VSA_MODE_RUN && o->cycles >= 1) {
        for (int c = 0; c < 6; ++c) {
            double e = x->io.meas[c] - o->pos[c];
            if (e < 0) e = -e;
            if (e > x->max_abs_track_err) x->max_abs_track_err = e;
        }
    }
}

/* One loop tick. extra_req: requests from the runtime itself (autostart, bounded stop, signals). */
static void tick(vsaexec *x, int do_io, uint32_t extra_req)
{
    vsa_exec_input in;
    memset(&in, 0, sizeof in);
    int busoff = 0;
    if (do_io) vx_can_io_receive(&x->io, x->tick, &in, &busoff);
    memcpy(in.meas, x->io.meas, sizeof in.meas);
    for (int c = 0; c < 6; ++c)
        if (!x->io.meas_init[c]) in.meas[c] = 0.0;
    uint8_t core_mode = x->ex.mode;
    supervise_joints(x, do_io, &in);
    supervise_bus(x, busoff, &in);
    in.requests |= extra_req;

    rt_request rq;
    int have_rq = take_request(x, do_io, &rq);
    if (have_rq) {
        in.requests |= req_bit(rq.command);
        if (rq.command == RT_CMD_PERIOD) in.period_ns = (uint64_t)(rq.value * 1e9 + 0.5);
        if (rq.command == RT_CMD_SWAP_TABLE) in.table = &g_tables[rq.table_slot].table;
    }

    vsa_exec_step(&x->ex, &in, &x->out);
    x->tick++;

    if (have_rq) conclude_request(x, &rq, &in);
    report_step(x, core_mode);
    if (do_io && (x->tick % x->io.ticks_per_cmd) == 0) vx_can_io_send_targets(&x->io, x->tick, &x->out, x->resume_pending);
    vx_snapshot(x);
}

/* Log once, after 1 s in WAIT_FEEDBACK, which joints have not sent fresh feedback. */
static void report_waiting(vsaexec *x)
{
    char who[16] = "";
    for (unsigned j = 0; j < 3; ++j)
        if (x->ex.fb_age[j] > x->cfg.watchdog_ticks || !(x->ex.fb_seen & (1u << j)))
            snprintf(who + strlen(who), sizeof who - strlen(who), "%s%u", who[0] ? "," : "", j + 1);
    vx_event(&x->ev, "still waiting for fresh feedback from joint(s) %s after 1 s (stale frames so far: %llu)",
             who[0] ? who : "?", (unsigned long long)x->io.rx_stale);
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
    int64_t signal_deadline = 0, hold_since = 0, wait_since = 0;
    int reached_run = 0, wait_reported = 0;
    const char *end_reason = "running";
    x->run_started = 1;
    vsa_rt_in_loop = 1;
    for (;;) {
        struct timespec d = ns_ts(deadline);
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &d, NULL) == EINTR && !g_signals) {}
        clock_gettime(CLOCK_MONOTONIC, &now_ts);
        int64_t now = ts_ns(&now_ts);
        int64_t late = now - deadline;
        uint64_t missed = late > 0 ? (uint64_t)(late / tick_ns) : 0;
        /* SYNC first thing after waking, when the I/O tick below ends a command period
         * (the catch-up ticks have no I/O): the drives sample at it (PROTOCOL.md "Timing") */
        if (vx_can_io_sync_due(&x->io, x->tick + (missed > 1000 ? 0 : missed))) vx_can_io_send_sync(&x->io, x->tick);
        vx_hist_add(st->late_hist, &st->late_n, &st->late_max_ns, late);
        if (prev_wake) vx_hist_add(st->perr_hist, &st->perr_n, &st->perr_max_ns, (now - prev_wake) - tick_ns);
        prev_wake = now;
        if (missed) vx_stats_overrun(st, now, late, prev_work, missed);
        if (missed > 1000) {
            st->overruns += missed;
            st->rebases++;
            vx_event(&x->ev, "loop stalled for %lld ms: schedule re-based", (long long)(late / 1000000));
            deadline = now;
            missed = 0;
        } else if (missed) {
            st->overruns += missed;
            for (uint64_t m = 0; m < missed; ++m) tick(x, 0, 0); /* catch up: phase stays on the clock */
            deadline += (int64_t)missed * tick_ns;
        }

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
        tick(x, 1, extra);
        clock_gettime(CLOCK_MONOTONIC, &now_ts);
        prev_work = ts_ns(&now_ts) - now;
        if (prev_work > st->work_max_ns) st->work_max_ns = prev_work;

        /* ends */
        if (extra & VSA_REQ_START && (x->out.rejected & VSA_REQ_START)) {
            fprintf(stderr, "vsaexec: refusing to start: %s\n", vsa_exec_strerror(x->out.reject_reason));
            exit_code = VX_EXIT_START;
            end_reason = "start_refused";
            break;
        }
        if (!o->wait_start && started && x->out.mode == VSA_MODE_IDLE && !stopping_for_exit && x->tick > 1 &&
            (x->out.rejected & VSA_REQ_START)) {
            fprintf(stderr, "vsaexec: refusing to start: %s\n", vsa_exec_strerror(x->out.reject_reason));
            exit_code = VX_EXIT_START;
            end_reason = "start_refused";
            break;
        }
        if (stopping_for_exit && (x->out.mode == VSA_MODE_IDLE || x->out.mode == VSA_MODE_STOPPED)) break;
        if (signal_seen && (g_signals > 1 || now > signal_deadline)) break;
        if (stop_requested && x->out.mode == VSA_MODE_STOPPED) {
            end_reason = "cycles_done";
            break;
        }
        if (x->out.mode == VSA_MODE_RUN) reached_run = 1;
        if (o->cycles > 0 && x->out.mode == VSA_MODE_HOLD && !hold_since) hold_since = now;
        if (o->cycles > 0 && hold_since && now - hold_since > 500000000LL) {
            end_reason = "hold"; /* a bounded run that cannot complete */
            exit_code = VX_EXIT_FAULT;
            break;
        }
        if (x->out.mode == VSA_MODE_WAIT_FEEDBACK) {
            if (!wait_since) wait_since = now;
            if (now - wait_since > 1000000000LL && !wait_reported) {
                report_waiting(x);
                wait_reported = 1;
            }
        } else {
            wait_since = 0;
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
    if (x->out.mode == VSA_MODE_HOLD && exit_code == VX_EXIT_OK) exit_code = VX_EXIT_FAULT;
    *end_reason_out = end_reason;
    return exit_code;
}
