/*
 * exec_fuzz.c -- libFuzzer target for the executor state machine: arbitrary
 * sequences of measurements, freshness and fault bits, and requests (start,
 * stops, hold, resume, period changes, table swaps) on a valid table.
 *
 * Spec: SYSTEM.md "Executor" (safety: per-channel position and speed limits,
 * hold on faults). Checked on every tick besides "no crash, no UB": outputs are
 * finite; a commanded speed never exceeds vmax; in HOLD the speed is 0 and the
 * set-point does not move; in RUN the set-point moves at most vmax * tick per
 * tick; the counters never go down.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "table_writer.h"
#include "vsa_exec.h"
#include "vsa_interp.h"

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

static int finite_(double d) { return d == d && d < 1e300 && d > -1e300; }

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    vsa_exec_config cfg;
    vsa_exec_config_default(&cfg);
    for (int c = 0; c < VSA_NUM_CHANNELS; c++) cfg.vmax[c] = 10.0, cfg.tracking_limit[c] = (c == 2) ? 0.5 : 0.0;
    cfg.slew_ticks = 50;
    cfg.ramp_min_ticks = 10;
    cfg.watchdog_ticks = 5;
    vsa_exec ex;
    if (vsa_exec_init(&ex, &cfg, &g_tab[0]) != VSA_EXEC_OK) abort();
    vsa_exec_input in;
    memset(&in, 0, sizeof in);
    vsa_table_eval(&g_tab[0], 0.0, in.meas, NULL);
    vsa_exec_output out, prev;
    memset(&prev, 0, sizeof prev);
    vsa_exec_diag d0 = ex.diag;
    static const uint64_t periods[8] = {0, 1000, 100000000ull, 1500000000ull, 2000000000ull, 2500000000ull,
                                        4000000000ull, UINT64_MAX};
    for (size_t i = 0; i + 4 <= size; i += 4) {
        const uint8_t *b = data + i;
        /* each input byte group drives one burst of ticks */
        unsigned burst = 1u + (b[3] & 0x3Fu) * 4u;
        for (unsigned k = 0; k < burst; k++) {
            in.fresh_mask = (uint8_t)(b[0] & 7u);
            in.fault_mask = (uint8_t)((b[0] >> 3) & 1u ? 4u : 0u);
            in.requests = (k == 0) ? (uint32_t)(b[1] & 0x7Fu) : 0u;
            in.period_ns = periods[b[2] & 7u];
            in.table = (b[2] & 8u) ? &g_tab[(b[2] >> 4) & 1u] : NULL;
            if ((b[0] >> 4) == 15u) in.meas[(b[2] >> 5) % 6] = NAN;
            vsa_exec_step(&ex, &in, &out);
            for (int c = 0; c < VSA_NUM_CHANNELS; c++) {
                if (!finite_(out.pos[c]) || !finite_(out.vel[c])) abort();
                if (!(fabs(out.vel[c]) <= cfg.vmax[c] * (1.0 + 1e-9))) abort();
                if (out.mode == VSA_MODE_HOLD && (out.vel[c] != 0.0 || (prev.mode == VSA_MODE_HOLD && out.pos[c] != prev.pos[c])))
                    abort();
                if (out.mode == VSA_MODE_RUN && prev.mode == VSA_MODE_RUN &&
                    fabs(out.pos[c] - prev.pos[c]) > cfg.vmax[c] * 1e-3 * 1.01)
                    abort();
            }
            vsa_exec_diag d1 = ex.diag;
            if (d1.ticks < d0.ticks || d1.cycles < d0.cycles || d1.holds < d0.holds ||
                d1.requests_accepted < d0.requests_accepted || d1.requests_rejected < d0.requests_rejected)
                abort();
            d0 = d1;
            prev = out;
            /* the plant follows the command with a lag; a perturbation byte pushes it */
            for (int c = 0; c < VSA_NUM_CHANNELS; c++) {
                if (!finite_(in.meas[c])) in.meas[c] = out.pos[c];
                if (out.enable) in.meas[c] += 0.5 * (out.pos[c] - in.meas[c]);
            }
            if ((b[0] >> 4) == 14u) in.meas[b[3] % 6] += 0.3;
        }
    }
    return 0;
}
