/*
 * vsaexec -- the Linux runtime of the executor (spec SYSTEM.md "Executor", "CAN",
 * "LCM"): plays a lookup table over CANopen to the three joint drives (CiA 402,
 * cyclic synchronous position; executor/protocol/PROTOCOL.md), as their NMT
 * master and SYNC producer.
 *
 *   main thread (SCHED_FIFO when permitted): the fixed-step loop (loop.c) that
 *     drives the portable core (executor/core/vsa_exec.h) and the bus (can_io.c).
 *   LCM thread (lcm_bridge.c): publishes state, takes control messages.
 *   log thread (events.c): prints the loop's events to stderr.
 *
 * This file only sets up and tears down: options (options.c), the table, the
 * core's configuration, the run id, CAN, LCM, the drives' start (can_io.c);
 * then the loop; then the summary (stats.c). All state is one vsaexec context (vsaexec_ctx.h) passed to each part.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/random.h>
#include <time.h>
#include <unistd.h>

#include "../canopen/co_busload.h"
#include "lcm_bridge.h"
#include "loop.h"
#include "vsaexec_ctx.h"

static vsaexec X;

/* --bus-load: the worst-case load of the PDO plan (co_busload; the DBC gives the
 * same figure, tests/canopen/test_dbc.py), part by part. */
static int print_bus_load(const vx_options *o)
{
    co_bus_plan p;
    co_bus_parts x;
    vx_can_io_bus_plan(o, &p);
    double load = co_bus_load(&p, 1000000u, &x);
    printf("bus load (worst case 55+10n bits per frame, 1 Mbit/s; executor/protocol/PROTOCOL.md \"Bus load\"), "
           "%u drives of %u axes, SYNC at %u Hz:\n", p.nodes, p.axes, p.sync_hz);
    printf("  SYNC %.0f, RPDO1 targets %.0f, RPDO3 velocity offsets %.0f (%s), TPDO1 positions %.0f,\n"
           "  TPDO2 statuswords %.0f (on change, inhibit %u ms), RPDO2 controlwords %.0f (at most every %u ms),\n"
           "  EMCY %.0f (inhibit %u ms), heartbeats %.0f (every %u ms) bit/s\n",
           x.sync, x.rpdo_target, x.rpdo_velocity, p.velocity_offset ? "on" : "off: over 60 % with it", x.tpdo_position,
           x.tpdo_status, p.status_inhibit_ms, x.rpdo_control, p.control_inhibit_ms, x.emcy, p.emcy_inhibit_ms,
           x.heartbeat, p.hb_ms);
    printf("  total %.0f bit/s = %.2f %%; highest command rate at 60 %%: %u Hz\n", x.total, 100 * load,
           co_bus_max_rate(&p, 1000000u, 0.6));
    return VX_EXIT_OK;
}

/* The core's configuration from the options (rad and seconds to counts and
 * ticks, vsa_units.h); refuses a period the table's speeds do not allow. */
static int configure_core(vsaexec *x, const vsa_table *tab)
{
    const vx_options *o = &x->o;
    vsa_exec_config *cfg = &x->cfg;
    vsa_exec_config_default(cfg);
    unsigned tpc = o->rate_hz / o->cmd_hz;
    cfg->tick_ns = (uint32_t)(1000000000u / o->rate_hz);
    cfg->cmd_period_ticks = tpc;
    cfg->period_ns = (uint64_t)(o->period_s * 1e9 + 0.5);
    for (int c = 0; c < 6; ++c) {
        cfg->vmax[c] = vsa_pos_from_rad(o->vmax[c]);
        cfg->amax[c] = vsa_pos_from_rad(o->amax[c]);
        cfg->following_window[c] = o->following_window > 0 ? vsa_pos_from_rad(o->following_window)
                                 : o->following_window < 0 ? -1 : 0;
    }
    cfg->meas_margin = vsa_pos_from_rad(o->meas_margin);
    cfg->watchdog_periods = o->watchdog_periods;
    if (o->watchdog_ms > 0) {
        double periods = o->watchdog_ms * 1e-3 * o->cmd_hz;
        cfg->watchdog_periods = (uint32_t)periods + ((double)(uint32_t)periods < periods ? 1u : 0u);
    }
    cfg->overrun_periods = o->overrun_periods;
    cfg->start_timeout_periods = (uint32_t)(o->start_timeout_s * o->cmd_hz + 0.5);
    if (cfg->start_timeout_periods == 0) cfg->start_timeout_periods = 1;
    int ch = -1;
    vsa_exec_status ps = vsa_exec_check_period(tab, cfg->vmax, cfg->tick_ns, cfg->period_ns, &ch);
    if (ps != VSA_EXEC_OK) {
        uint64_t minp = vsa_exec_min_period_ns(tab, cfg->vmax, cfg->tick_ns);
        fprintf(stderr, "vsaexec: refusing to start: period %.6g s: %s", o->period_s, vsa_exec_strerror(ps));
        if (ch >= 0)
            fprintf(stderr, " (channel phi%d needs %.4g rad/s, --vmax %.4g rad/s)", ch + 1,
                    tab->ch[ch].max_abs_slope / o->period_s, o->vmax[ch]);
        fprintf(stderr, "; the shortest period this table allows is %.6g s; nothing runs\n", (double)minp * 1e-9);
        return VX_EXIT_START;
    }
    vsa_exec_status is = vsa_exec_init(&x->ex, cfg, tab);
    if (is != VSA_EXEC_OK) {
        fprintf(stderr, "vsaexec: configuration refused: %s\n", vsa_exec_strerror(is));
        return VX_EXIT_USAGE;
    }
    return VX_EXIT_OK;
}

/* A random run id (never 0): control messages must carry it (README.md, LCM security). */
static int64_t make_run_id(void)
{
    int64_t id;
    /* GRND_NONBLOCK: a freshly booted VM may not have its entropy pool yet */
    if (getrandom(&id, sizeof id, GRND_NONBLOCK) != sizeof id) {
        struct timespec rt;
        clock_gettime(CLOCK_REALTIME, &rt);
        uint64_t ns = (uint64_t)rt.tv_sec * 1000000000ULL + (uint64_t)rt.tv_nsec;
        id = (int64_t)(ns * 0x9E3779B97F4A7C15ULL) ^ ((int64_t)getpid() << 17) ^ rt_now_ns();
    }
    id &= INT64_MAX;
    return id ? id : 1;
}

int main(int argc, char **argv)
{
    vsaexec *x = &X;
    vx_options *o = &x->o;
    int pr = vx_options_parse(o, argc, argv);
    if (pr == VX_OPTIONS_EXIT_OK) return VX_EXIT_OK;
    if (pr != VX_OPTIONS_RUN) return VX_EXIT_USAGE;
    if (o->bus_load_only) return print_bus_load(o);
    if (!o->table || !o->can) {
        fprintf(stderr, "vsaexec: --table and --can are required\n");
        vx_options_usage(stderr);
        return VX_EXIT_USAGE;
    }
    if (strlen(o->name) == 0 || strlen(o->name) >= RT_NAME_MAX) {
        fprintf(stderr, "vsaexec: --name must have 1..%d characters\n", RT_NAME_MAX - 1);
        return VX_EXIT_USAGE;
    }
    co_bus_plan plan;
    vx_can_io_bus_plan(o, &plan);
    double load = co_bus_load(&plan, 1000000u, NULL);
    if (load > 0.6)
        fprintf(stderr, "vsaexec: WARNING: --cmd-rate %u gives a worst-case bus load of %.1f %% at 1 Mbit/s\n",
                o->cmd_hz, 100 * load);

    /* table: validated before anything touches the bus */
    char err[512];
    int slot = ts_load(o->table, err, sizeof err);
    if (slot < 0) {
        fprintf(stderr, "vsaexec: %s; nothing runs\n", err);
        return VX_EXIT_TABLE;
    }
    atomic_store(&g_tables[slot].state, TS_ACTIVE);
    x->active_slot = slot;
    const vsa_table *tab = &g_tables[slot].table;
    int rc = configure_core(x, tab);
    if (rc != VX_EXIT_OK) return rc;
    x->run_id = make_run_id();

    co_master_config mcfg;
    const char *merr = vx_can_io_config(o, &mcfg);
    if (merr) {
        fprintf(stderr, "vsaexec: %s\n", merr);
        return VX_EXIT_USAGE;
    }
    vx_events_init(&x->ev, o->quiet);
    if (vx_can_io_open(&x->io, o->can, &mcfg, o->rate_hz / o->cmd_hz, &x->ev, err, sizeof err) < 0) {
        fprintf(stderr, "vsaexec: %s\n", err);
        return VX_EXIT_RUNTIME;
    }
    /* the core's step bound per command period, which no target a drive gets may exceed (can_io.h) */
    for (unsigned c = 0; c < 6; ++c) {
        int64_t s = (int64_t)x->ex.step_max[c] * (int64_t)x->cfg.cmd_period_ticks;
        x->io.step_cmd[c] = s > INT32_MAX ? INT32_MAX : (int32_t)s;
    }
    if (vx_rt_small_thread_stacks()) fprintf(stderr, "vsaexec: note: threads keep the default stack size\n");
    rt_snap_buf_init(&x->snap);
    rt_req_ring_init(&x->req);
    rt_res_ring_init(&x->res);
    vx_snapshot(x);
    static lcm_bridge br;
    int use_lcm = strcmp(o->lcm_url, "none") != 0;
    if (use_lcm) {
        br.url = o->lcm_url;
        br.name = o->name;
        br.run_id = x->run_id;
        br.state_rate = o->state_rate;
        br.snap = &x->snap;
        br.req = &x->req;
        br.res = &x->res;
        if (lcm_bridge_start(&br, err, sizeof err)) {
            fprintf(stderr, "vsaexec: %s\n", err);
            return VX_EXIT_RUNTIME;
        }
    }
    if (vx_events_start(&x->ev)) {
        fprintf(stderr, "vsaexec: cannot start the log thread\n");
        return VX_EXIT_RUNTIME;
    }
    vx_install_signals();

    fprintf(stderr, "vsaexec: %s: table %s (%u knots, CRC 0x%08x), period %.6g s, loop %u Hz, CANopen on %s, "
                    "nodes %u,%u,%u, SYNC at %u Hz (bus load %.1f %%), LCM %s, run_id %lld\n",
            o->name, o->table, tab->knot_count, tab->crc, o->period_s, o->rate_hz, o->can, o->nodes[0], o->nodes[1],
            o->nodes[2], o->cmd_hz, 100 * load, use_lcm ? o->lcm_url : "off", (long long)x->run_id);
    /* last, on the loop thread itself: the LCM and log threads keep the default scheduling and CPUs */
    if (vx_rt_setup(&x->rt, o, err, sizeof err)) {
        fprintf(stderr, "vsaexec: real-time set-up failed: %s; nothing runs\n", err);
        if (use_lcm) lcm_bridge_stop(&br);
        vx_events_stop(&x->ev);
        vx_can_io_close(&x->io);
        return VX_EXIT_RUNTIME;
    }
    fprintf(stderr, "vsaexec: %s\n", x->rt.summary);

    /* the drives: booted, configured (every value read back), started; then the core's START */
    const char *end_reason = "running";
    int exit_code;
    double took_ms = 0;
    if (vx_can_io_bring_up(&x->io, vx_loop_signalled, &took_ms, err, sizeof err)) {
        fprintf(stderr, "vsaexec: refusing to start: %s; nothing runs\n", err);
        end_reason = "start_refused";
        exit_code = VX_EXIT_START;
    } else {
        fprintf(stderr, "vsaexec: CANopen: %u drives configured (%u objects each, written and read back) and "
                        "OPERATIONAL in %.0f ms\n", mcfg.n_nodes, x->io.m.n_steps, took_ms);
        exit_code = vx_loop_run(x, &end_reason);
    }

    vx_can_io_send_disable(&x->io, x->tick);
    vx_rt_release(&x->rt);
    vx_snapshot(x);
    if (use_lcm) lcm_bridge_stop(&br);
    vx_events_stop(&x->ev);
    vx_print_summary(x, stdout, exit_code, end_reason, use_lcm ? atomic_load(&br.rejected) : 0,
                     use_lcm ? atomic_load(&br.swaps_refused) : 0, use_lcm);
    vx_can_io_close(&x->io);
    if (o->timing_log && vx_stats_write_overruns(&x->st, o->timing_log))
        fprintf(stderr, "vsaexec: --timing-log %s: %s\n", o->timing_log, strerror(errno));
    return exit_code;
}
