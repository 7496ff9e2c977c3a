/* vsa_exec.c -- executor state machine; see vsa_exec.h for the contract. */
#include "vsa_exec.h"

#include "vsa_interp.h"
#include "vsa_profile.h"

static int finite_(double d) { return d == d && d < 1e308 && d > -1e308; }
static double fabs_(double d) { return d < 0.0 ? -d : d; }

static unsigned popcount(uint32_t v)
{
    unsigned n = 0u;
    for (; v != 0u; v &= v - 1u) n++;
    return n;
}

/* Nearest integer for |x| < 2^62, without libm. */
static int64_t round_i64(double x)
{
    if (!(x < 4.6e18 && x > -4.6e18)) return 0;
    return (x >= 0.0) ? (int64_t)(x + 0.5) : -(int64_t)(-x + 0.5);
}

void vsa_exec_config_default(vsa_exec_config *cfg)
{
    if (cfg == NULL) return;
    cfg->tick_ns = 1000000u;
    cfg->period_ns = UINT64_C(2000000000);
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        cfg->vmax[c] = 3.0;
        cfg->tracking_limit[c] = 0.0;
    }
    cfg->ramp_speed_fraction = 0.5;
    cfg->ramp_min_ticks = 100u;
    cfg->watchdog_ticks = 50u;
    cfg->slew_ticks = 1000u;
    cfg->limit_margin = 1e-3;
    cfg->meas_margin = 0.05;
    cfg->swap_pos_tol = 1e-4;
    cfg->swap_slope_tol = 1e-2;
}

vsa_exec_status vsa_exec_check_period(const vsa_table *t, const double vmax[VSA_NUM_CHANNELS], uint32_t tick_ns,
                                      uint64_t period_ns, int *channel)
{
    if (channel != NULL) *channel = -1;
    if (t == NULL || vmax == NULL) return VSA_EXEC_ERR_NULL;
    if (tick_ns == 0u || period_ns < (uint64_t)VSA_PHASE_MIN_PERIOD_TICKS * tick_ns ||
        period_ns > VSA_PHASE_MAX_PERIOD_NS)
        return VSA_EXEC_ERR_PERIOD_RANGE;
    const double period_s = (double)period_ns * 1e-9;
    for (int c = 0; c < VSA_NUM_CHANNELS; c++) {
        if (!(t->ch[c].max_abs_slope / period_s <= vmax[c])) {
            if (channel != NULL) *channel = c;
            return VSA_EXEC_ERR_PERIOD_TOO_SHORT;
        }
    }
    return VSA_EXEC_OK;
}

uint64_t vsa_exec_min_period_ns(const vsa_table *t, const double vmax[VSA_NUM_CHANNELS], uint32_t tick_ns)
{
    double p = (double)VSA_PHASE_MIN_PERIOD_TICKS * (double)tick_ns;
    for (int c = 0; c < VSA_NUM_CHANNELS; c++) {
        if (!(vmax[c] > 0.0)) return VSA_PHASE_MAX_PERIOD_NS;
        double pc = t->ch[c].max_abs_slope / vmax[c] * 1e9;
        if (pc > p) p = pc;
    }
    if (!(p < (double)VSA_PHASE_MAX_PERIOD_NS)) return VSA_PHASE_MAX_PERIOD_NS;
    uint64_t r = (uint64_t)p;
    return ((double)r < p) ? r + 1u : r;
}

vsa_exec_status vsa_exec_init(vsa_exec *ex, const vsa_exec_config *cfg, const vsa_table *table)
{
    if (ex == NULL || cfg == NULL || table == NULL || table->knots == NULL) return VSA_EXEC_ERR_NULL;
    if (cfg->tick_ns == 0u || cfg->watchdog_ticks == 0u || !(cfg->ramp_speed_fraction > 0.0) ||
        !(cfg->ramp_speed_fraction <= 1.0) || !(cfg->limit_margin >= 0.0) || !finite_(cfg->limit_margin) ||
        !(cfg->meas_margin >= 0.0) || !finite_(cfg->meas_margin) ||
        !(cfg->swap_pos_tol >= 0.0) || !(cfg->swap_slope_tol >= 0.0))
        return VSA_EXEC_ERR_CONFIG;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++)
        if (!(cfg->vmax[c] > 0.0) || !finite_(cfg->vmax[c]) || !(cfg->tracking_limit[c] >= 0.0) ||
            !finite_(cfg->tracking_limit[c]))
            return VSA_EXEC_ERR_CONFIG;
    if (cfg->period_ns < (uint64_t)VSA_PHASE_MIN_PERIOD_TICKS * cfg->tick_ns || cfg->period_ns > VSA_PHASE_MAX_PERIOD_NS)
        return VSA_EXEC_ERR_CONFIG;
    uint8_t *p = (uint8_t *)ex;
    for (size_t i = 0; i < sizeof *ex; i++) p[i] = 0u;
    ex->cfg = *cfg;
    ex->table = table;
    ex->mode = VSA_MODE_IDLE;
    ex->fault_channel = -1;
    ex->run_period_ns = cfg->period_ns;
    ex->tick_s = (double)cfg->tick_ns * 1e-9;
    (void)vsa_phase_init(&ex->phase, cfg->tick_ns);
    for (unsigned j = 0; j < VSA_NUM_JOINTS; j++) ex->fb_age[j] = UINT32_MAX;
    return VSA_EXEC_OK;
}

/* Commanded position and speed on the path at the current phase. */
static void path_command(const vsa_exec *ex, double pos[VSA_NUM_CHANNELS], double vel[VSA_NUM_CHANNELS])
{
    double p[VSA_NUM_CHANNELS], dp[VSA_NUM_CHANNELS];
    vsa_table_eval_q64(ex->table, ex->phase.q, p, dp);
    const double rate = vsa_phase_rate(&ex->phase);
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        pos[c] = p[c] + VSA_TWO_PI * (double)ex->turn[c];
        vel[c] = dp[c] * rate;
    }
}

static int feedback_ok(const vsa_exec *ex, const vsa_exec_input *in)
{
    for (unsigned j = 0; j < VSA_NUM_JOINTS; j++)
        if (ex->fb_age[j] > ex->cfg.watchdog_ticks) return 0;
    if (in->fault_mask & ((1u << VSA_NUM_JOINTS) - 1u)) return 0;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++)
        if (!finite_(in->meas[c])) return 0;
    return 1;
}

/* Begin a ramp from the measurement onto the path at the current (frozen)
 * phase. Picks whole-turn offsets of winding channels nearest to the
 * measurement. Returns VSA_EXEC_OK or VSA_EXEC_ERR_OUT_OF_LIMITS. */
static vsa_exec_status begin_ramp(vsa_exec *ex, const vsa_exec_input *in)
{
    double p[VSA_NUM_CHANNELS];
    int64_t turn[VSA_NUM_CHANNELS];
    vsa_table_eval_q64(ex->table, ex->phase.q, p, NULL);
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        const vsa_channel_info *ci = &ex->table->ch[c];
        turn[c] = (ci->winding != 0) ? round_i64((in->meas[c] - p[c]) / VSA_TWO_PI) : 0;
        double m = in->meas[c] - VSA_TWO_PI * (double)turn[c];
        if (!(m >= ci->pos_min - ex->cfg.limit_margin && m <= ci->pos_max + ex->cfg.limit_margin)) {
            ex->fault_channel = (int32_t)c;
            return VSA_EXEC_ERR_OUT_OF_LIMITS;
        }
    }
    double vr[VSA_NUM_CHANNELS];
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        ex->turn[c] = turn[c];
        ex->ramp_from[c] = in->meas[c];
        ex->ramp_to[c] = p[c] + VSA_TWO_PI * (double)turn[c];
        vr[c] = ex->cfg.vmax[c] * ex->cfg.ramp_speed_fraction;
    }
    ex->ramp_len = vsa_ramp_ticks(ex->ramp_from, ex->ramp_to, vr, ex->tick_s, ex->cfg.ramp_min_ticks);
    ex->ramp_pos = 0u;
    ex->mode = VSA_MODE_RAMP;
    return VSA_EXEC_OK;
}

static void enter_hold(vsa_exec *ex)
{
    if (ex->mode == VSA_MODE_STOPPED || ex->mode == VSA_MODE_STOPPING) ex->stop_after_ramp = 1u;
    else if (ex->mode == VSA_MODE_RUN) ex->stop_after_ramp = 0u;
    vsa_phase_stop(&ex->phase, 0u); /* freeze the phase where it is */
    ex->mode = VSA_MODE_HOLD;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) ex->cmd_vel[c] = 0.0;
    ex->diag.holds++;
}

static void latch(vsa_exec *ex, uint32_t bit, int32_t channel)
{
    if ((ex->faults & bit) == 0u) {
        switch (bit) {
        case VSA_FAULT_WATCHDOG: ex->diag.watchdog_trips++; break;
        case VSA_FAULT_JOINT: ex->diag.joint_fault_trips++; break;
        case VSA_FAULT_BAD_INPUT: ex->diag.bad_input_trips++; break;
        case VSA_FAULT_POS_LIMIT: ex->diag.pos_limit_trips++; break;
        case VSA_FAULT_SPEED_LIMIT: ex->diag.speed_limit_trips++; break;
        case VSA_FAULT_TRACKING: ex->diag.tracking_trips++; break;
        case VSA_FAULT_MEAS_RANGE: ex->diag.meas_range_trips++; break;
        default: break;
        }
    }
    if (ex->fault_channel < 0 && channel >= 0) ex->fault_channel = channel;
    ex->faults |= bit;
}

typedef struct {
    uint32_t accepted, rejected;
    vsa_exec_status reason;
} req_result;

static void accept(req_result *r, uint32_t bit) { r->accepted |= bit; }
static void reject(req_result *r, uint32_t bit, vsa_exec_status why)
{
    r->rejected |= bit;
    r->reason = why;
}

static void start_stop_now(vsa_exec *ex)
{
    vsa_phase_stop(&ex->phase, ex->cfg.slew_ticks);
    ex->stop_at_boundary = 0u;
    ex->mode = VSA_MODE_STOPPING;
}

static void handle_requests(vsa_exec *ex, const vsa_exec_input *in, req_result *r)
{
    const uint32_t rq = in->requests;
    const uint8_t mode = ex->mode;

    if (rq & VSA_REQ_HOLD) {
        if (mode == VSA_MODE_IDLE || mode == VSA_MODE_WAIT_FEEDBACK) {
            reject(r, VSA_REQ_HOLD, VSA_EXEC_ERR_STATE);
        } else {
            if (mode != VSA_MODE_HOLD) enter_hold(ex);
            ex->faults |= VSA_FAULT_HOLD_REQUEST;
            accept(r, VSA_REQ_HOLD);
        }
    }
    if (rq & VSA_REQ_STOP_NOW) {
        switch (ex->mode) {
        case VSA_MODE_RUN:
        case VSA_MODE_STOPPING: start_stop_now(ex); break;
        case VSA_MODE_RAMP: ex->stop_after_ramp = 1u; break;
        case VSA_MODE_WAIT_FEEDBACK:
        case VSA_MODE_STOPPED:
        case VSA_MODE_HOLD: ex->mode = VSA_MODE_IDLE; break;
        default: break;
        }
        accept(r, VSA_REQ_STOP_NOW);
    }
    if (rq & VSA_REQ_STOP) {
        switch (ex->mode) {
        case VSA_MODE_RUN:
            ex->stop_at_boundary = (vsa_exec_stop_boundary(ex) == ex->phase.cycles + 2u) ? 2u : 1u;
            ex->mode = VSA_MODE_STOPPING;
            break;
        case VSA_MODE_RAMP: ex->stop_after_ramp = 1u; break;
        case VSA_MODE_WAIT_FEEDBACK:
        case VSA_MODE_STOPPED:
        case VSA_MODE_HOLD: ex->mode = VSA_MODE_IDLE; break;
        default: break; /* IDLE, STOPPING: nothing to do */
        }
        accept(r, VSA_REQ_STOP);
    }
    if (rq & VSA_REQ_RESUME) {
        if (ex->mode != VSA_MODE_HOLD) {
            reject(r, VSA_REQ_RESUME, VSA_EXEC_ERR_STATE);
        } else if (!feedback_ok(ex, in)) {
            reject(r, VSA_REQ_RESUME, VSA_EXEC_ERR_FAULT_ACTIVE);
        } else {
            uint8_t after = ex->stop_after_ramp;
            vsa_exec_status s = begin_ramp(ex, in);
            if (s != VSA_EXEC_OK) {
                reject(r, VSA_REQ_RESUME, s);
            } else {
                ex->stop_after_ramp = after;
                ex->faults = 0u;
                ex->fault_channel = -1;
                accept(r, VSA_REQ_RESUME);
            }
        }
    }
    if (rq & VSA_REQ_START) {
        uint64_t period = in->period_ns ? in->period_ns : ex->run_period_ns;
        vsa_exec_status s = vsa_exec_check_period(ex->table, ex->cfg.vmax, ex->cfg.tick_ns, period, NULL);
        if (ex->mode != VSA_MODE_IDLE && ex->mode != VSA_MODE_STOPPED) {
            reject(r, VSA_REQ_START, VSA_EXEC_ERR_STATE);
        } else if (s != VSA_EXEC_OK) {
            reject(r, VSA_REQ_START, s);
        } else if (ex->mode == VSA_MODE_IDLE) {
            ex->run_period_ns = period;
            (void)vsa_phase_init(&ex->phase, ex->cfg.tick_ns);
            ex->faults = 0u;
            ex->fault_channel = -1;
            ex->stop_after_ramp = 0u;
            ex->mode = VSA_MODE_WAIT_FEEDBACK;
            ex->diag.starts++;
            accept(r, VSA_REQ_START);
        } else { /* STOPPED: ramp from where we are, keep the phase */
            if (!feedback_ok(ex, in)) {
                reject(r, VSA_REQ_START, VSA_EXEC_ERR_FAULT_ACTIVE);
            } else {
                vsa_exec_status b = begin_ramp(ex, in);
                if (b != VSA_EXEC_OK) {
                    reject(r, VSA_REQ_START, b);
                } else {
                    ex->run_period_ns = period;
                    ex->stop_after_ramp = 0u;
                    ex->faults = 0u;
                    ex->fault_channel = -1;
                    ex->diag.starts++;
                    accept(r, VSA_REQ_START);
                }
            }
        }
    }
    if (rq & VSA_REQ_PERIOD) {
        vsa_exec_status s = vsa_exec_check_period(ex->table, ex->cfg.vmax, ex->cfg.tick_ns, in->period_ns, NULL);
        if (s != VSA_EXEC_OK) {
            reject(r, VSA_REQ_PERIOD, s);
        } else if (ex->mode == VSA_MODE_STOPPING) {
            reject(r, VSA_REQ_PERIOD, VSA_EXEC_ERR_STATE);
        } else {
            ex->run_period_ns = in->period_ns;
            if (ex->mode == VSA_MODE_RUN) (void)vsa_phase_set_period(&ex->phase, in->period_ns, ex->cfg.slew_ticks);
            ex->diag.period_changes++;
            accept(r, VSA_REQ_PERIOD);
        }
    }
    if (rq & VSA_REQ_SWAP_TABLE) {
        const vsa_table *nt = in->table;
        if (nt == NULL || nt->knots == NULL) {
            reject(r, VSA_REQ_SWAP_TABLE, VSA_EXEC_ERR_NO_TABLE);
        } else if (vsa_exec_check_period(nt, ex->cfg.vmax, ex->cfg.tick_ns, ex->run_period_ns, NULL) != VSA_EXEC_OK) {
            reject(r, VSA_REQ_SWAP_TABLE, VSA_EXEC_ERR_PERIOD_TOO_SHORT);
        } else if (ex->mode == VSA_MODE_IDLE) {
            ex->table = nt;
            ex->pending_table = NULL;
            ex->diag.table_swaps++;
            accept(r, VSA_REQ_SWAP_TABLE);
        } else if (!vsa_table_compatible(ex->table, nt, ex->cfg.swap_pos_tol, ex->cfg.swap_slope_tol, NULL)) {
            reject(r, VSA_REQ_SWAP_TABLE, VSA_EXEC_ERR_TABLE_INCOMPATIBLE);
        } else {
            ex->pending_table = nt;
            accept(r, VSA_REQ_SWAP_TABLE);
        }
    }
}

uint64_t vsa_exec_stop_boundary(const vsa_exec *ex)
{
    if (ex == NULL) return 0u;
    if (ex->mode != VSA_MODE_RUN) return ex->phase.cycles;
    uint64_t remaining = (uint64_t)0u - ex->phase.q;
    uint64_t d = vsa_phase_stop_distance(&ex->phase, ex->cfg.slew_ticks);
    return ex->phase.cycles + ((remaining < d) ? 2u : 1u);
}

/* Side effects of a completed cycle: winding turns, pending table swap. */
static void on_wrap(vsa_exec *ex, vsa_exec_output *out)
{
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) ex->turn[c] += ex->table->ch[c].winding;
    ex->diag.cycles++;
    out->cycle_wrapped = 1u;
    if (ex->pending_table != NULL) {
        ex->table = ex->pending_table;
        ex->pending_table = NULL;
        ex->diag.table_swaps++;
        out->table_swapped = 1u;
    }
    if (ex->stop_at_boundary == 2u) ex->stop_at_boundary = 1u;
}

/* Advance the phase one tick; handles the wrap. */
static void advance_phase(vsa_exec *ex, vsa_exec_output *out)
{
    if (vsa_phase_tick(&ex->phase)) on_wrap(ex, out);
}

void vsa_exec_step(vsa_exec *ex, const vsa_exec_input *in, vsa_exec_output *out)
{
    if (ex == NULL || in == NULL || out == NULL || ex->table == NULL) return;
    uint8_t *op = (uint8_t *)out;
    for (size_t i = 0; i < sizeof *out; i++) op[i] = 0u;
    ex->diag.ticks++;

    for (unsigned j = 0; j < VSA_NUM_JOINTS; j++) {
        if (in->fresh_mask & (1u << j)) {
            ex->fb_age[j] = 0u;
            ex->fb_seen |= (uint8_t)(1u << j);
        } else if (ex->fb_age[j] < UINT32_MAX) {
            ex->fb_age[j]++;
        }
    }

    req_result r = {0u, 0u, VSA_EXEC_OK};
    handle_requests(ex, in, &r);

    double pos[VSA_NUM_CHANNELS], vel[VSA_NUM_CHANNELS];
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        pos[c] = ex->cmd_pos[c];
        vel[c] = 0.0;
    }

    switch (ex->mode) {
    case VSA_MODE_IDLE:
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++)
            if (finite_(in->meas[c])) pos[c] = in->meas[c];
        break;
    case VSA_MODE_WAIT_FEEDBACK:
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++)
            if (finite_(in->meas[c])) pos[c] = in->meas[c];
        if (ex->fb_seen == (1u << VSA_NUM_JOINTS) - 1u && feedback_ok(ex, in)) {
            vsa_exec_status s = begin_ramp(ex, in);
            if (s != VSA_EXEC_OK) {
                ex->mode = VSA_MODE_IDLE;
                r.accepted &= ~VSA_REQ_START;
                reject(&r, VSA_REQ_START, s);
            } else {
                vsa_ramp_eval(ex->ramp_from, ex->ramp_to, ex->ramp_len, 0u, ex->tick_s, pos, vel);
            }
        }
        break;
    case VSA_MODE_RAMP:
        if (ex->ramp_pos < ex->ramp_len) ex->ramp_pos++;
        vsa_ramp_eval(ex->ramp_from, ex->ramp_to, ex->ramp_len, ex->ramp_pos, ex->tick_s, pos, vel);
        if (ex->ramp_pos >= ex->ramp_len) {
            if (ex->stop_after_ramp) {
                ex->mode = VSA_MODE_STOPPED;
                ex->diag.stops++;
            } else {
                ex->mode = VSA_MODE_RUN;
                (void)vsa_phase_set_period(&ex->phase, ex->run_period_ns, ex->cfg.slew_ticks);
            }
        }
        break;
    case VSA_MODE_RUN:
        advance_phase(ex, out);
        path_command(ex, pos, vel);
        break;
    case VSA_MODE_STOPPING:
        if (ex->stop_at_boundary == 1u && ex->phase.f > 0u) {
            uint64_t remaining = (uint64_t)0u - ex->phase.q;
            uint64_t d = vsa_phase_stop_distance(&ex->phase, ex->cfg.slew_ticks);
            if (remaining <= d + ex->phase.f || d == UINT64_MAX) {
                /* decelerate onto u = 0 exactly (vsa_phase_stop_exact) */
                (void)vsa_phase_stop_exact(&ex->phase, remaining);
                ex->stop_at_boundary = 3u;
            }
        }
        advance_phase(ex, out);
        if (ex->stop_at_boundary == 3u) {
            /* Land on the boundary: clamp a rounding overshoot back to u = 0,
             * or complete the last units of 2^-64 a cycle the integer steps
             * left (< one unit per slew tick). */
            if (out->cycle_wrapped) {
                ex->phase.q = 0u;
                vsa_phase_stop(&ex->phase, 0u);
            } else if (vsa_phase_stopped(&ex->phase) && (uint64_t)0u - ex->phase.q <= (UINT64_C(1) << 40)) {
                ex->phase.q = 0u;
                ex->phase.cycles++;
                on_wrap(ex, out);
            }
        }
        path_command(ex, pos, vel);
        if ((ex->stop_at_boundary == 0u || ex->stop_at_boundary == 3u) && vsa_phase_stopped(&ex->phase)) {
            ex->mode = VSA_MODE_STOPPED;
            ex->stop_at_boundary = 0u;
            ex->diag.stops++;
        }
        break;
    case VSA_MODE_STOPPED:
        path_command(ex, pos, vel);
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) vel[c] = 0.0;
        break;
    case VSA_MODE_HOLD:
    default:
        break;
    }

    /* Safety checks on the active modes. */
    const uint8_t mode = ex->mode;
    if (mode == VSA_MODE_RAMP || mode == VSA_MODE_RUN || mode == VSA_MODE_STOPPING || mode == VSA_MODE_STOPPED ||
        mode == VSA_MODE_HOLD) {
        uint32_t f = 0u;
        int32_t fch = -1;
        for (unsigned j = 0; j < VSA_NUM_JOINTS; j++)
            if (ex->fb_age[j] > ex->cfg.watchdog_ticks) f |= VSA_FAULT_WATCHDOG;
        if (in->fault_mask & ((1u << VSA_NUM_JOINTS) - 1u)) f |= VSA_FAULT_JOINT;
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
            const vsa_channel_info *ci = &ex->table->ch[c];
            if (!finite_(in->meas[c])) {
                f |= VSA_FAULT_BAD_INPUT;
            } else if (ci->winding == 0 && !(in->meas[c] >= ci->pos_min - ex->cfg.meas_margin &&
                                             in->meas[c] <= ci->pos_max + ex->cfg.meas_margin)) {
                f |= VSA_FAULT_MEAS_RANGE;
                if (fch < 0) fch = (int32_t)c;
            }
        }
        if (mode != VSA_MODE_HOLD) {
            for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
                const vsa_channel_info *ci = &ex->table->ch[c];
                double inc = pos[c] - VSA_TWO_PI * (double)ex->turn[c];
                if (!(inc >= ci->pos_min - ex->cfg.limit_margin && inc <= ci->pos_max + ex->cfg.limit_margin)) {
                    f |= VSA_FAULT_POS_LIMIT;
                    if (fch < 0) fch = (int32_t)c;
                }
                if (!(fabs_(vel[c]) <= ex->cfg.vmax[c] * (1.0 + 1e-9))) {
                    f |= VSA_FAULT_SPEED_LIMIT;
                    if (fch < 0) fch = (int32_t)c;
                }
                if (ex->cfg.tracking_limit[c] > 0.0 && finite_(in->meas[c]) &&
                    fabs_(in->meas[c] - pos[c]) > ex->cfg.tracking_limit[c]) {
                    f |= VSA_FAULT_TRACKING;
                    if (fch < 0) fch = (int32_t)c;
                }
            }
        }
        if (f != 0u) {
            for (uint32_t bit = 1u; bit <= VSA_FAULT_MEAS_RANGE; bit <<= 1)
                if (f & bit) latch(ex, bit, fch);
            if (mode != VSA_MODE_HOLD) enter_hold(ex);
            /* hold the last command that passed the checks */
            for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
                pos[c] = ex->cmd_pos[c];
                vel[c] = 0.0;
            }
        }
    }
    if (ex->mode == VSA_MODE_HOLD)
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
            pos[c] = ex->cmd_pos[c];
            vel[c] = 0.0;
        }

    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        ex->cmd_pos[c] = pos[c];
        ex->cmd_vel[c] = vel[c];
        out->pos[c] = pos[c];
        out->vel[c] = vel[c];
        out->track_err[c] = finite_(in->meas[c]) ? in->meas[c] - pos[c] : 0.0;
    }
    ex->diag.requests_accepted += (uint32_t)popcount(r.accepted);
    ex->diag.requests_rejected += (uint32_t)popcount(r.rejected);
    out->enable = (ex->mode != VSA_MODE_IDLE && ex->mode != VSA_MODE_WAIT_FEEDBACK) ? 1u : 0u;
    out->mode = ex->mode;
    out->faults = ex->faults;
    out->fault_channel = ex->fault_channel;
    out->phase = vsa_phase_u(&ex->phase);
    out->cycles = ex->phase.cycles;
    out->rate = vsa_phase_rate(&ex->phase);
    out->accepted = r.accepted;
    out->rejected = r.rejected;
    out->reject_reason = r.reason;
}

const char *vsa_mode_name(unsigned mode)
{
    static const char *const names[VSA_MODE_COUNT] = {"IDLE", "WAIT_FEEDBACK", "RAMP", "RUN",
                                                      "STOPPING", "STOPPED", "HOLD"};
    return (mode < (unsigned)VSA_MODE_COUNT) ? names[mode] : "?";
}

const char *vsa_exec_strerror(vsa_exec_status s)
{
    static const char *const msg[VSA_EXEC_STATUS_COUNT] = {
        "ok",
        "NULL argument",
        "configuration value out of range",
        "request not allowed in the current mode",
        "period outside the representable range",
        "period too short for the actuator speed limits",
        "a fault condition is still active",
        "measured position outside the table's limits",
        "new table not continuous with the running one at u = 0",
        "no table given",
    };
    return ((unsigned)s < (unsigned)VSA_EXEC_STATUS_COUNT) ? msg[s] : "unknown executor status";
}

const char *vsa_fault_names(uint32_t faults, char *buf, unsigned n)
{
    static const char *const names[] = {"WATCHDOG", "JOINT", "BAD_INPUT", "POS_LIMIT",
                                        "SPEED_LIMIT", "TRACKING", "HOLD_REQUEST", "MEAS_RANGE"};
    unsigned k = 0;
    if (buf == NULL || n == 0u) return "";
    for (unsigned b = 0; b < sizeof names / sizeof names[0]; b++) {
        if (!(faults & (1u << b))) continue;
        const char *s = names[b];
        if (k > 0u && k + 1u < n) buf[k++] = '|';
        while (*s && k + 1u < n) buf[k++] = *s++;
    }
    buf[k] = '\0';
    return buf;
}
