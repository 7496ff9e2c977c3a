/*
 * control_msg.h -- the checks on one NAME.control message (vsa.control_t),
 * apart from LCM: bytes in, a validated request or a reason out (spec
 * SYSTEM.md "Executor": "malformed or out-of-range control messages are
 * rejected and counted"; README.md "LCM", security model).
 *
 * The LCM bridge (lcm_bridge.c) calls control_msg_check() on every message it
 * receives and does the LCM side itself: the reply, the counters, loading the
 * table of a swap, handing the request to the loop. This module calls nothing
 * of LCM but the lcm-gen decoder vsa_control_t_decode()/_decode_cleanup(), so
 * it links (and is fuzzed, executor/fuzz/control_fuzz.c) without a bus.
 *
 * Accepted message format (lcmtypes/control_t.lcm; LCM encoding, big-endian):
 *
 *   offset  size  field
 *   0       8     fingerprint of vsa.control_t
 *   8       8     utime     int64 (informational, not checked)
 *   16      4+T   target    string: int32 T = length including the NUL (T >= 1),
 *                           then T bytes, the last one NUL
 *   ..      8     run_id    int64
 *   ..      1     command   int8: 1 START .. 7 SWAP_TABLE
 *   ..      8     value     double
 *   ..      4+A   arg       string, as target
 *   (bytes after arg are ignored, as lcm-gen's decoder does)
 *
 * The whole message is at most CONTROL_MSG_MAX_BYTES. A string's length prefix
 * and its terminating NUL are checked here *before* the generated decoder runs:
 * lcm-gen's string decoder (lcm_coretypes.h, liblcm 1.4) trusts the prefix, so
 * a negative one makes it memcpy ~2^64 bytes (a crash), a huge one allocates
 * it, and a string without its NUL is read past its end. Such messages are
 * "malformed", like any that does not decode.
 *
 * Accepted when, in this order (the first failing check gives the reason):
 *   decodes                          "malformed control message (does not decode as vsa.control_t)"
 *   target == my_name                "wrong target 'T'"              (T: first 40 bytes)
 *   run_id == my_run_id              "stale or wrong run_id N"
 *   command in 1..7                  "unknown command C"
 *   value not NaN, |value| <= 1e9    "value not finite"
 *   PERIOD: value in (0, 86400] s    "period V s out of range (0, 86400]"
 *   SWAP_TABLE: arg not empty        "swap without a table path"
 *   SWAP_TABLE: arg < PATH_MAX bytes "swap table path longer than 4095 bytes"
 * Strings compare up to their first NUL (C strings), as the decoder gives them.
 */
#ifndef VSA_CONTROL_MSG_H
#define VSA_CONTROL_MSG_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

enum {
    CONTROL_MSG_MAX_BYTES = 65536,  /* larger messages are malformed */
    CONTROL_MSG_REASON_MAX = 120,   /* reason buffer, NUL included (= RT_EVENT_MAX) */
    CONTROL_MSG_PATH_MAX = 4096     /* table path buffer, NUL included (= PATH_MAX) */
};

/* The verdict on one message. */
typedef struct {
    int command;     /* the message's command (RT_CMD_*, vsa.control_t CMD_*), -1 if it did not decode */
    double value;    /* accepted: as sent (PERIOD: the new period in s); rejected: 0 */
    char table_path[CONTROL_MSG_PATH_MAX];  /* accepted SWAP_TABLE: the file, non-empty; otherwise "" */
    char reason[CONTROL_MSG_REASON_MAX];    /* rejected: why (see above); accepted: "" */
} control_msg;

/* Decode and check the `len` bytes at `data` as a control message for the
 * executor named `my_name` (NUL-terminated) running as `my_run_id`, filling
 * *out completely; returns 1 if accepted, 0 if rejected (reason in out->reason).
 * Any bytes are safe; nothing stays allocated when it returns; O(len). */
int control_msg_check(const void *data, size_t len, const char *my_name, int64_t my_run_id, control_msg *out);

#ifdef __cplusplus
}
#endif

#endif
