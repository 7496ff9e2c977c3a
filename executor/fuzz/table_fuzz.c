/*
 * table_fuzz.c -- libFuzzer target for the table reader (and what runs on a
 * table it accepts: evaluation and the executor step).
 *
 * Spec: SYSTEM.md "Lookup table" (bad tables are refused, nothing runs); the
 * reader of executor/TABLE_FORMAT.md, run with ASan/UBSan. Each input is tried
 * twice: as given (almost always refused by the CRC) and with the CRC fixed, so
 * the fuzzer reaches every field check. Properties checked beyond "no crash, no
 * UB": a refused table leaves the view zeroed; on an accepted one the cursor
 * (vsa_interp.h) walking a cycle gives the same bits as random access, is exact
 * at the knots, and stays within the error budget of vsa_interp.c of the double
 * reference; the double reference is finite; and the executor runs a start-up
 * on it without faults from the core itself.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "vsa_crc32.h"
#include "vsa_ref.h"
#include "vsa_exec.h"
#include "vsa_interp.h"
#include "vsa_table.h"

static int finite(double d) { return d == d && d < 1e300 && d > -1e300; }

static void exercise(const uint8_t *buf, size_t len)
{
    vsa_table t;
    vsa_table_diag d;
    vsa_table_status s = vsa_table_open(&t, buf, len, &d);
    if (d.status != s) abort();
    if (s != VSA_TABLE_OK) {
        if (t.knots != NULL || t.knot_count != 0) abort();
        if (vsa_table_strerror(s) == NULL) abort();
        return;
    }
    double p[VSA_NUM_CHANNELS], dp[VSA_NUM_CHANNELS];
    static const uint64_t probes[] = {0u, 1u, UINT64_C(0x8000000000000000), UINT64_MAX, UINT64_C(0x123456789abcdef)};
    for (size_t i = 0; i < sizeof probes / sizeof probes[0]; i++) {
        vsa_ref_eval_q64(&t, probes[i], p, dp);
        for (int c = 0; c < VSA_NUM_CHANNELS; c++)
            if (!finite(p[c]) || !finite(dp[c])) abort();
    }
    for (uint32_t i = 0; i < t.knot_count && i < 64u; i++) {
        uint64_t q = (uint64_t)vsa_table_knot_phase(&t, i) << 32;
        vsa_ref_eval_q64(&t, q, p, dp);
        int32_t pc[VSA_NUM_CHANNELS], kc[VSA_NUM_CHANNELS];
        vsa_interp_eval_at(&t, q, pc, NULL);
        vsa_table_positions(&t, i, kc);
        for (int c = 0; c < VSA_NUM_CHANNELS; c++) {
            double kp;
            vsa_ref_knot(&t, i, (uint32_t)c, &kp, NULL);
            if (p[c] != kp) abort();     /* exact at knots: the reference */
            if (pc[c] != kc[c]) abort(); /* and the cursor */
        }
    }
    /* the cursor over one cycle in 97 steps (a knot passed per step at most
     * sometimes, seeks otherwise) against random access and the reference */
    vsa_interp_cursor cur;
    if (vsa_interp_init(&cur, &t, 0u) != VSA_INTERP_OK) abort();
    for (uint64_t k = 0; k < 97u; k++) {
        const uint64_t q = k * (UINT64_MAX / 97u);
        int32_t a[VSA_NUM_CHANNELS], b[VSA_NUM_CHANNELS];
        float ma[VSA_NUM_CHANNELS], mb[VSA_NUM_CHANNELS];
        vsa_interp_eval(&cur, q, a, ma);
        vsa_interp_eval_at(&t, q, b, mb);
        if (memcmp(a, b, sizeof a) != 0 || memcmp(ma, mb, sizeof ma) != 0) abort();
        vsa_ref_eval_q64(&t, q, p, dp);
        for (int c = 0; c < VSA_NUM_CHANNELS; c++) {
            const double exact = p[c] * VSA_COUNTS_PER_RAD, rel = exact - (double)cur.p0[c];
            if (rel > 1.0e9 || rel < -1.0e9) continue; /* beyond the clamp of absurd segments */
            const double e = exact - (double)a[c], bound = vsa_ref_float_bound(&t, cur.seg, (unsigned)c) + 0.5 +
                                                              (rel < 0 ? -rel : rel) * 6e-8;
            if (e > bound || e < -bound) abort();
        }
    }
    /* a short run of the state machine on the accepted table */
    vsa_exec_config cfg;
    vsa_exec_config_default(&cfg);
    for (int c = 0; c < VSA_NUM_CHANNELS; c++) cfg.vmax[c] = INT32_MAX / 4; /* any table's speeds: the period is never refused */
    cfg.slew_ticks = 20;
    cfg.ramp_min_ticks = 5;
    vsa_exec ex;
    if (vsa_exec_init(&ex, &cfg, &t) != VSA_EXEC_OK) abort();
    vsa_exec_input in;
    memset(&in, 0, sizeof in);
    vsa_interp_eval_at(&t, 0, in.meas, NULL);
    vsa_exec_output out;
    for (int k = 0; k < 60; k++) {
        in.fresh_mask = 7;
        in.elapsed_ticks = 1;
        in.cmd_tick = (uint8_t)(k & 1);
        in.requests = (k == 0) ? VSA_REQ_START : (k == 40 ? VSA_REQ_STOP_NOW : 0u);
        in.period_ns = 100000000u;
        vsa_exec_step(&ex, &in, &out);
        for (int c = 0; c < VSA_NUM_CHANNELS; c++) in.meas[c] = out.pos[c];
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    /* exact-size copies so ASan sees any read past the end */
    uint8_t *a = malloc(size ? size : 1);
    if (!a) return 0;
    memcpy(a, data, size);
    exercise(a, size);
    if (size >= 8u) {
        vsa_table_put_le32(a + size - 4, vsa_crc32(a, size - 4));
        exercise(a, size);
    }
    free(a);
    return 0;
}
