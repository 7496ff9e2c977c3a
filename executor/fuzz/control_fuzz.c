/*
 * control_fuzz.c -- libFuzzer target for the checks on a NAME.control message
 * (executor/linux/control_msg.c, with lcm-gen's vsa_control_t decoder under
 * it): arbitrary bytes as the LCM bridge receives them, for the executor named
 * CTL_FUZZ_NAME running as CTL_FUZZ_RUN_ID (the seeds, written by
 * control_seeds.c, carry both, so the fuzzer starts past the fingerprint and
 * the name and run-id checks).
 *
 * Spec: SYSTEM.md "Executor" (malformed or out-of-range control messages are
 * rejected; executor/linux/README.md "LCM"). Checked besides "no crash, no UB, no leak": the reason
 * and table path are NUL-terminated within their buffers; a rejection has a
 * reason and no path; an undecodable message echoes command -1; for every
 * message that decodes, an independent decode agrees on the echoed command and
 * the verdict is exactly "target == name, run_id == run id, known command,
 * value not NaN and |value| <= 1e9, PERIOD in (0, 86400], SWAP_TABLE with a
 * path that fits" -- and an accepted one carries the message's value and path.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "control_msg.h"
#include "vsa_control_t.h"

#define CHECK(c) do { if (!(c)) abort(); } while (0)

static int acceptable(const vsa_control_t *m)
{
    int c = m->command;
    return !strcmp(m->target, CTL_FUZZ_NAME) && m->run_id == CTL_FUZZ_RUN_ID &&
           c >= VSA_CONTROL_T_CMD_START && c <= VSA_CONTROL_T_CMD_FAULT_RESET &&
           m->value == m->value && m->value >= -1e9 && m->value <= 1e9 &&
           (c != VSA_CONTROL_T_CMD_PERIOD || (m->value > 0 && m->value <= 86400.0)) &&
           (c != VSA_CONTROL_T_CMD_SWAP_TABLE || (*m->arg && strlen(m->arg) < CONTROL_MSG_PATH_MAX));
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static control_msg out;
    memset(&out, 0xa5, sizeof out);   /* nothing may be left over */
    int ok = control_msg_check(data, size, CTL_FUZZ_NAME, CTL_FUZZ_RUN_ID, &out);
    CHECK(ok == 0 || ok == 1);
    CHECK(memchr(out.reason, 0, sizeof out.reason) && memchr(out.table_path, 0, sizeof out.table_path));
    CHECK(ok ? !out.reason[0] : out.reason[0] && !out.table_path[0] && out.value == 0);
    if (!ok && !strcmp(out.reason, "malformed control message (does not decode as vsa.control_t)")) {
        CHECK(out.command == -1);
        return 0;
    }
    /* It decoded, so the layout is sound and the generated decoder is safe to run on it. */
    vsa_control_t m;
    memset(&m, 0, sizeof m);
    CHECK(vsa_control_t_decode(data, 0, (int)size, &m) > 0);
    CHECK(out.command == m.command);
    CHECK(ok == acceptable(&m));
    if (ok) {
        CHECK(!memcmp(&out.value, &m.value, sizeof m.value));
        CHECK(!strcmp(out.table_path, m.command == VSA_CONTROL_T_CMD_SWAP_TABLE ? m.arg : ""));
    }
    vsa_control_t_decode_cleanup(&m);
    return 0;
}
