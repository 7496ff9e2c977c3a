/* control_msg.c -- see control_msg.h. */
#include "control_msg.h"

#include <stdio.h>
#include <string.h>

#include "runtime.h"
#include "vsa_control_t.h"

_Static_assert(CONTROL_MSG_REASON_MAX == RT_EVENT_MAX, "a reason fits the bridge's event and reply buffers");

/* The string at *pos (int32 big-endian length including the NUL, then the
 * bytes) lies within len and ends in its NUL; advances *pos past it. */
static int string_ok(const uint8_t *p, size_t len, size_t *pos)
{
    if (len - *pos < 4) return 0;
    const uint8_t *q = p + *pos;
    uint32_t n = (uint32_t)q[0] << 24 | (uint32_t)q[1] << 16 | (uint32_t)q[2] << 8 | q[3];
    if (n < 1 || n > len - *pos - 4 || q[4 + n - 1] != 0) return 0;
    *pos += 4 + (size_t)n;
    return 1;
}

/* The layout in control_msg.h holds up to the end of arg (the fingerprint is
 * the generated decoder's check). */
static int layout_ok(const uint8_t *p, size_t len)
{
    size_t pos = 8 + 8;                     /* fingerprint, utime */
    if (len < pos || !string_ok(p, len, &pos)) return 0;
    if (len - pos < 8 + 1 + 8) return 0;    /* run_id, command, value */
    pos += 8 + 1 + 8;
    return string_ok(p, len, &pos);
}

static int known_command(int c) { return c >= RT_CMD_START && c <= RT_CMD_FAULT_RESET; }

/* The checks after decoding, in the documented order; fills out->reason or the request. */
static int check_fields(const vsa_control_t *m, const char *my_name, int64_t my_run_id, control_msg *out)
{
    char *why = out->reason;
    size_t n = sizeof out->reason;
    int cmd = m->command;
    if (strcmp(m->target, my_name)) {
        snprintf(why, n, "wrong target '%.40s'", m->target);
    } else if (m->run_id != my_run_id) {
        snprintf(why, n, "stale or wrong run_id %lld", (long long)m->run_id);
    } else if (!known_command(cmd)) {
        snprintf(why, n, "unknown command %d", cmd);
    } else if (!(m->value == m->value) || m->value > 1e9 || m->value < -1e9) {
        snprintf(why, n, "value not finite");
    } else if (cmd == RT_CMD_PERIOD && !(m->value > 0 && m->value <= 86400.0)) {
        snprintf(why, n, "period %g s out of range (0, 86400]", m->value);
    } else if (cmd == RT_CMD_SWAP_TABLE && !*m->arg) {
        snprintf(why, n, "swap without a table path");
    } else if (cmd == RT_CMD_SWAP_TABLE && strlen(m->arg) >= sizeof out->table_path) {
        snprintf(why, n, "swap table path longer than %zu bytes", sizeof out->table_path - 1);
    } else {
        out->value = m->value;
        if (cmd == RT_CMD_SWAP_TABLE) memcpy(out->table_path, m->arg, strlen(m->arg) + 1);
        return 1;
    }
    return 0;
}

int control_msg_check(const void *data, size_t len, const char *my_name, int64_t my_run_id, control_msg *out)
{
    out->command = -1;
    out->value = 0;
    out->table_path[0] = 0;
    out->reason[0] = 0;
    vsa_control_t m;
    memset(&m, 0, sizeof m);   /* decode_cleanup frees only what the decoder set */
    int ok = 0;
    if (len > CONTROL_MSG_MAX_BYTES || !layout_ok(data, len) || vsa_control_t_decode(data, 0, (int)len, &m) < 0) {
        snprintf(out->reason, sizeof out->reason, "malformed control message (does not decode as vsa.control_t)");
    } else {
        out->command = m.command;
        ok = check_fields(&m, my_name, my_run_id, out);
    }
    vsa_control_t_decode_cleanup(&m);   /* every path: a failed decode may have allocated target */
    return ok;
}
