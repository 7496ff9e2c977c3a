/* vsa_exec.c -- executor state machine; see vsa_exec.h for the contract. */
#include "vsa_exec.h"

#include <stddef.h>

#include "vsa_interp.h"
#include "vsa_math.h"
#include "vsa_profile.h"

#define JOINTS_MASK ((1u << VSA_NUM_JOINTS) - 1u)

/* Faults by reaction (vsa_exec.h, "Faults"). */
#define QUICK_STOP_FAULTS \
    (VSA_FAULT_WATCHDOG | VSA_FAULT_JOINT | VSA_FAULT_FOLLOWING | VSA_FAULT_MEAS_RANGE | VSA_FAULT_OVERRUN)
#define FREEZE_FAULTS (VSA_FAULT_POS_LIMIT | VSA_FAULT_SPEED_LIMIT | VSA_FAULT_STEP | VSA_FAULT_FREEZE)
/* Faults whose condition is a level the monitor sees on every call. */
#define LEVEL_FAULTS (VSA_FAULT_WATCHDOG | VSA_FAULT_JOINT | VSA_FAULT_FOLLOWING | VSA_FAULT_MEAS_RANGE)

/* ---- the table, through the float32 cursor (vsa_interp.h) -------------- */

/* Per-channel limits, max |dphi/du| and winding of table t, in counts, as the
 * reader converted them when it opened the table. */
static void table_channels(const vsa_table *t, vsa_exec_channel ch[VSA_NUM_CHANNELS])
{
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        ch[c].pos_min = t->ch[c].lim_min;
        ch[c].pos_max = t->ch[c].lim_max;
        ch[c].max_slope = (float)t->ch[c].max_slope;
        ch[c].winding = t->ch[c].winding;
    }
}

/* The range checks' bounds (vsa_exec.h, vsa_exec.cmd_base) from the running
 * table's limits, the margins (>= 0, config_ok) and the turns. */
/* The limits of ch widened by margin >= 0 (saturated to int32): the lower
 * end in *lo, the span returned. One copy for both margins. */
VSA_COLD static uint32_t widened(const vsa_exec_channel *ch, int32_t margin, int32_t *lo)
{
    *lo = vsa_sat_add_i32(ch->pos_min, -margin);
    return (uint32_t)vsa_sat_add_i32(ch->pos_max, margin) - (uint32_t)*lo;
}

static void update_bounds(vsa_exec *ex)
{
    ex->proof_table = NULL; /* the segment's proofs were against the old bounds */
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        const vsa_exec_channel *ch = &ex->ch[c];
        int32_t lo;
        ex->cmd_span[c] = widened(ch, ex->cfg.limit_margin, &lo);
        ex->cmd_base[c] = vsa_pos_add(ex->turn[c], lo);
        if (ch->winding == 0) {
            ex->meas_span[c] = widened(ch, ex->cfg.meas_margin, &ex->meas_lo[c]);
        } else { /* a winding channel's limits bound its in-cycle value only */
            ex->meas_lo[c] = INT32_MIN;
            ex->meas_span[c] = UINT32_MAX;
        }
    }
}

/* The executor's cursor, bound to the running table (seeking q when it is
 * bound anew); it then evaluates in amortised O(1) as the phase moves forward. */
static vsa_interp_cursor *cursor_at(vsa_exec *ex, uint64_t q)
{
    if (ex->cursor_table != ex->table) {
        (void)vsa_interp_init(&ex->cursor, ex->table, q);
        ex->cursor_table = ex->table;
    }
    return &ex->cursor;
}

#if VSA_HOT_SWAP
/* 1 when table b may replace a at a cycle boundary, with the tolerances in
 * counts and counts per unit phase. */
static int table_compatible(const vsa_table *a, const vsa_table *b, int32_t pos_tol, float slope_tol)
{
    return vsa_interp_compatible(a, b, (uint32_t)pos_tol, slope_tol, NULL);
}
#endif

/* du/dt of the cycle's phase, cycles per second, from its last increment:
 * vsa_phase_step / tick_s, computed again only when the increment changed. */
static float phase_rate(vsa_exec *ex)
{
    if (ex->phase.f != ex->rate_f) {
        ex->rate_f = ex->phase.f;
        ex->rate_hz = vsa_phase_step(&ex->phase) / ex->tick_s;
    }
    return ex->rate_hz;
}

/* m whole turns as a position difference in counts (modulo 2^32). */
VSA_COLD static int32_t turns(int32_t m) { return (int32_t)((uint32_t)m << VSA_POS_TURN_BITS); }

static int is_enabled_mode(uint8_t m) { return m != VSA_MODE_IDLE && m != VSA_MODE_WAIT_FEEDBACK; }

/* Modes in which the set-point is (or may start) moving. */
static int is_moving_mode(uint8_t m)
{
    return m == VSA_MODE_RAMP || m == VSA_MODE_RUN || m == VSA_MODE_STOPPING || m == VSA_MODE_STOPPED ||
           m == VSA_MODE_QUICK_STOP;
}

/* ---- configuration ------------------------------------------------------ */

void vsa_exec_config_default(vsa_exec_config *cfg)
{
    if (cfg == NULL) return;
    cfg->tick_ns = 1000000u;
    cfg->cmd_period_ticks = 2u;
    cfg->period_ns = UINT64_C(2000000000);
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        cfg->vmax[c] = 500658;   /* 3 rad/s */
        cfg->amax[c] = 5006582;  /* 30 rad/s^2 */
        cfg->following_window[c] = 0;
    }
    cfg->ramp_speed_fraction = 0.5f;
    cfg->ramp_min_ticks = 100u;
    cfg->slew_ticks = 1000u;
    cfg->watchdog_periods = 4u;
    cfg->overrun_periods = 4u;
    cfg->start_timeout_periods = 500u;
    cfg->following_periods = 4u;
    cfg->following_floor = 8344; /* 0.05 rad */
    cfg->limit_margin = 167;     /* 1e-3 rad */
    cfg->meas_margin = 8344;     /* 0.05 rad */
    cfg->swap_pos_tol = 17;      /* 1e-4 rad */
    cfg->swap_slope_tol = 1669.0f; /* 1e-2 rad per unit phase */
}

VSA_COLD static int config_ok(const vsa_exec_config *cfg)
{
    if (cfg->tick_ns == 0u || cfg->cmd_period_ticks == 0u || cfg->watchdog_periods == 0u ||
        cfg->overrun_periods == 0u || cfg->start_timeout_periods == 0u ||
        cfg->ramp_min_ticks < VSA_PHASE_MIN_PERIOD_TICKS)
        return 0;
    if (!(cfg->ramp_speed_fraction > 0.0f) || !(cfg->ramp_speed_fraction <= 1.0f)) return 0;
    if (cfg->following_floor < 0 || cfg->limit_margin < 0 || cfg->meas_margin < 0 || cfg->swap_pos_tol < 0 ||
        !(cfg->swap_slope_tol >= 0.0f) || !vsa_finite_f32(cfg->swap_slope_tol))
        return 0;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++)
        if (cfg->vmax[c] <= 0 || cfg->amax[c] <= 0) return 0;
    return cfg->period_ns >= (uint64_t)VSA_PHASE_MIN_PERIOD_TICKS * cfg->tick_ns &&
           cfg->period_ns <= VSA_PHASE_MAX_PERIOD_NS;
}

/* ---- periods ------------------------------------------------------------ */

/* Shortest period of one channel: max|dphi/du| (1 + 2^-20) / vmax, rounded up
 * (binary32; 0 < p < 2^50 when converted, so the conversions are exact). */
static uint64_t channel_min_period_ns(float max_slope, int32_t vmax)
{
    if (vmax <= 0 || !vsa_finite_f32(max_slope)) return VSA_PHASE_MAX_PERIOD_NS;
    const float p = max_slope * 1.0e9f / (float)vmax * (1.0f + 9.5367431640625e-07f);
    if (!(p < (float)VSA_PHASE_MAX_PERIOD_NS)) return VSA_PHASE_MAX_PERIOD_NS;
    if (!(p > 0.0f)) return 0u;
    const uint64_t r = vsa_f32_to_u64(p);
    return (vsa_u64_to_f32(r) < p) ? r + 1u : r;
}

static vsa_exec_status check_period_ch(const vsa_exec_channel ch[VSA_NUM_CHANNELS],
                                       const int32_t vmax[VSA_NUM_CHANNELS], uint32_t tick_ns, uint64_t period_ns,
                                       int *channel)
{
    if (channel != NULL) *channel = -1;
    if (tick_ns == 0u || period_ns < (uint64_t)VSA_PHASE_MIN_PERIOD_TICKS * tick_ns ||
        period_ns > VSA_PHASE_MAX_PERIOD_NS)
        return VSA_EXEC_ERR_PERIOD_RANGE;
    for (int c = 0; c < VSA_NUM_CHANNELS; c++) {
        if (period_ns < channel_min_period_ns(ch[c].max_slope, vmax[c])) {
            if (channel != NULL) *channel = c;
            return VSA_EXEC_ERR_PERIOD_TOO_SHORT;
        }
    }
    return VSA_EXEC_OK;
}

vsa_exec_status vsa_exec_check_period(const vsa_table *t, const int32_t vmax[VSA_NUM_CHANNELS], uint32_t tick_ns,
                                      uint64_t period_ns, int *channel)
{
    if (channel != NULL) *channel = -1;
    if (t == NULL || vmax == NULL || t->knots == NULL) return VSA_EXEC_ERR_NULL;
    vsa_exec_channel ch[VSA_NUM_CHANNELS];
    table_channels(t, ch);
    return check_period_ch(ch, vmax, tick_ns, period_ns, channel);
}

uint64_t vsa_exec_min_period_ns(const vsa_table *t, const int32_t vmax[VSA_NUM_CHANNELS], uint32_t tick_ns)
{
    if (t == NULL || vmax == NULL || t->knots == NULL) return VSA_PHASE_MAX_PERIOD_NS;
    vsa_exec_channel ch[VSA_NUM_CHANNELS];
    table_channels(t, ch);
    uint64_t p = (uint64_t)VSA_PHASE_MIN_PERIOD_TICKS * tick_ns;
    for (int c = 0; c < VSA_NUM_CHANNELS; c++) {
        uint64_t pc = channel_min_period_ns(ch[c].max_slope, vmax[c]);
        if (pc > p) p = pc;
    }
    return (p > VSA_PHASE_MAX_PERIOD_NS) ? VSA_PHASE_MAX_PERIOD_NS : p;
}

/* ---- following window --------------------------------------------------- */

/* The window in force (vsa_exec.h "Following window") for running at
 * period_ns, with the current ramp's peak speeds when with_ramp. */
static void update_follow_window(vsa_exec *ex, uint64_t period_ns, int with_ramp)
{
    const float period_s = vsa_u64_to_f32(period_ns) * 1.0e-9f;
    const float cmd_s = (float)ex->cfg.cmd_period_ticks * ex->tick_s;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        const int32_t w = ex->cfg.following_window[c];
        if (w != 0) {
            ex->follow_window[c] = (w > 0) ? w : -1;
            continue;
        }
        float v = (period_s > 0.0f) ? ex->ch[c].max_slope / period_s : 0.0f;
        if (with_ramp && ex->ramp_len > 0u) {
            const float d = vsa_fabsf((float)ex->ramp_dist[c]);
            const float vr = VSA_PROFILE_QUINTIC_PEAK_D * d / ((float)ex->ramp_len * ex->tick_s);
            if (vr > v) v = vr;
        }
        ex->follow_window[c] = vsa_follow_window(ex->cfg.following_floor, ex->cfg.following_periods, cmd_s, v);
    }
}

/* ---- init ----------------------------------------------------------------- */

vsa_exec_status vsa_exec_init(vsa_exec *ex, const vsa_exec_config *cfg, const vsa_table *table)
{
    if (ex == NULL || cfg == NULL || table == NULL || table->knots == NULL) return VSA_EXEC_ERR_NULL;
    if (!config_ok(cfg)) return VSA_EXEC_ERR_CONFIG;
    uint8_t *p = (uint8_t *)ex;
    for (size_t i = 0; i < sizeof *ex; i++) p[i] = 0u;
    ex->cfg = *cfg;
    ex->table = table;
    table_channels(table, ex->ch);
    update_bounds(ex); /* the turns are 0 */
    ex->mode = VSA_MODE_IDLE;
    ex->fault_channel = -1;
    ex->run_period_ns = cfg->period_ns;
    ex->tick_s = (float)cfg->tick_ns * 1.0e-9f;
    ex->watchdog_ticks = vsa_sat_mul_u32(cfg->watchdog_periods, cfg->cmd_period_ticks);
    ex->overrun_ticks = vsa_sat_mul_u32(cfg->overrun_periods, cfg->cmd_period_ticks);
    ex->start_timeout_ticks = vsa_sat_mul_u32(cfg->start_timeout_periods, cfg->cmd_period_ticks);
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        /* floor(vmax tick_ns / 10^9) + 1 (the division by shifts: vsa_math.h) */
        const uint64_t s = vsa_muldiv_u64((uint64_t)cfg->vmax[c], cfg->tick_ns, UINT64_C(1000000000)) + 1u;
        ex->step_max[c] = (s > (uint64_t)INT32_MAX) ? INT32_MAX : (int32_t)s;
        ex->vel_lim[c] = (uint32_t)cfg->vmax[c] + 1u; /* vmax > 0 (config_ok): at most 2^31 */
    }
    /* (float)(vmin - 129) is at most vmin - 65 (the conversion rounds by at
     * most 64 below 2^31): a bound xmax at most this gives |speed| <= xmax + 1
     * < every vel_lim (path_setpoint) */
    uint32_t vmin = ex->vel_lim[0];
    for (unsigned c = 1; c < VSA_NUM_CHANNELS; c++)
        if (ex->vel_lim[c] < vmin) vmin = ex->vel_lim[c];
    ex->speed_proof = (vmin > 129u) ? (float)(vmin - 129u) : 0.0f;
    (void)vsa_phase_init(&ex->phase, cfg->tick_ns);
    (void)vsa_phase_init(&ex->ramp, cfg->tick_ns);
    update_follow_window(ex, ex->run_period_ns, 0);
    for (unsigned j = 0; j < VSA_NUM_JOINTS; j++) ex->fb_age[j] = UINT32_MAX;
    return VSA_EXEC_OK;
}

/* ---- set-points ----------------------------------------------------------- */

/* Channels whose command limit check the cursor's segment proves: every
 * position the segment yields, p0 -+ reach (vsa_interp_cursor), lies within
 * the in-cycle limits with their margin. Computed once per segment. */
static uint32_t segment_lim_proven(vsa_exec *ex)
{
    const vsa_interp_cursor *cur = &ex->cursor;
    const uint32_t entry = cur->advances + cur->seeks;
    if (ex->proof_table == ex->cursor_table && ex->proof_entry == entry) return ex->lim_proven;
    uint32_t m = 0u;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        if (!(cur->reach[c] < 1073741824.0f)) continue; /* 2^30 (and NaN): no proof */
        const int64_t r = (int64_t)(int32_t)cur->reach[c] + 1, lo = vsa_pos_diff(ex->cmd_base[c], ex->turn[c]);
        if (cur->p0[c] - r >= lo && cur->p0[c] + r <= lo + (int64_t)ex->cmd_span[c]) m |= 1u << c;
    }
    ex->lim_proven = m;
    ex->proof_table = ex->cursor_table;
    ex->proof_entry = entry;
    return m;
}

/* Command on the path at the current phase: phi(u) + the channel's turns, and
 * what its bounds prove for the command checks (ex->tick_*_proven): each
 * |slope * rate| is at most xmax = slope_max * rate (rounding is monotone), so
 * xmax < 2147483520 needs no saturating rounding, and as rounding adds at
 * most 1, xmax <= speed_proof <= min(vmax) puts every speed within vmax + 1. */
static void path_setpoint(vsa_exec *restrict ex, int32_t pos[restrict VSA_NUM_CHANNELS],
                          int32_t vel[restrict VSA_NUM_CHANNELS])
{
    int32_t p[VSA_EVAL_LANES];
    float s[VSA_EVAL_LANES];
    vsa_interp_eval_lanes(cursor_at(ex, ex->phase.q), ex->phase.q, p, s);
    const float rate = phase_rate(ex), xmax = ex->cursor.slope_max * rate;
    if (xmax < 2147483520.0f) {
        VSA_UNROLL_SPEED
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) vel[c] = vsa_round_f32_in_range(s[c] * rate);
    } else {
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) vel[c] = vsa_round_f32(s[c] * rate);
    }
    VSA_UNROLL
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) pos[c] = vsa_pos_add(p[c], ex->turn[c]);
    ex->tick_speed_proven = (xmax <= ex->speed_proof) ? 1u : 0u;
    ex->tick_lim_proven = segment_lim_proven(ex);
}

static int ramp_done(const vsa_exec *ex) { return ex->ramp.cycles > 0u; }

/* Command on the ramp at its current fraction. */
static void ramp_setpoint(const vsa_exec *ex, int32_t pos[VSA_NUM_CHANNELS], int32_t vel[VSA_NUM_CHANNELS])
{
    const float x = ramp_done(ex) ? 1.0f : vsa_phase_fraction(&ex->ramp);
    vsa_profile_ramp_eval(ex->ramp_from, ex->ramp_dist, x, vsa_phase_step(&ex->ramp) / ex->tick_s, pos, vel);
}

/* Nearest whole turn to d counts: round(d / 2^20), as a count of turns. */
VSA_COLD static int32_t nearest_turn(int32_t d)
{
    return (int32_t)vsa_floor_shift64((int64_t)d + (VSA_POS_PER_TURN / 2), VSA_POS_TURN_BITS);
}

/* Begin a ramp onto the path at the current (frozen) phase: from the
 * measurement when from_meas (the start from IDLE; winding channels pick the
 * turn nearest to it), else from the last command (keeping the turns). Returns
 * VSA_EXEC_OK, VSA_EXEC_ERR_OUT_OF_LIMITS (ex->fault_channel names the channel)
 * or VSA_EXEC_ERR_RAMP_TOO_LONG; on error nothing changes but fault_channel. */
static vsa_exec_status begin_ramp(vsa_exec *ex, const vsa_exec_input *in, int from_meas)
{
    int32_t phi[VSA_NUM_CHANNELS], turn[VSA_NUM_CHANNELS], from[VSA_NUM_CHANNELS], dist[VSA_NUM_CHANNELS];
    vsa_interp_eval(cursor_at(ex, ex->phase.q), ex->phase.q, phi, NULL);
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        const vsa_exec_channel *ch = &ex->ch[c];
        if (from_meas) {
            from[c] = in->meas[c];
            turn[c] = (ch->winding != 0) ? turns(nearest_turn(vsa_pos_diff(in->meas[c], phi[c]))) : 0;
            /* absolute for winding 0; less the chosen turns for a winding channel;
             * within the limits and limit_margin: the command check's bounds
             * (update_bounds, kept for the current turns ex->turn) */
            const int32_t v = (ch->winding != 0) ? vsa_pos_diff(in->meas[c], turn[c]) : in->meas[c];
            if ((uint32_t)v - (uint32_t)vsa_pos_diff(ex->cmd_base[c], ex->turn[c]) > ex->cmd_span[c]) {
                if (ex->fault_channel < 0) ex->fault_channel = (int32_t)c;
                return VSA_EXEC_ERR_OUT_OF_LIMITS;
            }
        } else {
            from[c] = ex->cmd_pos[c];
            turn[c] = ex->turn[c];
        }
        const int32_t to = vsa_pos_add(phi[c], turn[c]);
        /* winding 0: both ends absolute, the plain difference; else modulo 2^32 */
        const int64_t d = (ch->winding != 0) ? vsa_pos_diff(to, from[c]) : (int64_t)to - from[c];
        if (vsa_abs64(d) > INT32_MAX) {
            if (ex->fault_channel < 0) ex->fault_channel = (int32_t)c;
            return VSA_EXEC_ERR_OUT_OF_LIMITS;
        }
        dist[c] = (int32_t)d;
    }
    float vr[VSA_NUM_CHANNELS], ar[VSA_NUM_CHANNELS];
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        vr[c] = (float)ex->cfg.vmax[c] * ex->cfg.ramp_speed_fraction;
        ar[c] = (float)ex->cfg.amax[c] * ex->cfg.ramp_speed_fraction;
    }
    const uint32_t n = vsa_profile_ramp_ticks(dist, vr, ar, ex->tick_s, ex->cfg.ramp_min_ticks);
    if (n == UINT32_MAX || (uint64_t)n * ex->cfg.tick_ns > VSA_PHASE_MAX_PERIOD_NS) return VSA_EXEC_ERR_RAMP_TOO_LONG;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        ex->turn[c] = turn[c];
        ex->ramp_from[c] = from[c];
        ex->ramp_dist[c] = dist[c];
    }
    update_bounds(ex);
    ex->ramp_len = n;
    (void)vsa_phase_init(&ex->ramp, ex->cfg.tick_ns);
    (void)vsa_phase_set_period(&ex->ramp, (uint64_t)n * ex->cfg.tick_ns, 0u);
    ex->mode = VSA_MODE_RAMP;
    ex->stop = VSA_STOP_NONE;
    update_follow_window(ex, ex->run_period_ns, 1);
    return VSA_EXEC_OK;
}

/* ---- stops ---------------------------------------------------------------- */

VSA_COLD static void go_idle(vsa_exec *ex)
{
    ex->mode = VSA_MODE_IDLE;
    ex->stop = VSA_STOP_NONE;
    ex->idle_after_stop = 0u;
    ex->follow_bad = 0u; /* no drive follows: no following condition */
}

/* Remember where a hold began: RESUME ends in STOPPED after a stop, in RUN
 * after running; a hold during a ramp keeps the ramp's own plan. */
static void note_hold_origin(vsa_exec *ex)
{
    if (ex->mode == VSA_MODE_STOPPED || ex->mode == VSA_MODE_STOPPING) ex->stop_after_ramp = 1u;
    else if (ex->mode == VSA_MODE_RUN) ex->stop_after_ramp = 0u;
}

/* Quick stop: decelerate the moving parameter (phase, or the ramp's fraction)
 * over vsa_profile_stop_ticks() so the added deceleration stays within amax. */
static void begin_quick_stop(vsa_exec *ex)
{
    if (!is_moving_mode(ex->mode) || ex->mode == VSA_MODE_QUICK_STOP) return;
    note_hold_origin(ex);
    float slope[VSA_NUM_CHANNELS];
    vsa_phase *p;
    ex->stop_on_ramp = (ex->mode == VSA_MODE_RAMP) ? 1u : 0u;
    if (ex->stop_on_ramp) {
        p = &ex->ramp;
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
            const float d = vsa_fabsf((float)ex->ramp_dist[c]);
            slope[c] = VSA_PROFILE_QUINTIC_PEAK_D * d;
        }
    } else {
        p = &ex->phase;
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) slope[c] = ex->ch[c].max_slope;
    }
    vsa_phase_stop(p, vsa_profile_stop_ticks(vsa_phase_step(p), slope, ex->cfg.amax, ex->tick_s));
    ex->mode = VSA_MODE_QUICK_STOP;
    ex->stop = VSA_STOP_QUICK;
    ex->diag.quick_stops++;
}

/* Freeze: the set-point stays at the last command, speed 0, at once. */
static void freeze(vsa_exec *ex)
{
    if (!is_moving_mode(ex->mode)) return;
    note_hold_origin(ex);
    vsa_phase_stop(&ex->phase, 0u);
    vsa_phase_stop(&ex->ramp, 0u);
    ex->diag.freezes++;
    if (ex->idle_after_stop) {
        go_idle(ex);
        return;
    }
    ex->mode = VSA_MODE_HOLD;
    ex->stop = VSA_STOP_FREEZE;
}

/* Each fault's trip counter in vsa_exec_diag by fault bit, as its byte offset
 * (one loop instead of a test per fault); FREEZE has none of its own
 * (diag.freezes counts every HOLD entered at once). */
#define TRIP(field) ((uint8_t)offsetof(vsa_exec_diag, field))
#define TRIP_IS_U32(field) _Generic(((vsa_exec_diag *)NULL)->field, uint32_t: 1, default: 0)
_Static_assert(TRIP_IS_U32(watchdog_trips) && TRIP_IS_U32(joint_fault_trips) && TRIP_IS_U32(following_trips) &&
                   TRIP_IS_U32(pos_limit_trips) && TRIP_IS_U32(speed_limit_trips) && TRIP_IS_U32(step_trips) &&
                   TRIP_IS_U32(meas_range_trips) && TRIP_IS_U32(overrun_trips) && TRIP_IS_U32(start_timeouts) &&
                   sizeof(vsa_exec_diag) < 256u,
               "the trip counters are uint32_t at byte offsets below 256");
static const uint8_t trip_counter[VSA_FAULT_COUNT] = {
    TRIP(watchdog_trips), TRIP(joint_fault_trips), TRIP(following_trips), TRIP(pos_limit_trips),
    TRIP(speed_limit_trips), TRIP(step_trips), 0u /* FREEZE: none */, TRIP(meas_range_trips),
    TRIP(overrun_trips), TRIP(start_timeouts)};

static void latch(vsa_exec *ex, uint32_t bits, int32_t channel)
{
    const uint32_t fresh = bits & ~ex->faults & ~VSA_FAULT_FREEZE;
    for (unsigned b = 0; b < VSA_FAULT_COUNT; b++)
        if (fresh & (1u << b)) (*(uint32_t *)(void *)((unsigned char *)&ex->diag + trip_counter[b]))++;
    if (ex->fault_channel < 0 && channel >= 0) ex->fault_channel = channel;
    ex->faults |= bits;
}

/* The reaction the latched faults ask for (vsa_exec.h "Faults"). */
VSA_COLD static void react(vsa_exec *ex)
{
    if (ex->faults & FREEZE_FAULTS) freeze(ex);
    else if (ex->faults & QUICK_STOP_FAULTS) begin_quick_stop(ex);
}

/* ---- step 1: time and feedback bookkeeping -------------------------------- */

static uint32_t note_time(vsa_exec *ex, const vsa_exec_input *in)
{
    const uint32_t elapsed = (in->elapsed_ticks == 0u) ? 1u : in->elapsed_ticks;
    const uint32_t slip = elapsed - 1u;
    ex->diag.ticks++;
    if (slip > 0u) {
        ex->diag.late_calls++;
        ex->diag.slipped_ticks += slip;
        if (slip > ex->diag.max_slip) ex->diag.max_slip = slip;
    }
    uint8_t stale = 0u;
    VSA_UNROLL_SPEED
    for (unsigned j = 0; j < VSA_NUM_JOINTS; j++) {
        if (in->fresh_mask & (1u << j)) {
            ex->fb_age[j] = 0u; /* watchdog_ticks >= 1: never stale */
            ex->fb_seen |= (uint8_t)(1u << j);
        } else {
            ex->fb_age[j] = vsa_sat_add_u32(ex->fb_age[j], elapsed);
            if (ex->fb_age[j] > ex->watchdog_ticks) stale |= (uint8_t)(1u << j);
        }
    }
    ex->fb_stale = stale;
    if (ex->mode == VSA_MODE_WAIT_FEEDBACK) ex->wait_ticks = vsa_sat_add_u32(ex->wait_ticks, elapsed);
    return slip;
}

/* Joints not ready to start: no fresh feedback within the watchdog, a fault
 * flag, or a drive not enabled. */
static uint8_t joints_not_ready(const vsa_exec *ex, const vsa_exec_input *in)
{
    return (uint8_t)(((in->fault_mask | in->disabled_mask | ~ex->fb_seen) & JOINTS_MASK) | ex->fb_stale);
}

/* ---- step 2: monitoring --------------------------------------------------- */

/* Compare every fresh sample with the command that was in force when it was
 * taken; keeps ex->follow_bad (per joint) as the level condition. */
VSA_NOINLINE static void check_following(vsa_exec *ex, const vsa_exec_input *in, int32_t *fch)
{
    const uint32_t disabled = in->disabled_mask & JOINTS_MASK, fresh = in->fresh_mask & ~disabled;
    uint32_t checked = 0u, bad = 0u;      /* bit j: joint j's sample compared; bit c: channel c outside */
    ex->follow_bad &= (uint8_t)~disabled; /* not following by design */
    VSA_UNROLL
    for (unsigned j = 0; j < VSA_NUM_JOINTS; j++) {
        if (!(fresh & (1u << j))) continue;
        const int32_t *t = vsa_follow_at(&ex->history, in->sample_age[j]); /* the command its sample saw */
        if (t == NULL) {
            if (ex->history.count > 0u) ex->diag.following_unchecked++;
            continue;
        }
        checked |= 1u << j;
        for (unsigned c = j; c < VSA_NUM_CHANNELS; c += VSA_NUM_JOINTS) { /* joint j's channels: j, j + 3 */
            const int32_t e = vsa_pos_diff(in->meas[c], t[c]);
            ex->follow_err[c] = e;
            if (ex->follow_window[c] >= 0 && vsa_abs_exceeds32(e, (uint32_t)ex->follow_window[c])) bad |= 1u << c;
        }
    }
    if (checked == 0u) return;
    /* a joint is outside when either of its channels is */
    const uint32_t bad_joints = (bad | (bad >> VSA_NUM_JOINTS)) & JOINTS_MASK;
    ex->follow_bad = (uint8_t)((ex->follow_bad & ~checked) | bad_joints);
    if (bad == 0u || *fch >= 0) return;
    /* the first one in joint order: the lowest bad joint, its primary channel first */
    const unsigned j = vsa_lowest_bit(bad_joints);
    *fch = (int32_t)((bad & (1u << j)) ? j : j + VSA_NUM_JOINTS);
}

/* The level conditions present now (LEVEL_FAULTS bits); *fch gets the first
 * channel of a range or following condition. */
static uint32_t level_conditions(vsa_exec *ex, const vsa_exec_input *in, int32_t *fch)
{
    uint32_t f = ex->fb_stale ? VSA_FAULT_WATCHDOG : 0u;
    if (in->fault_mask & JOINTS_MASK) f |= VSA_FAULT_JOINT;
    /* bit c: channel c's measurement outside meas_lo .. meas_lo + meas_span */
    const uint32_t out_of_range = vsa_outside_mask(in->meas, ex->meas_lo, ex->meas_span);
    if (out_of_range != 0u) {
        f |= VSA_FAULT_MEAS_RANGE;
        if (*fch < 0) *fch = (int32_t)vsa_lowest_bit(out_of_range);
    }
    if (is_enabled_mode(ex->mode)) check_following(ex, in, fch);
    if (ex->follow_bad) f |= VSA_FAULT_FOLLOWING;
    return f;
}

/* Latch what the monitor sees (enabled modes only) and react; returns the
 * level conditions for FAULT_RESET. */
static uint32_t monitor(vsa_exec *ex, const vsa_exec_input *in, uint32_t slip)
{
    int32_t fch = -1;
    uint32_t cond = level_conditions(ex, in, &fch);
    if (!is_enabled_mode(ex->mode)) return cond;
    uint32_t f = cond;
    if (slip > ex->overrun_ticks) f |= VSA_FAULT_OVERRUN;
    if (f != 0u) {
        latch(ex, f, fch);
        react(ex);
    }
    return cond;
}

/* ---- step 3: requests ----------------------------------------------------- */

typedef struct {
    uint32_t accepted, rejected;
    vsa_exec_status reason;
} req_result;

static void accept(req_result *r, uint32_t bit) { r->accepted |= bit; }
static void reject(req_result *r, uint32_t bit, vsa_exec_status why)
{
    r->accepted &= ~bit;
    r->rejected |= bit;
    r->reason = why;
}

static void req_freeze(vsa_exec *ex, req_result *r)
{
    latch(ex, VSA_FAULT_FREEZE, -1);
    if (ex->mode == VSA_MODE_WAIT_FEEDBACK) go_idle(ex);
    freeze(ex);
    accept(r, VSA_REQ_FREEZE);
}

static void req_hold(vsa_exec *ex, req_result *r)
{
    if (!is_enabled_mode(ex->mode)) {
        reject(r, VSA_REQ_HOLD, VSA_EXEC_ERR_STATE);
        return;
    }
    begin_quick_stop(ex);
    accept(r, VSA_REQ_HOLD);
}

static void begin_stop_now(vsa_exec *ex)
{
    vsa_phase_stop(&ex->phase, ex->cfg.slew_ticks);
    ex->stop_at = VSA_STOP_AT_NOW;
    ex->mode = VSA_MODE_STOPPING;
    ex->stop = VSA_STOP_NORMAL;
}

/* STOP (at the boundary) and STOP_NOW: the same in every mode but RUN. */
VSA_COLD static void req_stop(vsa_exec *ex, uint32_t bit, req_result *r)
{
    switch (ex->mode) {
    case VSA_MODE_RUN:
        if (bit == VSA_REQ_STOP_NOW) {
            begin_stop_now(ex);
        } else {
            ex->stop_at = (vsa_exec_stop_boundary(ex) == ex->phase.cycles + 2u) ? VSA_STOP_AT_AFTER_WRAP
                                                                                : VSA_STOP_AT_DECEL_POINT;
            ex->mode = VSA_MODE_STOPPING;
            ex->stop = VSA_STOP_NORMAL;
        }
        break;
    case VSA_MODE_STOPPING:
        if (bit == VSA_REQ_STOP_NOW) begin_stop_now(ex);
        break;
    case VSA_MODE_RAMP: ex->stop_after_ramp = 1u; break;
    case VSA_MODE_QUICK_STOP: ex->idle_after_stop = 1u; break;
    case VSA_MODE_WAIT_FEEDBACK:
    case VSA_MODE_STOPPED:
    case VSA_MODE_HOLD: go_idle(ex); break;
    default: break; /* IDLE: nothing to do */
    }
    accept(r, bit);
}

static void req_fault_reset(vsa_exec *ex, const vsa_exec_input *in, uint32_t cond, req_result *r)
{
    uint32_t keep = cond & LEVEL_FAULTS;
    if (in->requests & VSA_REQ_FREEZE) keep |= VSA_FAULT_FREEZE;
    ex->faults &= keep;
    if (ex->faults == 0u) ex->fault_channel = -1;
    ex->diag.fault_resets++;
    accept(r, VSA_REQ_FAULT_RESET);
}

static void req_resume(vsa_exec *ex, const vsa_exec_input *in, req_result *r)
{
    if (ex->mode != VSA_MODE_HOLD) {
        reject(r, VSA_REQ_RESUME, VSA_EXEC_ERR_STATE);
        return;
    }
    if (ex->faults != 0u) {
        reject(r, VSA_REQ_RESUME, VSA_EXEC_ERR_FAULT_ACTIVE);
        return;
    }
    const uint8_t after = ex->stop_after_ramp;
    if (in->disabled_mask & JOINTS_MASK) {
        reject(r, VSA_REQ_RESUME, VSA_EXEC_ERR_DISABLED);
        return;
    }
    vsa_exec_status s = begin_ramp(ex, in, 0);
    if (s != VSA_EXEC_OK) {
        reject(r, VSA_REQ_RESUME, s);
        return;
    }
    ex->stop_after_ramp = after;
    accept(r, VSA_REQ_RESUME);
}

static void clear_faults(vsa_exec *ex)
{
    ex->faults = 0u;
    ex->fault_channel = -1;
    ex->follow_bad = 0u;
}

static void req_start(vsa_exec *ex, const vsa_exec_input *in, req_result *r)
{
    const uint64_t period = in->period_ns ? in->period_ns : ex->run_period_ns;
    if (ex->mode != VSA_MODE_IDLE && ex->mode != VSA_MODE_STOPPED) {
        reject(r, VSA_REQ_START, VSA_EXEC_ERR_STATE);
        return;
    }
    if (in->requests & VSA_REQ_FREEZE) {
        reject(r, VSA_REQ_START, VSA_EXEC_ERR_FAULT_ACTIVE);
        return;
    }
    vsa_exec_status s = check_period_ch(ex->ch, ex->cfg.vmax, ex->cfg.tick_ns, period, NULL);
    if (s != VSA_EXEC_OK) {
        reject(r, VSA_REQ_START, s);
        return;
    }
    if (ex->mode == VSA_MODE_IDLE) {
        ex->run_period_ns = period;
        (void)vsa_phase_init(&ex->phase, ex->cfg.tick_ns);
        clear_faults(ex);
        ex->stop_after_ramp = 0u;
        ex->wait_ticks = 0u;
        ex->mode = VSA_MODE_WAIT_FEEDBACK;
    } else { /* STOPPED: ramp from the last command, keep the phase */
        if (in->disabled_mask & JOINTS_MASK) {
            reject(r, VSA_REQ_START, VSA_EXEC_ERR_DISABLED);
            return;
        }
        const uint64_t old = ex->run_period_ns;
        ex->run_period_ns = period;
        s = begin_ramp(ex, in, 0);
        if (s != VSA_EXEC_OK) {
            ex->run_period_ns = old;
            reject(r, VSA_REQ_START, s);
            return;
        }
        ex->stop_after_ramp = 0u;
        clear_faults(ex);
    }
    ex->diag.starts++;
    accept(r, VSA_REQ_START);
}

static void req_period(vsa_exec *ex, const vsa_exec_input *in, req_result *r)
{
    vsa_exec_status s = check_period_ch(ex->ch, ex->cfg.vmax, ex->cfg.tick_ns, in->period_ns, NULL);
    if (s != VSA_EXEC_OK) {
        reject(r, VSA_REQ_PERIOD, s);
        return;
    }
    if (ex->mode == VSA_MODE_STOPPING) {
        reject(r, VSA_REQ_PERIOD, VSA_EXEC_ERR_STATE);
        return;
    }
    const uint64_t shorter = (in->period_ns < ex->run_period_ns) ? in->period_ns : ex->run_period_ns;
    ex->run_period_ns = in->period_ns;
    if (ex->mode == VSA_MODE_RUN) (void)vsa_phase_set_period(&ex->phase, in->period_ns, ex->cfg.slew_ticks);
    update_follow_window(ex, shorter, ex->mode == VSA_MODE_RAMP);
    ex->diag.period_changes++;
    accept(r, VSA_REQ_PERIOD);
}

#if VSA_HOT_SWAP
/* Make table nt, with its channels nch, the running one (in IDLE, or at the
 * wrap a pending swap waits for); the caller sets the bounds. */
static void switch_table(vsa_exec *ex, const vsa_table *nt, const vsa_exec_channel nch[VSA_NUM_CHANNELS])
{
    ex->table = nt;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) ex->ch[c] = nch[c];
    ex->pending_table = NULL;
    update_follow_window(ex, ex->run_period_ns, 0);
    ex->diag.table_swaps++;
}

static void req_swap(vsa_exec *ex, const vsa_exec_input *in, req_result *r)
{
    const vsa_table *nt = in->table;
    if (nt == NULL || nt->knots == NULL) {
        reject(r, VSA_REQ_SWAP_TABLE, VSA_EXEC_ERR_NO_TABLE);
        return;
    }
    vsa_exec_channel nch[VSA_NUM_CHANNELS];
    table_channels(nt, nch);
    if (check_period_ch(nch, ex->cfg.vmax, ex->cfg.tick_ns, ex->run_period_ns, NULL) != VSA_EXEC_OK) {
        reject(r, VSA_REQ_SWAP_TABLE, VSA_EXEC_ERR_PERIOD_TOO_SHORT);
        return;
    }
    if (ex->mode == VSA_MODE_IDLE) {
        switch_table(ex, nt, nch);
        update_bounds(ex);
    } else if (!table_compatible(ex->table, nt, ex->cfg.swap_pos_tol, ex->cfg.swap_slope_tol)) {
        reject(r, VSA_REQ_SWAP_TABLE, VSA_EXEC_ERR_TABLE_INCOMPATIBLE);
        return;
    } else {
        ex->pending_table = nt;
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) ex->pending_ch[c] = nch[c];
    }
    accept(r, VSA_REQ_SWAP_TABLE);
}
#else
/* The profile without hot swap (vsa_config.h, VSA_HOT_SWAP): refused, nothing
 * changes; no table is ever pending. */
static void req_swap(vsa_exec *ex, const vsa_exec_input *in, req_result *r)
{
    (void)ex;
    (void)in;
    reject(r, VSA_REQ_SWAP_TABLE, VSA_EXEC_ERR_UNSUPPORTED);
}
#endif

static void handle_requests(vsa_exec *ex, const vsa_exec_input *in, uint32_t cond, req_result *r)
{
    const uint32_t rq = in->requests;
    if (rq == 0u) return; /* most calls */
    if (rq & VSA_REQ_FREEZE) req_freeze(ex, r);
    if (rq & VSA_REQ_HOLD) req_hold(ex, r);
    if (rq & VSA_REQ_STOP_NOW) req_stop(ex, VSA_REQ_STOP_NOW, r);
    if (rq & VSA_REQ_STOP) req_stop(ex, VSA_REQ_STOP, r);
    if (rq & VSA_REQ_FAULT_RESET) req_fault_reset(ex, in, cond, r);
    if (rq & VSA_REQ_RESUME) req_resume(ex, in, r);
    if (rq & VSA_REQ_START) req_start(ex, in, r);
    if (rq & VSA_REQ_PERIOD) req_period(ex, in, r);
    if (rq & VSA_REQ_SWAP_TABLE) req_swap(ex, in, r);
}

/* ---- step 4: motion, one function per mode -------------------------------- */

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
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++)
        ex->turn[c] = vsa_pos_add(ex->turn[c], turns(ex->ch[c].winding));
    ex->diag.cycles++;
    out->cycle_wrapped = 1u;
#if VSA_HOT_SWAP
    if (ex->pending_table != NULL) {
        switch_table(ex, ex->pending_table, ex->pending_ch);
        out->table_swapped = 1u;
    }
#endif
    update_bounds(ex);
    if (ex->stop_at == VSA_STOP_AT_AFTER_WRAP) ex->stop_at = VSA_STOP_AT_DECEL_POINT;
}

/* Advance the phase one tick; handles the wrap. */
static void advance_phase(vsa_exec *ex, vsa_exec_output *out)
{
    if (vsa_phase_tick(&ex->phase)) on_wrap(ex, out);
}

/* Standing at `at`, speed 0. */
static void standstill(const int32_t at[VSA_NUM_CHANNELS], int32_t pos[VSA_NUM_CHANNELS],
                       int32_t vel[VSA_NUM_CHANNELS])
{
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        pos[c] = at[c];
        vel[c] = 0;
    }
}

static void move_wait_feedback(vsa_exec *ex, const vsa_exec_input *in, vsa_exec_output *out, req_result *r,
                               int32_t pos[VSA_NUM_CHANNELS], int32_t vel[VSA_NUM_CHANNELS])
{
    standstill(in->meas, pos, vel);
    const uint8_t missing = joints_not_ready(ex, in);
    out->missing_mask = missing;
    if (missing == 0u) {
        vsa_exec_status s = begin_ramp(ex, in, 1);
        if (s != VSA_EXEC_OK) {
            go_idle(ex);
            reject(r, VSA_REQ_START, s);
        } else {
            ramp_setpoint(ex, pos, vel);
        }
    } else if (ex->wait_ticks > ex->start_timeout_ticks) {
        latch(ex, VSA_FAULT_START_TIMEOUT, -1);
        go_idle(ex);
        reject(r, VSA_REQ_START, VSA_EXEC_ERR_START_TIMEOUT);
    }
}

static void move_ramp(vsa_exec *ex, int32_t pos[VSA_NUM_CHANNELS], int32_t vel[VSA_NUM_CHANNELS])
{
    (void)vsa_phase_tick(&ex->ramp);
    ramp_setpoint(ex, pos, vel);
    if (!ramp_done(ex)) return;
    if (ex->stop_after_ramp) {
        ex->mode = VSA_MODE_STOPPED;
        ex->stop = VSA_STOP_NORMAL;
        ex->diag.stops++;
    } else {
        ex->mode = VSA_MODE_RUN;
        (void)vsa_phase_set_period(&ex->phase, ex->run_period_ns, ex->cfg.slew_ticks);
    }
}

/* STOPPING: a STOP runs on to the point where decelerating over about
 * slew_ticks lands exactly on u = 0 of the boundary vsa_exec_stop_boundary()
 * named; STOP_NOW decelerates wherever it is. */
static void move_stopping(vsa_exec *ex, vsa_exec_output *out, int32_t pos[VSA_NUM_CHANNELS],
                          int32_t vel[VSA_NUM_CHANNELS])
{
    if (ex->stop_at == VSA_STOP_AT_DECEL_POINT && ex->phase.f > 0u) {
        uint64_t remaining = (uint64_t)0u - ex->phase.q;
        uint64_t d = vsa_phase_stop_distance(&ex->phase, ex->cfg.slew_ticks);
        if (remaining <= d + ex->phase.f || d == UINT64_MAX) {
            (void)vsa_phase_stop_exact(&ex->phase, remaining);
            ex->stop_at = VSA_STOP_AT_ONTO_BOUNDARY;
        }
    }
    advance_phase(ex, out);
    if (ex->stop_at == VSA_STOP_AT_ONTO_BOUNDARY) {
        /* Land on the boundary: clamp a rounding overshoot back to u = 0, or
         * complete the last units of 2^-64 a cycle the integer steps left
         * (< one unit per slew tick). */
        if (out->cycle_wrapped) {
            ex->phase.q = 0u;
            vsa_phase_stop(&ex->phase, 0u);
        } else if (vsa_phase_stopped(&ex->phase) && (uint64_t)0u - ex->phase.q <= (UINT64_C(1) << 40)) {
            ex->phase.q = 0u;
            ex->phase.cycles++;
            on_wrap(ex, out);
        }
    }
    path_setpoint(ex, pos, vel);
    if ((ex->stop_at == VSA_STOP_AT_NOW || ex->stop_at == VSA_STOP_AT_ONTO_BOUNDARY) &&
        vsa_phase_stopped(&ex->phase)) {
        ex->mode = VSA_MODE_STOPPED;
        ex->stop_at = VSA_STOP_AT_NOW;
        ex->diag.stops++;
    }
}

static void move_quick_stop(vsa_exec *ex, vsa_exec_output *out, int32_t pos[VSA_NUM_CHANNELS],
                            int32_t vel[VSA_NUM_CHANNELS])
{
    const vsa_phase *p = ex->stop_on_ramp ? &ex->ramp : &ex->phase;
    if (ex->stop_on_ramp) {
        (void)vsa_phase_tick(&ex->ramp);
        ramp_setpoint(ex, pos, vel);
    } else {
        advance_phase(ex, out);
        path_setpoint(ex, pos, vel);
    }
    if (!vsa_phase_stopped(p)) return;
    if (ex->idle_after_stop) {
        go_idle(ex);
    } else {
        ex->mode = VSA_MODE_HOLD;
    }
}

/* In HOLD, a disabled drive's channels follow its measurement, so that it is
 * enabled again with its target at its actual position (HOLD is left only by
 * RESUME, refused while a drive is disabled, or into IDLE: the set-point never
 * has to come back from there); returns the channels so mirrored. */
static uint32_t mirror_disabled(const vsa_exec *ex, const vsa_exec_input *in, int32_t pos[VSA_NUM_CHANNELS])
{
    uint32_t mirrored = 0u;
    if (ex->mode != VSA_MODE_HOLD) return 0u;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        if (!(in->disabled_mask & (1u << (c % VSA_NUM_JOINTS)))) continue;
        pos[c] = in->meas[c];
        mirrored |= 1u << c;
    }
    return mirrored;
}

/* The mode's set-point, one tick on; returns the channels that mirror a
 * disabled drive's measurement (exempt from the command checks). */
static uint32_t move(vsa_exec *ex, const vsa_exec_input *in, vsa_exec_output *out, req_result *r,
                     int32_t pos[VSA_NUM_CHANNELS], int32_t vel[VSA_NUM_CHANNELS])
{
    switch (ex->mode) {
    case VSA_MODE_IDLE: standstill(in->meas, pos, vel); break;
    case VSA_MODE_WAIT_FEEDBACK: move_wait_feedback(ex, in, out, r, pos, vel); break;
    case VSA_MODE_RAMP: move_ramp(ex, pos, vel); break;
    case VSA_MODE_RUN:
        advance_phase(ex, out);
        path_setpoint(ex, pos, vel);
        break;
    case VSA_MODE_STOPPING: move_stopping(ex, out, pos, vel); break;
    case VSA_MODE_STOPPED:
        path_setpoint(ex, pos, vel);
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) vel[c] = 0;
        break;
    case VSA_MODE_QUICK_STOP: move_quick_stop(ex, out, pos, vel); break;
    case VSA_MODE_HOLD:
    default: standstill(ex->cmd_pos, pos, vel); break; /* standing at the last command */
    }
    return mirror_disabled(ex, in, pos);
}

/* ---- step 5: command checks, the step bound last ------------------------- */

static void check_command(vsa_exec *ex, uint32_t mirrored, int32_t pos[VSA_NUM_CHANNELS],
                          int32_t vel[VSA_NUM_CHANNELS])
{
    if (!is_enabled_mode(ex->mode)) return; /* IDLE, WAIT_FEEDBACK mirror the measurement */
    /* bit c of each mask: channel c breaks that check (vsa_exec.h, step 5); one
     * loop per check keeps each loop in registers */
    uint32_t lim = 0u, speed = 0u, step = 0u;
    /* the path set-point's proofs (path_setpoint) hold while nothing changed
     * it: mirroring happens in HOLD only, which has no path set-point */
    if (ex->tick_lim_proven != (1u << VSA_NUM_CHANNELS) - 1u) /* on the in-cycle value: cmd_base holds the turns */
        lim = vsa_outside_mask(pos, ex->cmd_base, ex->cmd_span);
    if (!ex->tick_speed_proven) {
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++)
            if (vsa_abs32u(vel[c]) > ex->vel_lim[c]) speed |= 1u << c;
    }
    if (ex->enabled) step = vsa_exceeds_mask(pos, ex->cmd_pos, ex->step_max);
    lim &= ~mirrored;
    speed &= ~mirrored;
    step &= ~mirrored;
    const uint32_t any = lim | speed | step;
    if (any == 0u) return;
    latch(ex, (lim ? VSA_FAULT_POS_LIMIT : 0u) | (speed ? VSA_FAULT_SPEED_LIMIT : 0u) | (step ? VSA_FAULT_STEP : 0u),
          (int32_t)vsa_lowest_bit(any));
    freeze(ex);
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) {
        if (!(mirrored & (1u << c))) pos[c] = ex->cmd_pos[c]; /* the last command that passed */
        vel[c] = 0;
    }
}

/* ---- step 6: outputs ------------------------------------------------------ */

/* Everything of *out but the fields move() sets (cycle_wrapped, table_swapped,
 * missing_mask) and the command itself, which is already in out->pos/vel. */
static void finish(vsa_exec *ex, const vsa_exec_input *in, const req_result *r, uint32_t slip, vsa_exec_output *out)
{
    const uint8_t enable = is_enabled_mode(ex->mode) ? 1u : 0u;
    vsa_copy_channels(ex->cmd_pos, out->pos);
    vsa_copy_channels(out->follow_err, ex->follow_err);
    if (!enable)
        for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) out->vel[c] = 0;
    if (!enable) vsa_follow_forget(&ex->history);
    else if (in->cmd_tick) vsa_follow_push(&ex->history, out->pos);
    ex->enabled = enable;
    ex->diag.requests_accepted += vsa_popcount32(r->accepted);
    ex->diag.requests_rejected += vsa_popcount32(r->rejected);
    out->enable = enable;
    out->mode = ex->mode;
    out->stop = ex->stop;
    out->faults = ex->faults;
    out->fault_channel = ex->fault_channel;
    out->slipped_ticks = slip;
    out->cmd_seq = ex->history.seq;
    out->phase_q = ex->phase.q;
    out->cycles = ex->phase.cycles;
    out->rate = phase_rate(ex);
    out->accepted = r->accepted;
    out->rejected = r->rejected;
    out->reject_reason = r->reason;
}

/* restrict: *ex, *in and *out never overlap (vsa_exec.h), so a store to one
 * does not make the compiler load the others again (5 % of the host's
 * instructions per tick). */
void vsa_exec_step(vsa_exec *restrict ex, const vsa_exec_input *restrict in, vsa_exec_output *restrict out)
{
    if (ex == NULL || in == NULL || out == NULL || ex->table == NULL) return;
    /* every other field of *out is written below (finish) */
    out->cycle_wrapped = 0u;
    out->table_swapped = 0u;
    out->missing_mask = 0u;
    req_result r = {0u, 0u, VSA_EXEC_OK};
    ex->tick_lim_proven = 0u; /* set by a path set-point */
    ex->tick_speed_proven = 0u;

    const uint32_t slip = note_time(ex, in);
    const uint32_t cond = monitor(ex, in, slip);
    handle_requests(ex, in, cond, &r);
    /* the set-point is built in out->pos/vel and checked there */
    const uint32_t mirrored = move(ex, in, out, &r, out->pos, out->vel);
    check_command(ex, mirrored, out->pos, out->vel);
    finish(ex, in, &r, slip, out);
}

/* ---- names ---------------------------------------------------------------- */
/* Each table an array of characters, not pointers to string literals: the
 * literals of a file share one section, which the linker keeps whole when any
 * is used, while each table is its own, dropped when unused (an MCU image that
 * names only modes keeps only the modes). */

const char *vsa_mode_name(unsigned mode)
{
    static const char names[VSA_MODE_COUNT][14] = {"IDLE",    "WAIT_FEEDBACK", "RAMP", "RUN",
                                                   "STOPPING", "STOPPED",      "HOLD", "QUICK_STOP"};
    static const char unknown[] = "?";
    return (mode < (unsigned)VSA_MODE_COUNT) ? names[mode] : unknown;
}

const char *vsa_stop_name(unsigned stop)
{
    static const char names[VSA_STOP_COUNT][7] = {"NONE", "NORMAL", "QUICK", "FREEZE"};
    static const char unknown[] = "?";
    return (stop < (unsigned)VSA_STOP_COUNT) ? names[stop] : unknown;
}

const char *vsa_exec_strerror(vsa_exec_status s)
{
    static const char msg[VSA_EXEC_STATUS_COUNT + 1][56] = {
        "ok",
        "NULL argument",
        "configuration value out of range",
        "request not allowed in the current mode",
        "period outside the representable range",
        "period too short for the actuator speed limits",
        "a fault is latched or its condition persists",
        "measured position outside the table's limits",
        "new table not continuous with the running one at u = 0",
        "no table given",
        "no feedback from every joint within the start timeout",
        "ramp too long",
        "a joint's drive is not enabled",
        "request not in this build (VSA_HOT_SWAP 0)",
        "unknown executor status",
    };
    return msg[((unsigned)s < (unsigned)VSA_EXEC_STATUS_COUNT) ? (unsigned)s : (unsigned)VSA_EXEC_STATUS_COUNT];
}

const char *vsa_fault_names(uint32_t faults, char *buf, unsigned n)
{
    static const char names[VSA_FAULT_COUNT][14] = {"WATCHDOG",   "JOINT",  "FOLLOWING", "POS_LIMIT",
                                                    "SPEED_LIMIT", "STEP",  "FREEZE",    "MEAS_RANGE",
                                                    "OVERRUN",    "START_TIMEOUT"};
    static const char empty[] = "";
    unsigned k = 0;
    if (buf == NULL || n == 0u) return empty;
    for (unsigned b = 0; b < VSA_FAULT_COUNT; b++) {
        if (!(faults & (1u << b))) continue;
        const char *s = names[b];
        if (k > 0u && k + 1u < n) buf[k++] = '|';
        while (*s && k + 1u < n) buf[k++] = *s++;
    }
    buf[k] = '\0';
    return buf;
}
