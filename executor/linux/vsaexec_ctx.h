/*
 * vsaexec_ctx.h -- the whole state of one vsaexec process, owned by main and
 * passed to each part (options.c, can_io.c, loop.c, stats.c): no part keeps
 * state of its own, so what a function touches is what it is given.
 */
#ifndef VSAEXEC_CTX_H
#define VSAEXEC_CTX_H

#include <stdint.h>

#include "../core/vsa_exec.h"
#include "can_io.h"
#include "events.h"
#include "options.h"
#include "rt_setup.h"
#include "runtime.h"
#include "stats.h"

typedef struct vsaexec {
    vx_options o;
    vx_can_io io;
    vx_events ev;
    vx_stats st;
    vx_rt rt;
    /* the core */
    vsa_exec ex;
    vsa_exec_config cfg;
    vsa_exec_output out;
    int active_slot;             /* table_store slot of the running table */
    int64_t run_id;
    uint64_t tick;               /* loop ticks stepped */
    /* runtime-level supervision */
    uint32_t not_enabled[3];     /* command periods a joint did not report ENABLED when it should */
    uint32_t rt_faults;          /* the runtime's own RT_FAULT_* (bus, duplicate, stale) */
    int operator_hold;           /* the core's HOLD_REQUEST came from a control HOLD (not the runtime) */
    double max_abs_track_err;
    int run_started;
    /* control */
    uint64_t ctrl_accepted, ctrl_rejected, swaps_refused;
    rt_snap_buf snap;
    rt_req_ring req;
    rt_res_ring res;
    int reset_pending;           /* a FAULT_RESET waits for the joints' RESET */
    rt_request reset_req;
    uint32_t reset_wait;
    int resume_pending;          /* a RESUME that came during a quick stop, passed on once standing */
    rt_request resume_req;
    int start_pending;           /* a START the core took, answered once the ramp begins or it gives up */
    rt_request start_req;
    /* per SYNC sequence number, the core's cmd_seq of the command applied at that SYNC
     * (for the following check's sample ages, vsa_exec.h) */
    uint32_t cmd_seq_at_sync[256];
} vsaexec;

#endif
