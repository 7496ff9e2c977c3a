/*
 * lcm_bridge.h -- the executor's LCM side, in a thread of its own (spec
 * SYSTEM.md "LCM"; executor/linux/README.md "LCM", security model).
 *
 * Publishes, at `state_rate` Hz, the newest loop snapshot as NAME.state
 * (vsa.exec_state_t), NAME.cmd (vsa.can_command_t) and NAME.fb
 * (vsa.can_feedback_t). Receives NAME.control (vsa.control_t) and answers each
 * message on NAME.control_reply (vsa.control_reply_t). A control message is
 * accepted only if it decodes, names this executor (target == NAME), carries
 * this process's run_id, has a known command and an in-range finite value;
 * SWAP_TABLE's file must validate. Everything else is rejected with a reason and
 * counted. Accepted requests go to the loop through a lock-free ring; the
 * bridge waits (not the loop) for the loop's verdict and replies with it.
 *
 * The loop never waits for this thread: snapshots go through a triple buffer.
 */
#ifndef VSA_LCM_BRIDGE_H
#define VSA_LCM_BRIDGE_H

#include <pthread.h>
#include <stdatomic.h>
#include <stddef.h>

#include "runtime.h"

typedef struct {
    /* set by the caller before lcm_bridge_start */
    const char *url;
    const char *name;
    int64_t run_id;
    double state_rate;
    rt_snap_buf *snap;
    rt_req_ring *req;
    rt_res_ring *res;
    /* bridge state */
    void *lcm;                       /* lcm_t* */
    pthread_t thread;
    atomic_int stop;
    atomic_uint_least64_t rejected;  /* rejected by the bridge's own checks */
    atomic_uint_least64_t swaps_refused; /* swap files that did not validate */
    atomic_uint_least64_t published;
    uint32_t next_id;
    char event[RT_EVENT_MAX];
    int64_t event_ns;
    char ch_state[RT_NAME_MAX + 16], ch_cmd[RT_NAME_MAX + 16], ch_fb[RT_NAME_MAX + 16],
         ch_control[RT_NAME_MAX + 16], ch_reply[RT_NAME_MAX + 16];
} lcm_bridge;

/* Open LCM at b->url (warns on stderr when the URL sets ttl > 0), subscribe to
 * NAME.control and start the thread. Returns 0, or -1 with a message in err. */
int lcm_bridge_start(lcm_bridge *b, char *err, size_t errlen);
/* Publish one last state, stop the thread and close LCM. */
void lcm_bridge_stop(lcm_bridge *b);

/* Monotonic clock in ns (shared helper). */
int64_t rt_now_ns(void);

#endif
