/*
 * run.c -- the scenario the Cortex-M4F image runs, and the host build of the
 * same file: open the table in flash, evaluate it with the cursor for two cycles,
 * then run the executor's step function for a few thousand ticks (start, ramp,
 * run, a period change, a stop at the cycle boundary) with the joints following
 * the commands, encoding a command period every second tick (those calls are
 * the command ticks; every call has fresh feedback, so the following monitor
 * checks every call); then one table swap request, whose outcome must match
 * the build's profile (vsa_config.h, VSA_HOT_SWAP).
 *
 * Spec: SYSTEM.md "Executor" (linked into a small image and run on an emulated
 * M4, compared with the host build tick by tick); executor/m4/README.md.
 *
 * Output, one line per event, every value as the hex of its bytes so the M4 and
 * the host are compared bit for bit: "E k pos slope" per evaluation, "T k mode
 * pos vel" per tick; then sizes and the stack used. The instruction counter's
 * regions (executor/m4/insn_count.c) are the enum below.
 */
#include <stddef.h>
#include <stdint.h>

#include "platform.h"
#include "co_frame.h"
#include "co_pdo.h"
#include "vsa_exec.h"
#include "vsa_interp.h"
#include "vsa_phase.h"
#include "vsa_table.h"

/* Regions of the instruction counter: marker 2r begins region r, 2r + 1 ends it. */
enum {
    R_EMPTY = 0,      /* nothing: the markers' own overhead */
    R_NOP1000 = 1,    /* exactly 1000 instructions: checks the counter */
    R_OPEN = 2,       /* vsa_table_open of the table in flash */
    R_EVAL = 3,       /* vsa_interp_eval, six channels, in the executor's order */
    R_ENCODE = 4,     /* one command period: SYNC and the three joints' commands */
    R_STEP = 5,       /* vsa_exec_step, + the mode before the step (VSA_MODE_*) */
    R_SEEK = 5 + VSA_MODE_COUNT, /* vsa_interp_seek at a random phase */
};
_Static_assert(R_SEEK < 32, "the counter has 32 regions");
/* The command a joint receives is one channel pair of the executor's output. */
/* PROTOCOL.md: one two-axis CiA 402 drive per joint, axis 1 the primary actuator, axis 2 the VSA actuator */
_Static_assert(2 * VSA_NUM_JOINTS == VSA_NUM_CHANNELS, "each joint's drive carries its two channels");

#define EVAL_TICKS 4000u  /* two cycles at 2000 ticks per cycle */
#define STEP_TICKS 9000u  /* ramp from 0 (about 2.3 s), then cycles of 4 s */

static void put(const char *s)
{
    size_t n = 0;
    while (s[n] != '\0') n++;
    plat_write(s, n);
}

static void put_u32(uint32_t v)
{
    char b[11];
    int i = 10;
    b[i] = '\0';
    do {
        b[--i] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v != 0u);
    put(b + i);
}

/* The bytes of an object as hex, in memory order (both builds are little-endian). */
static void put_hex(const void *p, size_t n)
{
    static const char digits[] = "0123456789abcdef";
    const uint8_t *b = (const uint8_t *)p;
    char s[2];
    plat_write(" ", 1);
    for (size_t i = 0; i < n; i++) {
        s[0] = digits[b[i] >> 4];
        s[1] = digits[b[i] & 15u];
        plat_write(s, 2);
    }
}

/* "region R NAME": what the instruction counter's region R measures. */
static void put_region(unsigned r, const char *name, const char *suffix)
{
    put("region ");
    put_u32(r);
    put(" ");
    put(name);
    put(suffix);
    put("\n");
}

static void begin(unsigned r) { plat_mark(2u * r); }
static void end(unsigned r) { plat_mark(2u * r + 1u); }

/* RPDO1 of every drive (executor/protocol/PROTOCOL.md "PDO plan"): target
 * position 0x607A of axis 1 and 0x687A of axis 2, int32 each. */
static co_pdo_map rpdo1;

/* The CANopen encoder for one command period from the executor's output: SYNC,
 * then each joint's RPDO1 (node j + 1) with its primary and VSA channel's targets. */
static void encode_period(const vsa_exec_output *out, co_frame frames[1 + VSA_NUM_JOINTS])
{
    co_sync_encode(0u, &frames[0]);
    for (unsigned j = 0; j < VSA_NUM_JOINTS; j++) {
        uint32_t v[CO_PDO_MAX_OBJECTS] = {(uint32_t)out->pos[j], (uint32_t)out->pos[j + VSA_NUM_JOINTS]};
        co_pdo_encode(&rpdo1, v, CO_ID_RPDO(0u, j + 1u), &frames[1 + j]);
    }
}

int main(void)
{
    const uint32_t rpdo1_entries[2] = {co_pdo_entry(0x607A, 0, 32), co_pdo_entry(0x687A, 0, 32)};
    if (co_pdo_map_set(&rpdo1, rpdo1_entries, 2) != CO_OK) return 1;
    put_region(R_EMPTY, "empty", "");
    put_region(R_NOP1000, "nop1000", "");
    put_region(R_OPEN, "vsa_table_open", "");
    put_region(R_EVAL, "vsa_interp_eval", "");
    put_region(R_ENCODE, "encode period", "");
    for (unsigned m = 0; m < VSA_MODE_COUNT; m++) put_region(R_STEP + m, "step ", vsa_mode_name(m));
    put_region(R_SEEK, "vsa_interp_seek", "");
    for (int i = 0; i < 8; i++) {
        begin(R_EMPTY);
        end(R_EMPTY);
    }
    begin(R_NOP1000);
    __asm__ volatile(".rept 1000\n\tnop\n\t.endr" ::: "memory");
    end(R_NOP1000);

    vsa_table table;
    vsa_table_diag diag;
    const size_t len = (size_t)(vsa_m4_table_end - vsa_m4_table);
    begin(R_OPEN);
    const vsa_table_status st = vsa_table_open(&table, vsa_m4_table, len, &diag);
    end(R_OPEN);
    if (st != VSA_TABLE_OK) {
        /* the code only: a firmware keeps no message strings (vsa_table_strerror) */
        put("m4: table refused, vsa_table_status ");
        put_u32((uint32_t)st);
        put("\n");
        plat_exit(1);
    }
    put("table");
    put_hex(&table.crc, sizeof table.crc);
    put(" knots ");
    put_u32(table.knot_count);
    put(" bytes ");
    put_u32(table.size);
    put("\n");

    /* the cursor alone, in the executor's order: 1 kHz, a 2 s period */
    vsa_interp_cursor cur;
    vsa_phase ph;
    (void)vsa_phase_init(&ph, 1000000u);
    (void)vsa_phase_set_period(&ph, UINT64_C(2000000000), 0u);
    (void)vsa_interp_init(&cur, &table, 0u);
    for (uint32_t k = 0; k < EVAL_TICKS; k++) {
        int32_t pos[VSA_NUM_CHANNELS];
        float slope[VSA_NUM_CHANNELS];
        begin(R_EVAL);
        vsa_interp_eval(&cur, ph.q, pos, slope);
        end(R_EVAL);
        (void)vsa_phase_tick(&ph);
        put("E ");
        put_u32(k);
        put_hex(pos, sizeof pos);
        put_hex(slope, sizeof slope);
        put("\n");
    }
    /* random access, as after a RESUME */
    uint64_t q = UINT64_C(0x9E3779B97F4A7C15);
    for (uint32_t k = 0; k < 64u; k++) {
        q = q * UINT64_C(6364136223846793005) + UINT64_C(1442695040888963407);
        begin(R_SEEK);
        vsa_interp_seek(&cur, q);
        end(R_SEEK);
    }

    /* the executor: start from all-zero measurements, the joints then follow
     * the command exactly (the feedback of a tick is the previous command) */
    vsa_exec_config cfg;
    vsa_exec_config_default(&cfg);
    cfg.period_ns = UINT64_C(4000000000);
    vsa_exec ex;
    if (vsa_exec_init(&ex, &cfg, &table) != VSA_EXEC_OK) {
        put("m4: vsa_exec_init refused the configuration\n");
        plat_exit(1);
    }
    vsa_exec_input in;
    vsa_exec_output out;
    uint8_t *pin = (uint8_t *)&in;
    for (size_t i = 0; i < sizeof in; i++) pin[i] = 0u;
    _Static_assert(sizeof in.meas == sizeof out.pos, "feedback and command have the same type");
    uint32_t runs = 0;
    for (uint32_t k = 0; k < STEP_TICKS; k++) {
        in.fresh_mask = (uint8_t)((1u << VSA_NUM_JOINTS) - 1u);
        /* every second call's output is sent (encoded below): it enters the
         * following history, and every fresh sample is checked against the
         * command in force, sent on the last such call (sample age 0) */
        in.cmd_tick = (uint8_t)(k % 2u == 0u);
        in.requests = (k == 0u) ? VSA_REQ_START : (k == 5000u) ? VSA_REQ_PERIOD : (k == 6500u) ? VSA_REQ_STOP : 0u;
        in.period_ns = (k == 5000u) ? UINT64_C(3000000000) : 0u;
        const unsigned r = R_STEP + ex.mode;
        begin(r);
        vsa_exec_step(&ex, &in, &out);
        end(r);
        runs += (out.mode == VSA_MODE_RUN);
        if (k % 2u == 0u) {
            co_frame frames[1 + VSA_NUM_JOINTS];
            uint8_t *pf = (uint8_t *)frames; /* the padding too: the frames are compared as bytes */
            for (size_t i = 0; i < sizeof frames; i++) pf[i] = 0u;
            begin(R_ENCODE);
            encode_period(&out, frames);
            end(R_ENCODE);
            put("F ");
            put_u32(k);
            put_hex(frames, sizeof frames);
            put("\n");
        }
        const uint8_t *po = (const uint8_t *)out.pos;
        uint8_t *pm = (uint8_t *)in.meas;
        for (size_t i = 0; i < sizeof in.meas; i++) pm[i] = po[i];
        put("T ");
        put_u32(k);
        put(" ");
        put_u32(out.mode);
        put_hex(out.pos, sizeof out.pos);
        put_hex(out.vel, sizeof out.vel);
        put("\n");
    }
    /* the profile's hot swap (vsa_config.h, VSA_HOT_SWAP): one call more,
     * standing in STOPPED, outside the counted regions: with hot swap the same
     * table is accepted as pending (it matches itself at u = 0), without it
     * the request is refused as unsupported */
    in.requests = VSA_REQ_SWAP_TABLE;
    in.table = &table;
    vsa_exec_output sw;
    vsa_exec_step(&ex, &in, &sw);
    put("swap: accepted ");
    put_u32(sw.accepted);
    put(" rejected ");
    put_u32(sw.rejected);
    put(" reason ");
    put_u32((uint32_t)sw.reject_reason);
    put("\n");
    const int swap_ok = VSA_HOT_SWAP ? (sw.accepted == VSA_REQ_SWAP_TABLE && ex.pending_table == &table)
                                     : (sw.rejected == VSA_REQ_SWAP_TABLE && sw.reject_reason == VSA_EXEC_ERR_UNSUPPORTED &&
                                        ex.pending_table == NULL);
    put("modes: ticks in RUN ");
    put_u32(runs);
    put(", final mode ");
    put_u32(out.mode);
    put(", faults ");
    put_u32(out.faults);
    put("\n");
    put("sizes: vsa_exec ");
    put_u32((uint32_t)sizeof(vsa_exec));
    put(" vsa_table ");
    put_u32((uint32_t)sizeof(vsa_table));
    put(" vsa_interp_cursor ");
    put_u32((uint32_t)sizeof(vsa_interp_cursor));
    put("\n");
    put("stack used ");
    put_u32(plat_stack_used());
    put("\n");
    /* a run that never reached RUN, or ended faulted, compares nothing useful;
     * a swap against the profile is a wrong build */
    return (runs > 1000u && out.faults == 0u && swap_ok) ? 0 : 1;
}
