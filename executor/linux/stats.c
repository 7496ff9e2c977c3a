/* stats.c -- timing statistics, the LCM state snapshot and the exit summary; see stats.h. */
#include "stats.h"

#include <string.h>
#include <time.h>

#include "../canopen/co_busload.h"
#include "../canopen/co_names.h"
#include "vsaexec_ctx.h"

void vx_hist_add(uint32_t *h, uint64_t *n, int64_t *mx, int64_t v_ns)
{
    if (v_ns < 0) v_ns = -v_ns;
    int64_t us = v_ns / 1000;
    h[us > VX_HIST_US ? VX_HIST_US : us]++;
    (*n)++;
    if (v_ns > *mx) *mx = v_ns;
}

double vx_hist_pct(const uint32_t *h, uint64_t n, double p)
{
    if (!n) return 0;
    uint64_t want = (uint64_t)(p * (double)n + 0.999999), acc = 0;
    if (want < 1) want = 1;
    for (int i = 0; i <= VX_HIST_US; ++i) {
        acc += h[i];
        if (acc >= want) return (double)i;
    }
    return VX_HIST_US;
}

void vx_stats_overrun(vx_stats *st, int64_t wake_ns, int64_t late_ns, int64_t prev_work_ns, uint64_t missed)
{
    if (st->overrun_events < VX_OVERRUN_LOG) {
        vx_overrun_rec *r = &st->overrun_log[st->overrun_events];
        r->wake_ns = wake_ns;
        r->late_us = (int32_t)(late_ns / 1000);
        r->prev_work_us = (int32_t)(prev_work_ns / 1000);
        r->missed = (uint32_t)missed;
    }
    st->overrun_events++;
}

int vx_stats_write_overruns(const vx_stats *st, const char *path)
{
    FILE *f = fopen(path, "w");
    if (!f) return -1;
    fprintf(f, "wake_ns,late_us,prev_work_us,missed\n");
    uint32_t n = st->overrun_events < VX_OVERRUN_LOG ? st->overrun_events : VX_OVERRUN_LOG;
    for (uint32_t i = 0; i < n; ++i)
        fprintf(f, "%lld,%d,%d,%u\n", (long long)st->overrun_log[i].wake_ns, st->overrun_log[i].late_us,
                st->overrun_log[i].prev_work_us, st->overrun_log[i].missed);
    return fclose(f) ? -1 : 0;
}

static int8_t pub_mode(uint8_t core_mode)
{
    switch (core_mode) {
    case VSA_MODE_IDLE: return RT_MODE_READY;
    case VSA_MODE_WAIT_FEEDBACK: return RT_MODE_WAIT_FEEDBACK;
    case VSA_MODE_RAMP: return RT_MODE_RAMP_IN;
    case VSA_MODE_RUN: return RT_MODE_RUN;
    case VSA_MODE_STOPPING: return RT_MODE_STOPPING;
    case VSA_MODE_STOPPED: return RT_MODE_STOPPED;
    case VSA_MODE_HOLD: return RT_MODE_HOLD;
    case VSA_MODE_QUICK_STOP: return RT_MODE_QUICK_STOP;
    default: return RT_MODE_FAULT;
    }
}

/* The published fault bits (lcmtypes/exec_state_t.lcm FAULT_*) of the core's and the runtime's faults. */
static int32_t pub_faults(const vsaexec *x, uint32_t core)
{
    int32_t f = (int32_t)x->rt_faults;
    if (core & VSA_FAULT_WATCHDOG) f |= RT_FAULT_FEEDBACK_TIMEOUT;
    if (core & VSA_FAULT_JOINT) f |= RT_FAULT_JOINT_FAULT;
    if (core & (VSA_FAULT_POS_LIMIT | VSA_FAULT_SPEED_LIMIT | VSA_FAULT_STEP)) f |= RT_FAULT_LIMIT;
    if (core & VSA_FAULT_FOLLOWING) f |= RT_FAULT_TRACKING;
    if (core & VSA_FAULT_MEAS_RANGE) f |= RT_FAULT_FEEDBACK_RANGE;
    if (core & VSA_FAULT_OVERRUN) f |= RT_FAULT_OVERRUN;
    if (core & VSA_FAULT_START_TIMEOUT) f |= RT_FAULT_START_TIMEOUT;
    /* an operator hold is no fault of the core's; LCM shows it while it lasts */
    if (x->operator_hold && (x->out.mode == VSA_MODE_HOLD || x->out.mode == VSA_MODE_QUICK_STOP))
        f |= RT_FAULT_HOLD_REQUEST;
    return f;
}

void vx_snapshot(vsaexec *x)
{
    rt_snapshot *s = rt_snap_buf_back(&x->snap);
    const vsa_exec_output *o = &x->out;
    const vx_can_io *io = &x->io;
    struct timespec t;
    clock_gettime(CLOCK_REALTIME, &t);
    s->utime = ((int64_t)t.tv_sec * 1000000000LL + t.tv_nsec) / 1000;
    s->tick = x->tick;
    s->rate_hz = (int32_t)x->o.rate_hz;
    s->mode = x->run_started ? pub_mode(o->mode) : RT_MODE_INIT;
    s->stop_kind = (int8_t)o->stop;
    s->phase = vx_phase_u(o);
    s->cycle = o->cycles;
    s->period_s = o->rate > 0 ? 1.0 / o->rate : 0.0;
    s->period_target_s = (double)x->ex.run_period_ns * 1e-9;
    for (int c = 0; c < 6; ++c) {
        s->cmd_pos[c] = vsa_pos_to_rad(o->pos[c]);
        s->cmd_vel[c] = vsa_pos_to_rad(o->vel[c]);
        s->meas_pos[c] = io->meas[c];
        s->track_err[c] = vsa_pos_to_rad(o->follow_err[c]);
        s->follow_window[c] = x->ex.follow_window[c] < 0 ? -1.0 : vsa_pos_to_rad(x->ex.follow_window[c]);
    }
    s->max_abs_track_err = x->max_abs_track_err;
    s->overruns = x->st.overruns;
    s->slipped_ticks = x->ex.diag.slipped_ticks;
    s->max_late_us = (int32_t)(x->st.late_max_ns / 1000);
    s->fault_bits = pub_faults(x, o->faults);
    for (unsigned j = 0; j < 3; ++j) {
        const co_master_node *d = &io->m.node[j];
        s->joint_state[j] = vx_can_io_joint_summary(io, j);
        s->joint_faults[j] = (int16_t)d->faults;
        s->node_id[j] = (int8_t)d->id;
        s->nmt_state[j] = d->nmt == CO_MASTER_NMT_UNKNOWN ? (int8_t)-1 : (int8_t)d->nmt;
        s->emcy_code[j] = d->emcy.code;
        s->emcy_register[j] = d->emcy.reg;
        for (unsigned a = 0; a < 2; ++a) {
            s->axis_state[j + 3 * a] = (int8_t)d->state[a];
            s->statusword[j + 3 * a] = d->statusword[a];
        }
        s->fb_tick[j] = io->fb_tick[j];
        s->fb_seq[j] = (uint8_t)io->fb_sync[j];
    }
    s->can_rx_other_master = io->rx_other_master;
    s->can_rx_duplicate = io->rx_duplicate;
    memcpy(s->fb_pos, io->fb_pos, sizeof s->fb_pos);
    s->can_tx = io->tx;
    s->can_tx_fail = io->tx_fail;
    s->can_rx = io->rx;
    s->can_rx_stale = io->rx_stale;
    s->can_rx_bad = vx_can_io_rx_bad(io);
    s->can_rx_foreign = io->rx_foreign;
    s->can_err_frames = io->err_frames;
    s->ctrl_accepted = x->ctrl_accepted;
    s->ctrl_rejected = x->ctrl_rejected;
    memcpy(s->last_event, x->ev.last, sizeof s->last_event);
    s->last_event_ns = x->ev.last_ns;
    s->table_crc = x->ex.table ? x->ex.table->crc : 0;
    s->table_swaps = x->ex.diag.table_swaps;
    s->table_swaps_refused = x->swaps_refused;
    s->cmd_tick = io->cmd_tick;
    s->seq = (uint8_t)io->m.sync_sent;
    s->req_bits = io->req_bits;
    memcpy(s->sent_pos, io->sent_pos, sizeof s->sent_pos);
    memcpy(s->sent_vel, io->sent_vel, sizeof s->sent_vel);
    rt_snap_buf_publish(&x->snap);
}

void vx_print_summary(const vsaexec *x, FILE *f, int exit_code, const char *end_reason, uint64_t bridge_rejected,
                      uint64_t bridge_swaps_refused, int use_lcm)
{
    const vx_stats *st = &x->st;
    const vx_can_io *io = &x->io;
    char fnames[160], nodes[160] = "";
    int32_t pf = pub_faults(x, x->out.faults);
    vsa_fault_names(x->out.faults, fnames, sizeof fnames);
    /* per drive: NMT state, the last EMCY code, the master's fault causes */
    size_t w = 0;
    for (unsigned j = 0; j < 3 && w < sizeof nodes; ++j) {
        const co_master_node *d = &io->m.node[j];
        w += (size_t)snprintf(nodes + w, sizeof nodes - w, "%s%u:%s:0x%04x:0x%x", j ? "," : "", d->id,
                              d->nmt == CO_MASTER_NMT_UNKNOWN ? "NONE" : co_nmt_state_name(d->nmt), d->emcy.code,
                              d->faults);
    }
    /* the loop bus's losses per peer slot, "slot:count" where any, and their sum */
    char lost[VSA_CAN_LOOP_SLOTS * 24] = "none";
    unsigned long long lost_sum = 0;
    w = 0;
    for (unsigned k = 0; k < VSA_CAN_LOOP_SLOTS; ++k) {
        const unsigned long long n = io->can.tx_peer_full[k];
        lost_sum += n;
        if (n && w < sizeof lost) w += (size_t)snprintf(lost + w, sizeof lost - w, "%s%u:%llu", w ? "," : "", k, n);
    }
    co_bus_plan plan;
    vx_can_io_bus_plan(&x->o, &plan);
    fprintf(f,
            "vsaexec: summary exit=%d end=%s mode=%s stop=%s ticks=%llu cycles=%llu phase=%.6f overruns=%llu "
            "overrun_events=%u slipped_ticks=%llu max_slip=%u quick_stops=%u freezes=%u work_max_us=%.0f "
            "late_p50_us=%.0f late_p99_us=%.0f late_max_us=%.0f period_err_p50_us=%.0f period_err_p99_us=%.0f "
            "period_err_max_us=%.0f cycles_equiv=%.4f max_track_err=%.6g faults=0x%x core_faults=%s can_tx=%llu "
            "can_tx_fail=%llu can_rx=%llu rx_stale=%llu rx_bad=%llu rx_foreign=%llu rx_filtered=%llu rx_duplicate=%llu "
            "err_frames=%llu ctrl_accepted=%llu ctrl_rejected=%llu swaps=%llu swaps_refused=%llu bus_load=%.4f "
            "syncs=%u rx_other_master=%llu echo_lost=%llu peer_lost=%llu peer_lost_slots=%s tx_dropped=%llu nodes=%s run_id=%lld\n",
            exit_code, end_reason, vsa_mode_name(x->out.mode), vsa_stop_name(x->out.stop), (unsigned long long)x->tick,
            (unsigned long long)x->out.cycles, vx_phase_u(&x->out), (unsigned long long)st->overruns,
            st->overrun_events, (unsigned long long)x->ex.diag.slipped_ticks, x->ex.diag.max_slip,
            x->ex.diag.quick_stops, x->ex.diag.freezes, (double)st->work_max_ns / 1000, vx_hist_pct(st->late_hist, st->late_n, 0.5),
            vx_hist_pct(st->late_hist, st->late_n, 0.99), (double)st->late_max_ns / 1000,
            vx_hist_pct(st->perr_hist, st->perr_n, 0.5), vx_hist_pct(st->perr_hist, st->perr_n, 0.99),
            (double)st->perr_max_ns / 1000, (double)x->out.cycles + vx_phase_u(&x->out), x->max_abs_track_err, (unsigned)pf,
            x->out.faults ? fnames : "none", (unsigned long long)io->tx, (unsigned long long)io->tx_fail,
            (unsigned long long)io->rx, (unsigned long long)io->rx_stale, (unsigned long long)vx_can_io_rx_bad(io),
            (unsigned long long)io->rx_foreign, (unsigned long long)io->can.rx_filtered,
            (unsigned long long)io->rx_duplicate, (unsigned long long)io->err_frames,
            (unsigned long long)x->ctrl_accepted,
            (unsigned long long)(x->ctrl_rejected + (use_lcm ? bridge_rejected : 0)),
            (unsigned long long)x->ex.diag.table_swaps,
            (unsigned long long)(x->swaps_refused + (use_lcm ? bridge_swaps_refused : 0)),
            co_bus_load(&plan, 1000000u, NULL), io->m.sync_sent, (unsigned long long)io->rx_other_master,
            (unsigned long long)io->can.tx_echo_lost, lost_sum, lost,
            (unsigned long long)io->tx_dropped, nodes, (long long)x->run_id);
    fflush(f);
}
