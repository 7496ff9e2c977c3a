/*
 * vsa_follow.h -- following-error monitor: the history of the commands that
 * were sent, so that each measurement is compared with the target that was in
 * force when the joint sampled it, and the default following window.
 *
 * Spec: SYSTEM.md "Executor", "Motion safety" (following error watched by
 * default, in command periods); executor/protocol/PROTOCOL.md (CSP: a target
 * sent before SYNC n takes effect at SYNC n, the drive samples position actual
 * at SYNC and answers in a TPDO).
 *
 * Why a history: a drive's feedback is older than the command being computed
 * (one to two command periods under CSP). Comparing it with the current command
 * adds the path's motion over that delay to the error (10 rad/s over 3 ms is
 * 30 mrad) and hides a real error of the same size; comparing it with the target
 * the drive was actually following when it sampled leaves only the drive's own
 * error.
 *
 * The history keeps the last VSA_FOLLOW_HISTORY commands (positions in counts).
 * Commands are numbered by vsa_follow_history.seq (commands pushed so far);
 * "age a" names the command pushed a commands before the newest (a = 0 is the
 * newest).
 *
 * Default window (counts) of a channel whose peak commanded speed is v counts/s,
 * at a command period T_cmd:
 *     W = floor + periods * T_cmd * v
 * i.e. the distance the command moves in `periods` command periods at its peak
 * speed (a drive lagging its target by that long is not following), plus a
 * floor for standstill (load, friction, quantisation).
 *
 * Constant time, allocation-free; the caller owns the struct.
 */
#ifndef VSA_FOLLOW_H
#define VSA_FOLLOW_H

#include <stddef.h>
#include <stdint.h>

#include "vsa_config.h"
#include "vsa_math.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Commands kept: a sample older than this many commands is not checked (the
 * feedback watchdog bounds how old feedback may get). */
#define VSA_FOLLOW_HISTORY 8u

typedef struct {
    int32_t cmd[VSA_FOLLOW_HISTORY][VSA_NUM_CHANNELS];
    uint32_t newest; /* index of the newest entry */
    uint32_t count;  /* valid entries, <= VSA_FOLLOW_HISTORY */
    uint32_t seq;    /* commands pushed since init (wraps after 2^32) */
} vsa_follow_history;

/* Empty the history (the actuators were not following: nothing to compare
 * with); seq keeps counting. Constant time. */
static inline void vsa_follow_forget(vsa_follow_history *h) { h->count = 0u; }

/* Record pos as the newest command sent; seq counts it. Constant time. */
static inline void vsa_follow_push(vsa_follow_history *h, const int32_t pos[VSA_NUM_CHANNELS])
{
    h->newest = (h->newest + 1u) % VSA_FOLLOW_HISTORY;
    vsa_copy_channels(h->cmd[h->newest], pos);
    if (h->count < VSA_FOLLOW_HISTORY) h->count++;
    h->seq++;
}

/* The command pushed `age` commands before the newest, or NULL when the history
 * does not reach back that far (age >= count). Constant time; inline, as the
 * monitor looks up every fresh joint's sample on every call. */
static inline const int32_t *vsa_follow_at(const vsa_follow_history *h, uint32_t age)
{
    if (age >= h->count) return NULL;
    return h->cmd[(h->newest + VSA_FOLLOW_HISTORY - age) % VSA_FOLLOW_HISTORY];
}

/* The default window W = floor + periods * cmd_period_s * peak_speed counts
 * (formula above), saturated to [floor, INT32_MAX]; a negative or non-finite
 * speed counts as 0. Constant time. */
int32_t vsa_follow_window(int32_t floor, uint32_t periods, float cmd_period_s, float peak_speed);

#ifdef __cplusplus
}
#endif
#endif /* VSA_FOLLOW_H */
