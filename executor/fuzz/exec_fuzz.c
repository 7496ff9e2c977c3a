/*
 * exec_fuzz.c -- libFuzzer target for the executor state machine: arbitrary
 * sequences of measurements (counts, near the int32 wrap included), freshness,
 * fault and disabled bits, sample ages, elapsed ticks (stalls), command ticks
 * and requests (start, stops, hold, freeze, fault reset, resume, period
 * changes, table swaps) on a valid table.
 *
 * Spec: SYSTEM.md "Executor", "Motion safety". Checked on every call besides
 * "no crash, no UB" (vsa_exec.h states each):
 * - the step bound: between consecutive enabled outputs no channel moves more
 *   than floor(vmax * tick) + 1 counts (computed here, not read from the core),
 *   except a disabled drive's channels mirroring its measurement in HOLD;
 * - the speed limit |vel| <= vmax + 1 and a finite, non-negative phase rate;
 * - in HOLD the speed is 0 and the set-point stands (the same exception);
 * - a latched fault is only cleared by FAULT_RESET or a START taken;
 * - with a fault latched the set-point is not moving on its own: the mode is
 *   IDLE, QUICK_STOP or HOLD;
 * - enable is 1 exactly in the enabled modes; mode and stop kind in range;
 * - the counters never go down.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "table_writer.h"
#include "vsa_exec.h"
#include "vsa_interp.h"
#include "vsa_ref.h"

static uint8_t *g_buf[2];
static vsa_table g_tab[2];

static void build(int i, double amp)
{
    enum { N = 201 };
    static double u[N], phi[N * 6];
    for (int r = 0; r < N; r++) {
        double x = (r == N - 1) ? 1.0 : (double)r / (N - 1), w = 2 * M_PI * x;
        u[r] = x;
        phi[r * 6 + 0] = -M_PI + w + 0.4 * sin(w);
        phi[r * 6 + 1] = amp * sin(w + 1.0) + 0.5;
        phi[r * 6 + 2] = 0.6 * cos(w - 0.3) + 0.1 * sin(5 * w);
        for (int j = 0; j < 3; j++) phi[r * 6 + 3 + j] = 0.78 + 0.45 * sin(w + 0.7 * j);
    }
    vsa_writer_params p;
    vsa_writer_params_default(&p);
    size_t len;
    vsa_writer_report rep;
    if (vsa_table_build(u, phi, N, &p, &g_buf[i], &len, &rep) != VSA_WRITER_OK) abort();
    if (vsa_table_open(&g_tab[i], g_buf[i], len, NULL) != VSA_TABLE_OK) abort();
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc, (void)argv;
    build(0, 0.8);
    build(1, 0.81); /* close but not equal: swaps may be refused or accepted */
    return 0;
}

static int diag_went_down(const vsa_exec_diag *a, const vsa_exec_diag *b)
{
    return b->ticks < a->ticks || b->cycles < a->cycles || b->slipped_ticks < a->slipped_ticks ||
           b->late_calls < a->late_calls || b->max_slip < a->max_slip ||
           b->requests_accepted < a->requests_accepted || b->requests_rejected < a->requests_rejected ||
           b->quick_stops < a->quick_stops || b->freezes < a->freezes || b->watchdog_trips < a->watchdog_trips ||
           b->joint_fault_trips < a->joint_fault_trips || b->following_trips < a->following_trips ||
           b->pos_limit_trips < a->pos_limit_trips || b->speed_limit_trips < a->speed_limit_trips ||
           b->step_trips < a->step_trips || b->meas_range_trips < a->meas_range_trips ||
           b->overrun_trips < a->overrun_trips || b->start_timeouts < a->start_timeouts ||
           b->following_unchecked < a->following_unchecked || b->fault_resets < a->fault_resets ||
           b->period_changes < a->period_changes || b->table_swaps < a->table_swaps || b->starts < a->starts ||
           b->stops < a->stops;
}

/* Channel c of the output mirrors a disabled drive (exempt from the step bound). */
static int mirroring(const vsa_exec_input *in, const vsa_exec_output *out, int c)
{
    return (in->disabled_mask & (1u << (c % VSA_NUM_JOINTS))) && out->mode == VSA_MODE_HOLD;
}

/* A broken invariant: say which, on which call, then crash for libFuzzer. */
static void fail(const char *what, const vsa_exec_output *prev, const vsa_exec_output *out, int c)
{
    char fp[96], fo[96];
    fprintf(stderr, "exec_fuzz: %s (channel %d): %s -> %s, faults %s -> %s, pos %ld -> %ld, accepted 0x%x rejected 0x%x\n", what, c,
            vsa_mode_name(prev->mode), vsa_mode_name(out->mode), vsa_fault_names(prev->faults, fp, sizeof fp),
            vsa_fault_names(out->faults, fo, sizeof fo), c >= 0 ? (long)prev->pos[c] : 0L,
            c >= 0 ? (long)out->pos[c] : 0L, (unsigned)out->accepted, (unsigned)out->rejected);
    abort();
}

static void check(const vsa_exec_config *cfg, const int32_t step_max[VSA_NUM_CHANNELS], const vsa_exec_input *in,
                  const vsa_exec_output *prev, const vsa_exec_output *out, int start_taken)
{
    if (out->mode >= VSA_MODE_COUNT || out->stop >= VSA_STOP_COUNT) fail("mode or stop out of range", prev, out, -1);
    const int enabled_mode = out->mode != VSA_MODE_IDLE && out->mode != VSA_MODE_WAIT_FEEDBACK;
    if (out->enable != enabled_mode) fail("enable disagrees with the mode", prev, out, -1);
    if (!isfinite(out->rate) || out->rate < 0.0f) fail("phase rate not finite", prev, out, -1);
    for (int c = 0; c < VSA_NUM_CHANNELS; c++) {
        if (llabs((long long)out->vel[c]) > (long long)cfg->vmax[c] + 1) fail("speed above vmax", prev, out, c);
        if (out->enable && prev->enable && !mirroring(in, out, c) &&
            llabs((long long)vsa_pos_diff(out->pos[c], prev->pos[c])) > step_max[c])
            fail("step bound broken", prev, out, c);
        if (out->mode == VSA_MODE_HOLD) {
            if (out->vel[c] != 0) fail("speed in HOLD", prev, out, c);
            if (prev->mode == VSA_MODE_HOLD && !mirroring(in, out, c) && out->pos[c] != prev->pos[c])
                fail("set-point moved in HOLD", prev, out, c);
        }
    }
    /* a START taken (diag.starts counts it) clears the faults, also when the
     * ramp it begins is refused in the same call (START then reported refused) */
    const uint32_t cleared = prev->faults & ~out->faults;
    if (cleared && !(in->requests & VSA_REQ_FAULT_RESET) && !start_taken)
        fail("fault cleared without FAULT_RESET or START", prev, out, -1);
    if (out->faults != 0u && out->mode != VSA_MODE_IDLE && out->mode != VSA_MODE_QUICK_STOP &&
        out->mode != VSA_MODE_HOLD)
        fail("moving with a fault latched", prev, out, -1);
    if ((out->accepted & out->rejected) != 0u) fail("a request both accepted and refused", prev, out, -1);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    vsa_exec_config cfg;
    vsa_exec_config_default(&cfg);
    for (int c = 0; c < VSA_NUM_CHANNELS; c++) {
        cfg.vmax[c] = vsa_pos_from_rad(10.0);
        cfg.amax[c] = vsa_pos_from_rad(200.0);
        cfg.following_window[c] = (c == 2) ? vsa_pos_from_rad(0.5) : 0;
    }
    cfg.slew_ticks = 50;
    cfg.ramp_min_ticks = 10;
    cfg.watchdog_periods = 3;
    cfg.start_timeout_periods = 20;
    vsa_exec ex;
    if (vsa_exec_init(&ex, &cfg, &g_tab[0]) != VSA_EXEC_OK) abort();
    int32_t step_max[VSA_NUM_CHANNELS];
    for (int c = 0; c < VSA_NUM_CHANNELS; c++)
        step_max[c] = (int32_t)((uint64_t)cfg.vmax[c] * cfg.tick_ns / 1000000000u + 1u);
    vsa_exec_input in;
    memset(&in, 0, sizeof in);
    double p0[VSA_NUM_CHANNELS];
    vsa_ref_eval(&g_tab[0], 0.0, p0, NULL);
    for (int c = 0; c < VSA_NUM_CHANNELS; c++) in.meas[c] = vsa_pos_from_rad(p0[c]);
    vsa_exec_output out, prev;
    memset(&prev, 0, sizeof prev);
    vsa_exec_diag d0 = ex.diag;
    static const uint64_t periods[8] = {0, 1000, 100000000ull, 1500000000ull, 2000000000ull, 2500000000ull,
                                        4000000000ull, UINT64_MAX};
    const uint32_t elapsed_of[4] = {1u, 2u, ex.overrun_ticks + 1u, 1000u};
    uint64_t calls = 0;
    for (size_t i = 0; i + 6 <= size; i += 6) {
        const uint8_t *b = data + i;
        /* each group of six bytes drives one burst of calls */
        const unsigned burst = 1u + (b[3] & 0x3Fu) * 4u;
        for (unsigned k = 0; k < burst; k++) {
            in.fresh_mask = (uint8_t)(b[0] & 7u);
            in.fault_mask = (b[0] & 0x08u) ? 4u : 0u;
            in.disabled_mask = (b[0] & 0x10u) ? (uint8_t)(1u << (b[5] % 3u)) : 0u;
            in.requests = (k == 0) ? ((uint32_t)b[1] | ((uint32_t)(b[2] & 1u) << 8)) : 0u;
            in.period_ns = periods[(b[2] >> 1) & 7u];
            in.table = (b[2] & 0x10u) ? &g_tab[(b[2] >> 5) & 1u] : NULL;
            in.elapsed_ticks = (k == 0 || (b[4] & 0x80u)) ? elapsed_of[(b[2] >> 6) & 3u] : 1u;
            if ((b[4] & 0x40u) && k == 1) in.elapsed_ticks = 0u;
            in.cmd_tick = (uint8_t)(calls % cfg.cmd_period_ticks == 0u);
            for (int j = 0; j < VSA_NUM_JOINTS; j++) in.sample_age[j] = (uint8_t)((b[4] >> (2 * j)) & 3u) * 3u;
            vsa_exec_step(&ex, &in, &out);
            calls++;
            vsa_exec_diag d1 = ex.diag;
            check(&cfg, step_max, &in, &prev, &out, d1.starts != d0.starts);
            if (diag_went_down(&d0, &d1)) abort();
            d0 = d1;
            prev = out;
            /* the plant follows the command with a lag; perturbations push it,
             * or put a joint at the far ends of the counter */
            for (int c = 0; c < VSA_NUM_CHANNELS; c++)
                if (out.enable) in.meas[c] = vsa_pos_add(in.meas[c], vsa_pos_diff(out.pos[c], in.meas[c]) / 2);
            const int ch = b[5] % 6;
            switch (b[0] >> 5) {
            case 5: in.meas[ch] = vsa_pos_add(in.meas[ch], (int32_t)((int8_t)b[5]) * 4096); break;
            case 6: in.meas[ch] = vsa_pos_add(in.meas[ch], VSA_POS_PER_TURN * (int32_t)((b[5] >> 3) - 16)); break;
            case 7: in.meas[ch] = (b[5] & 0x80u) ? INT32_MAX - (int32_t)(b[5] & 0x7Fu) : INT32_MIN + (int32_t)b[5]; break;
            default: break;
            }
        }
    }
    return 0;
}
