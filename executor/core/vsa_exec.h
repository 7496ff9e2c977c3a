/*
 * vsa_exec.h -- the executor state machine: one step function per loop wake-up.
 *
 * Spec: SYSTEM.md "Executor" (start-up ramp, cycles, period changes, controlled
 * stop, emergency hold, position and speed limits, feedback watchdog, refusal to
 * start on an invalid table or a too-short period) and "Motion safety" (no
 * command-to-command step beyond the speed limit whatever the loop's timing;
 * controlled stop with bounded deceleration where the bus works, freeze where it
 * does not; fault reset separate from resume; following error and feedback
 * watchdogs on by default, in command periods).
 *
 * Protocol-agnostic: the runtime decodes feedback into a vsa_exec_input, calls
 * vsa_exec_step() once per wake-up, and sends vsa_exec_output as the targets.
 * No allocation, no OS calls, no double arithmetic; all state in the caller's
 * vsa_exec.
 *
 * ---- Units (vsa_units.h) --------------------------------------------------
 * Positions are int32 counts of 2^-20 turn, absolute and multi-turn, the
 * CiA 402 units on the bus (target 0x607A, position actual 0x6064); they are
 * compared only through differences modulo 2^32 (vsa_pos_diff). Speeds are
 * counts/s (velocity offset 0x60B1), accelerations counts/s^2. Times are ticks
 * (cfg.tick_ns) or command periods (cfg.cmd_period_ticks ticks).
 *
 * ---- Modes (out->mode) and transitions; requests are in->requests bits ----
 *
 *   IDLE --START--> WAIT_FEEDBACK --every joint ready--> RAMP --arrived--> RUN
 *                 (fresh feedback within the watchdog, no fault flag, drive enabled)
 *   WAIT_FEEDBACK --start_timeout_periods without it--> IDLE (START refused with
 *                 VSA_EXEC_ERR_START_TIMEOUT, out->missing_mask, fault START_TIMEOUT)
 *   RUN --STOP--> STOPPING (runs on, decelerates to stand exactly at u = 0 of the
 *                 boundary vsa_exec_stop_boundary() names)
 *   RUN --STOP_NOW--> STOPPING (decelerates along the path over slew_ticks at once)
 *   STOPPING --standstill--> STOPPED --START--> RAMP --> RUN
 *   RAMP --STOP/STOP_NOW--> the ramp finishes, then STOPPED instead of RUN
 *   RAMP, RUN, STOPPING, STOPPED --HOLD or a fault of the "quick stop" kind-->
 *                 QUICK_STOP (decelerates, bounded, along the path or the ramp)
 *   QUICK_STOP --standstill--> HOLD (standing, enabled)
 *   any enabled mode --FREEZE or a fault of the "freeze" kind--> HOLD at once
 *   HOLD --RESUME (no fault latched)--> RAMP (from the last command onto the path
 *                 at the held phase) --> RUN, or STOPPED when the hold began in
 *                 STOPPING or STOPPED
 *   WAIT_FEEDBACK, STOPPED, HOLD --STOP/STOP_NOW--> IDLE (actuators disabled);
 *   QUICK_STOP --STOP/STOP_NOW--> IDLE once standing
 *
 * out->enable is 1 in RAMP, RUN, STOPPING, STOPPED, QUICK_STOP and HOLD (send
 * the targets, keep the drives in Operation enabled), 0 in IDLE and
 * WAIT_FEEDBACK, where the command mirrors the measurement.
 *
 * out->stop names the stop in force: NORMAL (STOP/STOP_NOW: STOPPING, STOPPED),
 * QUICK (QUICK_STOP, and the HOLD it ends in), FREEZE (a HOLD entered at once),
 * NONE otherwise. In HOLD, out->faults == 0 means a HOLD request (no fault).
 *
 * ---- What one call does, in this order ------------------------------------
 * 1. Time: in->elapsed_ticks (0 is taken as 1) is the wall-clock ticks since the
 *    last call. The phase and every profile advance by ONE tick per call,
 *    whatever elapsed; the elapsed - 1 ticks the loop lost are the slip
 *    (out->slipped_ticks, diag.slipped_ticks, diag.late_calls). Feedback ages
 *    and the start timeout count wall-clock ticks (they advance by elapsed).
 * 2. Monitoring (enabled modes), latching faults (below); a new fault starts
 *    its reaction at once.
 * 3. Requests, in the order FREEZE, HOLD, STOP_NOW, STOP, FAULT_RESET, RESUME,
 *    START, PERIOD, SWAP_TABLE (several may be set).
 * 4. Motion: the set-point of the mode, one tick on.
 * 5. Command checks (enabled modes; not on channels mirroring a disabled
 *    drive), last: position limits, speed limit, and the step bound. A
 *    violation latches the fault, freezes (HOLD, stop FREEZE) and sends the
 *    last command that passed. (A limit or speed check that the path
 *    set-point's segment bounds prove passed is not evaluated: same result,
 *    less work per tick; vsa_exec.c, path_setpoint.)
 * 6. Outputs; the command enters the following history when in->cmd_tick.
 *
 * ---- The step bound (an invariant of the output) --------------------------
 * Between two consecutive calls whose outputs are enabled, every channel's
 * command moves by at most
 *     step_max[c] = floor(vmax[c] * tick_ns / 10^9) + 1 counts
 * (vmax * tick, plus one count for rounding each command to whole counts),
 * also across a stall, because a call advances the motion by one tick only. So
 * between two commands on the bus (cmd_period_ticks calls apart) the step is at
 * most cmd_period_ticks * step_max. Every set-point the modes produce stays
 * within it by construction (period check, ramp and stop profiles), so the
 * check in step 5 (fault STEP, freeze) is a guard that should never fire.
 * Exempt: the channels of a disabled drive while they mirror its measurement
 * (in->disabled_mask, in HOLD), which a disabled drive ignores.
 *
 * ---- Overrun policy --------------------------------------------------------
 * A call with slip <= overrun_periods * cmd_period_ticks ticks just slips the
 * phase (counted, reported, no fault): the arm runs on, late, without a step.
 * A larger slip in an enabled mode latches OVERRUN (diag.overrun_trips) and
 * quick-stops: the loop was blind for longer than the feedback watchdog allows
 * (both default to 4 command periods).
 *
 * ---- Stops and their bounds ------------------------------------------------
 * QUICK stop (CiA 402 quick stop; IEC 60204-1 stop category 2): the moving
 * parameter, the phase in RUN/STOPPING or the ramp fraction in RAMP,
 * decelerates to 0 along a smoothstep (vsa_phase_stop) over
 *     S = ceil(1.5 * max_c slope_c * r / (amax_c * tick_s^2)) ticks
 * (vsa_profile_stop_ticks) where r is the parameter's rate per tick at the stop's start
 * and slope_c the channel's largest |d position / d parameter|: the table's
 * max|dphi/du| on the path, 1.875 |ramp distance| on the ramp. So the set-point
 * stays on the task path (or on the ramp's line) and the deceleration the stop
 * adds to each channel is at most amax_c; the channel's total acceleration is
 * at most amax_c plus the path's own at the running rate (|phi''| r^2, present
 * in RUN anyway; on a ramp, ramp_speed_fraction * amax_c). The stop lasts
 * 1.5 * max_c v_c / amax_c, v_c = slope_c * r / tick_s <= vmax_c the channel's
 * peak speed at the rate it stops from (0.15 s from 3 rad/s at the default
 * 30 rad/s^2); the parameter's rate never rises during it, and the set-point's
 * acceleration is continuous at its start (the slew starts with zero slope).
 * NORMAL stop (STOP, STOP_NOW): the same along the path over slew_ticks.
 * FREEZE: the set-point stops where it is, speed 0 at once: for a bus that does
 * not work (bus-off, sends failing), where a controlled stop cannot reach the
 * drives anyway, and for the command checks of step 5.
 * Which faults freeze is the runtime's choice for its own (it sends FREEZE); the
 * core's own faults react as listed below.
 *
 * ---- Faults (out->faults, latched) ----------------------------------------
 *   bit            condition (checked in enabled modes)                reaction
 *   WATCHDOG       a joint's feedback older than watchdog_periods       quick stop
 *   JOINT          in->fault_mask: a joint (drive) reports a fault      quick stop
 *   FOLLOWING      |meas - target in force when sampled| > window      quick stop
 *   MEAS_RANGE     a measurement outside the table limits + meas_margin quick stop
 *                  (absolute, winding-0 channels only: a winding
 *                  channel's limits bound its in-cycle value)
 *   OVERRUN        a call slipped more than overrun_periods             quick stop
 *   POS_LIMIT      a command outside the table limits + limit_margin   freeze
 *                  (winding channels: the in-cycle value)
 *   SPEED_LIMIT    |commanded speed| > vmax + 1 count/s                freeze
 *   STEP           the step bound above would be broken                freeze
 *   FREEZE         the runtime sent FREEZE (the bus does not work)      freeze
 *   START_TIMEOUT  WAIT_FEEDBACK gave up                               back to IDLE
 * out->fault_channel is the channel of the first limit, step, following or
 * range fault since the faults were last cleared, else -1.
 * Worst case from a silent joint to the start of the quick stop:
 * watchdog_periods * cmd_period_ticks + 1 ticks.
 *
 * Clearing: FAULT_RESET clears every latched fault whose condition is gone
 * this call (WATCHDOG: every joint fresh within the watchdog; JOINT: no fault
 * flag; FOLLOWING: the last sample of every joint within its window;
 * MEAS_RANGE: every measurement in range; FREEZE: FREEZE not requested in the
 * same call; the event faults OVERRUN, POS_LIMIT, SPEED_LIMIT, STEP,
 * START_TIMEOUT always). It never moves anything. START clears all faults when
 * it is taken (a new run; WAIT_FEEDBACK and the ramp check the conditions
 * again), also when the ramp it begins is refused on the same call (START then
 * reported refused). Nothing else clears a fault.
 * RESUME is accepted only in HOLD with no fault latched (else
 * VSA_EXEC_ERR_FAULT_ACTIVE), so a fault needs FAULT_RESET and then RESUME;
 * both may be set in the same input (FAULT_RESET is handled first).
 *
 * ---- The runtime's side of the contract -----------------------------------
 * - in->elapsed_ticks: wall-clock ticks since the previous call (1 normally).
 * - in->cmd_tick = 1 on the calls whose output is sent as the targets (one call
 *   per command period); those outputs enter the following history and count
 *   in out->cmd_seq.
 * - in->sample_age[j], for a joint fresh this call: how many commands the core
 *   output (on cmd_tick calls) after the one that was in force when the joint
 *   sampled its position. With CSP as in PROTOCOL.md (the target sent after
 *   SYNC m-1 is in force at SYNC m, where the drive samples), a sample taken at
 *   SYNC m and handed over in the call that follows SYNC n (the call that
 *   computes the target for SYNC n+1, cmd_tick = 1) has age n - m; handed over
 *   in a later call of the same period, n - m + 1. Equivalently: age =
 *   out->cmd_seq of the previous call minus the cmd_seq of the command in force
 *   at that sample. An age >= VSA_FOLLOW_HISTORY is not checked
 *   (diag.following_unchecked).
 * - in->disabled_mask bit j: joint j's drive does not follow targets: not in
 *   Operation enabled (fault, NMT state, being enabled), or its targets do not
 *   reach it (the runtime sets every joint's bit beside FREEZE while the bus
 *   fails). Then
 *   - its samples are not compared with the targets (no following error);
 *   - in HOLD its channels' commands mirror its measurement, so the runtime
 *     enables it again with the target at its actual position, and the step
 *     bound restarts from there;
 *   - RESUME and START from STOPPED are refused (VSA_EXEC_ERR_DISABLED), and
 *     WAIT_FEEDBACK waits (the joint is "not ready");
 *   - in the other modes nothing else: a drive that drops out of Operation
 *     enabled is a fault the runtime also reports in in->fault_mask, which
 *     quick-stops into HOLD.
 *   So every restart ramp (RESUME, START from STOPPED) starts from the last
 *   command, and for a joint that was disabled meanwhile that is the position
 *   at which it was enabled again: no step for any joint. The runtime brings
 *   the drives to Operation enabled before or during WAIT_FEEDBACK, with their
 *   targets at out->pos (the measurement there); one without a drive state
 *   machine leaves disabled_mask 0.
 * - FREEZE: sent by the runtime on every call while the bus does not work,
 *   with every joint in disabled_mask: the held commands mirror the
 *   measurement, so that a RESUME after the FAULT_RESET ramps from where the
 *   drives stand (the runtime meanwhile sends each drive the target it has).
 *
 * ---- Absolute positions and winding channels ------------------------------
 * in->meas is the absolute multi-turn position. The ramp from the measurement
 * (START from IDLE) goes to the table's start by the legal route:
 * - winding 0: straight to phi(u0), which with the measurement inside the
 *   limits (else the start is refused, VSA_EXEC_ERR_OUT_OF_LIMITS, naming the
 *   channel in out->fault_channel) stays inside them: a joint measured at
 *   3.5 rad with the table starting at 0.748 moves -2.75 rad;
 * - winding k != 0 (a crank joint): to the representative phi(u0) + 2*pi*m
 *   nearest to the measurement (m whole turns; at most half a turn away); the
 *   measurement less those m turns must lie within the limits.
 * The command is phi(u) + 2*pi*(k * cycles + m), continuous across cycles and
 * across the int32 wrap of the counter (vsa_units.h). A ramp from the last
 * command keeps the turns already chosen.
 *
 * ---- Periods, hot swap ----------------------------------------------------
 * In RUN the phase rate is 1/period; PERIOD slews it over slew_ticks (see
 * vsa_phase.h); in IDLE, WAIT_FEEDBACK, RAMP, STOPPED, QUICK_STOP and HOLD it
 * sets the period the next run uses; in STOPPING it is refused. START, PERIOD
 * and SWAP_TABLE are refused (VSA_EXEC_ERR_PERIOD_TOO_SHORT) when the period is
 * shorter than vsa_exec_min_period_ns(). SWAP_TABLE in IDLE switches at once;
 * otherwise the new table must have the same windings and match the running one
 * at u = 0 within swap_pos_tol / swap_slope_tol (else
 * VSA_EXEC_ERR_TABLE_INCOMPATIBLE), and is switched in on the tick the phase
 * wraps (out->table_swapped); the caller keeps both tables alive until then.
 * A build with VSA_HOT_SWAP 0 (vsa_config.h; the Cortex-M4F image's profile)
 * has no hot swap: SWAP_TABLE is refused with VSA_EXEC_ERR_UNSUPPORTED and
 * changes nothing, and out->table_swapped stays 0.
 *
 * ---- Following window ------------------------------------------------------
 * cfg.following_window[c] > 0 is used as given (counts), < 0 turns the check
 * off for that channel, 0 (the default) derives it (vsa_follow.h):
 *     W_c = following_floor + following_periods * T_cmd * v_c,
 *     v_c = max(max|dphi_c/du| / P, peak speed of the current ramp on c),
 * with P the running period (the shorter of the old and the new one when a
 * PERIOD is accepted) and T_cmd = cmd_period_ticks * tick. Recomputed when a
 * ramp starts, a PERIOD is accepted and a table is switched in; the window in
 * force is ex->follow_window (for the drive's own 0x6065, say).
 *
 * Thread safety: none; one thread owns a vsa_exec. Complexity: every function
 * is constant time (bounded work per call, independent of the table size).
 */
#ifndef VSA_EXEC_H
#define VSA_EXEC_H

#include <stddef.h>
#include <stdint.h>

#include "vsa_config.h"
#include "vsa_follow.h"
#include "vsa_interp.h"
#include "vsa_phase.h"
#include "vsa_table.h"
#include "vsa_units.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum {
    VSA_MODE_IDLE = 0,      /* not enabled; commands mirror the measurement */
    VSA_MODE_WAIT_FEEDBACK, /* start requested, waiting for fresh feedback of every joint */
    VSA_MODE_RAMP,          /* C2, speed- and acceleration-limited move onto the path (phase frozen) */
    VSA_MODE_RUN,           /* cycling */
    VSA_MODE_STOPPING,      /* normal stop: decelerating along the path */
    VSA_MODE_STOPPED,       /* standing on the path, enabled */
    VSA_MODE_HOLD,          /* standing after a quick stop or a freeze, enabled */
    VSA_MODE_QUICK_STOP,    /* decelerating (bounded) after HOLD or a fault */
    VSA_MODE_COUNT
} vsa_mode;

/* The stop in force (out->stop). */
typedef enum {
    VSA_STOP_NONE = 0,
    VSA_STOP_NORMAL, /* STOP / STOP_NOW: STOPPING, STOPPED */
    VSA_STOP_QUICK,  /* bounded deceleration: QUICK_STOP and the HOLD it ends in */
    VSA_STOP_FREEZE, /* set-point frozen at once: HOLD */
    VSA_STOP_COUNT
} vsa_stop_kind;

/* Where a STOPPING run is (vsa_exec.stop_at). */
typedef enum {
    VSA_STOP_AT_NOW = 0,       /* decelerating now (STOP_NOW), wherever it ends */
    VSA_STOP_AT_AFTER_WRAP,    /* STOP: the boundary is the one after next; wait for a wrap */
    VSA_STOP_AT_DECEL_POINT,   /* STOP: run on until the deceleration must begin */
    VSA_STOP_AT_ONTO_BOUNDARY  /* STOP: decelerating to stand exactly at u = 0 */
} vsa_stop_at;

/* Request bits (vsa_exec_input.requests); handled in the order FREEZE, HOLD,
 * STOP_NOW, STOP, FAULT_RESET, RESUME, START, PERIOD, SWAP_TABLE. */
#define VSA_REQ_START 0x001u       /* uses in->period_ns if non-zero, else the configured period */
#define VSA_REQ_STOP 0x002u        /* normal stop at the next cycle boundary */
#define VSA_REQ_STOP_NOW 0x004u    /* normal stop now (decelerate along the path over slew_ticks) */
#define VSA_REQ_HOLD 0x008u        /* quick stop, then HOLD (no fault latched) */
#define VSA_REQ_RESUME 0x010u      /* leave HOLD (no fault latched): ramp back onto the path, run */
#define VSA_REQ_PERIOD 0x020u      /* change the period to in->period_ns (slewed) */
#define VSA_REQ_SWAP_TABLE 0x040u  /* switch to in->table at the next cycle boundary */
#define VSA_REQ_FREEZE 0x080u      /* freeze the set-point at once (the bus does not work) */
#define VSA_REQ_FAULT_RESET 0x100u /* clear the latched faults whose condition is gone; no motion */

/* Fault bits (latched; reactions in the table above). */
#define VSA_FAULT_WATCHDOG 0x001u      /* a joint's feedback is older than the watchdog */
#define VSA_FAULT_JOINT 0x002u         /* a joint (drive) reports a fault */
#define VSA_FAULT_FOLLOWING 0x004u     /* following error above the window */
#define VSA_FAULT_POS_LIMIT 0x008u     /* commanded position outside the table's limits */
#define VSA_FAULT_SPEED_LIMIT 0x010u   /* commanded speed above vmax */
#define VSA_FAULT_STEP 0x020u          /* command step above the step bound */
#define VSA_FAULT_FREEZE 0x040u        /* the runtime froze the set-point (bus not working) */
#define VSA_FAULT_MEAS_RANGE 0x080u    /* a measured position outside the table's limits + meas_margin */
#define VSA_FAULT_OVERRUN 0x100u       /* the loop stalled longer than overrun_periods */
#define VSA_FAULT_START_TIMEOUT 0x200u /* WAIT_FEEDBACK gave up (out->missing_mask) */
#define VSA_FAULT_COUNT 10

/* Why a request was refused (out->reject_reason; also counted in diag). */
typedef enum {
    VSA_EXEC_OK = 0,
    VSA_EXEC_ERR_NULL,              /* NULL argument */
    VSA_EXEC_ERR_CONFIG,            /* configuration value out of range */
    VSA_EXEC_ERR_STATE,             /* request not allowed in the current mode */
    VSA_EXEC_ERR_PERIOD_RANGE,      /* period outside the phase accumulator's range */
    VSA_EXEC_ERR_PERIOD_TOO_SHORT,  /* max|dphi/du| / period exceeds vmax on some channel */
    VSA_EXEC_ERR_FAULT_ACTIVE,      /* RESUME with a fault latched, or START/RESUME while a fault condition persists */
    VSA_EXEC_ERR_OUT_OF_LIMITS,     /* measured position outside the table limits at a ramp start */
    VSA_EXEC_ERR_TABLE_INCOMPATIBLE,/* swap refused: windings, position or slope at u = 0 differ */
    VSA_EXEC_ERR_NO_TABLE,          /* swap requested with in->table == NULL */
    VSA_EXEC_ERR_START_TIMEOUT,     /* WAIT_FEEDBACK gave up: out->missing_mask names the joints */
    VSA_EXEC_ERR_RAMP_TOO_LONG,     /* the ramp would be longer than the phase accumulator allows */
    VSA_EXEC_ERR_DISABLED,          /* RESUME/START while a joint's drive is not enabled (in->disabled_mask) */
    VSA_EXEC_ERR_UNSUPPORTED,       /* SWAP_TABLE in a build without hot swap (VSA_HOT_SWAP 0, vsa_config.h) */
    VSA_EXEC_STATUS_COUNT
} vsa_exec_status;

typedef struct {
    uint32_t tick_ns;                  /* loop tick; default 1 000 000 (1 kHz) */
    uint32_t cmd_period_ticks;         /* ticks per command period (SYNC); default 2 (500 Hz) */
    uint64_t period_ns;                /* default cycle period; default 2 s */
    int32_t vmax[VSA_NUM_CHANNELS];    /* speed limits, counts/s; default 500 658 (3 rad/s) */
    int32_t amax[VSA_NUM_CHANNELS];    /* acceleration limits (ramp, quick stop), counts/s^2;
                                          default 5 006 582 (30 rad/s^2) */
    float ramp_speed_fraction;         /* ramp peak speed / vmax and peak acceleration / amax,
                                          (0,1]; default 0.5 */
    uint32_t ramp_min_ticks;           /* shortest ramp, >= 4; default 100 */
    uint32_t slew_ticks;               /* start / normal stop / period-change slew; default 1000 */
    uint32_t watchdog_periods;         /* feedback age giving a fault, command periods; default 4 */
    uint32_t overrun_periods;          /* largest slip of one call without a fault, command periods; default 4 */
    uint32_t start_timeout_periods;    /* WAIT_FEEDBACK gives up after this, command periods; default 500 */
    int32_t following_window[VSA_NUM_CHANNELS]; /* counts; 0 = derive (default), < 0 = off */
    uint32_t following_periods;        /* in the derived window; default 4 */
    int32_t following_floor;           /* in the derived window, counts; default 8344 (0.05 rad) */
    int32_t limit_margin;              /* counts a command may lie beyond the limits; default 167 (1e-3 rad) */
    int32_t meas_margin;               /* counts a measurement may lie beyond them; default 8344 (0.05 rad) */
    int32_t swap_pos_tol;              /* hot swap: counts at u = 0; default 17 (1e-4 rad) */
    float swap_slope_tol;              /* hot swap: counts per unit phase at u = 0; default 1669 (1e-2 rad) */
} vsa_exec_config;

typedef struct {
    int32_t meas[VSA_NUM_CHANNELS];    /* latest measured positions, counts, absolute multi-turn */
    uint8_t fresh_mask;                /* bit j: joint j sent new feedback since the last call */
    uint8_t fault_mask;                /* bit j: joint j (its drive) reports a fault */
    uint8_t disabled_mask;             /* bit j: joint j's drive is not in Operation enabled */
    uint8_t cmd_tick;                  /* 1: this call's output is sent as the targets */
    uint8_t sample_age[VSA_NUM_JOINTS];/* per fresh joint: commands output since the one its sample saw */
    uint32_t elapsed_ticks;            /* wall-clock ticks since the last call; 0 counts as 1 */
    uint32_t requests;                 /* VSA_REQ_* bits */
    uint64_t period_ns;                /* for START (0 = keep) and PERIOD */
    const vsa_table *table;            /* for SWAP_TABLE; must stay valid while in use */
} vsa_exec_input;

typedef struct {
    int32_t pos[VSA_NUM_CHANNELS];        /* commanded position, counts, absolute multi-turn */
    int32_t vel[VSA_NUM_CHANNELS];        /* commanded speed (feed-forward), counts/s */
    int32_t follow_err[VSA_NUM_CHANNELS]; /* meas - target in force at its sampling, counts (last checked sample) */
    uint8_t enable;                       /* 1: send the targets, keep the drives enabled */
    uint8_t mode;                         /* vsa_mode */
    uint8_t stop;                         /* vsa_stop_kind */
    uint8_t cycle_wrapped;                /* 1 on the call a cycle completed */
    uint8_t table_swapped;                /* 1 on the call a pending table was switched in */
    uint8_t missing_mask;                 /* bit j: joint j not ready (no fresh feedback, a fault flag or
                                             disabled) in WAIT_FEEDBACK and when it gave up */
    uint32_t faults;                      /* latched VSA_FAULT_* bits */
    int32_t fault_channel;                /* channel of the first limit/step/following/range fault, or -1 */
    uint32_t slipped_ticks;               /* ticks this call lost (elapsed - 1) */
    uint32_t cmd_seq;                     /* commands output on cmd_tick calls so far (this one included) */
    uint64_t phase_q;                     /* u in [0,1) as Q0.64 (u = phase_q / 2^64) */
    uint64_t cycles;                      /* completed cycles since the last START */
    float rate;                           /* du/dt, cycles per second */
    uint32_t accepted;                    /* request bits accepted this call */
    uint32_t rejected;                    /* request bits refused this call */
    vsa_exec_status reject_reason;        /* reason for the last refused bit this call */
} vsa_exec_output;

/* Counters that only go up (wrap only after 2^32 / 2^64 events). */
typedef struct {
    uint64_t ticks;              /* calls */
    uint64_t cycles;             /* cycles completed, all runs */
    uint64_t slipped_ticks;      /* ticks lost to late calls */
    uint32_t late_calls;         /* calls with elapsed_ticks > 1 */
    uint32_t max_slip;           /* the largest slip of one call, ticks */
    uint32_t requests_accepted;
    uint32_t requests_rejected;
    uint32_t quick_stops;        /* entries into QUICK_STOP */
    uint32_t freezes;            /* HOLDs entered at once */
    uint32_t watchdog_trips;
    uint32_t joint_fault_trips;
    uint32_t following_trips;
    uint32_t pos_limit_trips;
    uint32_t speed_limit_trips;
    uint32_t step_trips;
    uint32_t meas_range_trips;
    uint32_t overrun_trips;
    uint32_t start_timeouts;
    uint32_t following_unchecked; /* fresh samples too old for the history */
    uint32_t fault_resets;        /* FAULT_RESET requests accepted */
    uint32_t period_changes;
    uint32_t table_swaps;
    uint32_t starts;              /* STARTs taken (also when the ramp is then refused on the same call) */
    uint32_t stops;               /* entries into STOPPED */
} vsa_exec_diag;

/* A table's per-channel figures in counts, converted once when the table is
 * taken (from the reader's own conversion, vsa_table.h). */
typedef struct {
    int32_t pos_min, pos_max; /* in-cycle limits, counts */
    float max_slope;          /* max |dphi/du|, counts per unit phase */
    int32_t winding;          /* whole turns per cycle */
} vsa_exec_channel;

/* The state; read its fields for diagnostics, change them only through the API. */
typedef struct {
    vsa_exec_config cfg;
    const vsa_table *table;
    const vsa_table *pending_table;
    vsa_interp_cursor cursor;    /* evaluates the running table */
    const vsa_table *cursor_table; /* the table the cursor is bound to (re-bound when it changes) */
    vsa_exec_channel ch[VSA_NUM_CHANNELS];
    vsa_exec_channel pending_ch[VSA_NUM_CHANNELS];
    uint8_t mode;                /* vsa_mode */
    uint8_t stop;                /* vsa_stop_kind in force */
    uint8_t stop_at;             /* vsa_stop_at, in STOPPING */
    uint8_t stop_after_ramp;     /* the next ramp ends in STOPPED instead of RUN */
    uint8_t idle_after_stop;     /* QUICK_STOP ends in IDLE (STOP during the quick stop) */
    uint8_t stop_on_ramp;        /* QUICK_STOP decelerates the ramp, not the phase */
    uint8_t enabled;             /* the last output had enable = 1 */
    uint8_t follow_bad;          /* bit j: joint j's last checked sample was outside the window */
    uint32_t faults;
    int32_t fault_channel;
    vsa_phase phase;             /* the cycle's phase */
    uint64_t run_period_ns;      /* period to run at after the ramp */
    float tick_s;
    /* du/dt (cycles per second) of the phase increment rate_f: the rate of the
     * last call, kept because the increment repeats from tick to tick */
    uint64_t rate_f;
    float rate_hz;
    int32_t turn[VSA_NUM_CHANNELS];  /* whole turns added to phi(u), counts: (k*cycles + m) * 2^20 mod 2^32 */
    /* ramp: its fraction x runs as a phase of period ramp_len ticks (x = q / 2^64) */
    vsa_phase ramp;
    int32_t ramp_from[VSA_NUM_CHANNELS];
    int32_t ramp_dist[VSA_NUM_CHANNELS];
    uint32_t ramp_len;
    /* limits in ticks and counts, from cfg */
    uint32_t watchdog_ticks, overrun_ticks, start_timeout_ticks;
    int32_t step_max[VSA_NUM_CHANNELS];
    uint32_t vel_lim[VSA_NUM_CHANNELS];      /* vmax + 1: a larger |commanded speed| is a fault */
    /* The range checks' bounds in the form the loop compares (one subtraction
     * modulo 2^32, one unsigned compare), set again whenever the table or the
     * turns change: a command passes when pos - cmd_base <= cmd_span, where
     * cmd_base is the turns plus the lower limit less limit_margin (so the
     * comparison is on the in-cycle value); a measurement when
     * meas - meas_lo <= meas_span (the limits -+ meas_margin; for a winding
     * channel the whole range). The limits with their margins are saturated
     * to int32, which changes no comparison with an int32 value. */
    int32_t cmd_base[VSA_NUM_CHANNELS];
    uint32_t cmd_span[VSA_NUM_CHANNELS];
    int32_t meas_lo[VSA_NUM_CHANNELS];
    uint32_t meas_span[VSA_NUM_CHANNELS];
    /* Command checks the path set-point's own bounds prove passed, so the tick
     * skips them (vsa_exec.c, path_setpoint): the cursor's segment bounds
     * (vsa_interp_cursor.reach, slope_max) against the limits and vmax. */
    const vsa_table *proof_table;  /* the segment lim_proven holds for: its table (NULL: none) */
    uint32_t proof_entry;          /*   and cursor.advances + cursor.seeks when computed */
    uint32_t lim_proven;           /* bit c: the whole segment lies within channel c's command limits */
    float speed_proof;             /* slope bound x rate at most this: every |speed| <= its vmax + 1 */
    uint32_t tick_lim_proven;      /* this call's set-point: channels whose limit check is proven */
    uint8_t tick_speed_proven;     /*   and 1 when the speed check is */
    int32_t follow_window[VSA_NUM_CHANNELS]; /* in force; < 0 = off */
    vsa_follow_history history;
    int32_t follow_err[VSA_NUM_CHANNELS];
    int32_t cmd_pos[VSA_NUM_CHANNELS];       /* the last command */
    uint32_t fb_age[VSA_NUM_JOINTS]; /* wall-clock ticks since the joint's last fresh feedback (saturating) */
    uint8_t fb_seen;                 /* bit j: joint j has sent feedback since init */
    uint8_t fb_stale;                /* bit j: fb_age[j] > watchdog_ticks (this call) */
    uint32_t wait_ticks;             /* wall-clock ticks in WAIT_FEEDBACK */
    vsa_exec_diag diag;
} vsa_exec;

/* Fill *cfg with the defaults listed in vsa_exec_config. */
void vsa_exec_config_default(vsa_exec_config *cfg);

/* Initialise *ex in IDLE with a copy of *cfg and a table accepted by
 * vsa_table_open() (the table and its buffer must outlive *ex's use of it).
 * Returns VSA_EXEC_ERR_NULL, or VSA_EXEC_ERR_CONFIG when a config value is out
 * of range: tick_ns, cmd_period_ticks, watchdog_periods, overrun_periods or
 * start_timeout_periods 0; vmax or amax <= 0; ramp_speed_fraction outside
 * (0,1]; ramp_min_ticks < 4; a negative margin, floor or tolerance; or a default
 * period the phase accumulator cannot represent. Constant time. */
vsa_exec_status vsa_exec_init(vsa_exec *ex, const vsa_exec_config *cfg, const vsa_table *table);

/* Check a period against the speed limits (vmax counts/s): for every channel,
 * max|dphi/du| / period <= vmax / (1 + 2^-20) (the margin absorbs the float
 * evaluation, so a run at the period never exceeds vmax). Returns VSA_EXEC_OK,
 * VSA_EXEC_ERR_NULL, VSA_EXEC_ERR_PERIOD_RANGE or VSA_EXEC_ERR_PERIOD_TOO_SHORT,
 * and in *channel (may be NULL) the first offending channel or -1. Constant time. */
vsa_exec_status vsa_exec_check_period(const vsa_table *table, const int32_t vmax[VSA_NUM_CHANNELS],
                                      uint32_t tick_ns, uint64_t period_ns, int *channel);

/* Shortest period (ns) vsa_exec_check_period() accepts; VSA_PHASE_MAX_PERIOD_NS
 * when none is (or on NULL / vmax <= 0). */
uint64_t vsa_exec_min_period_ns(const vsa_table *table, const int32_t vmax[VSA_NUM_CHANNELS], uint32_t tick_ns);

/* The cycle boundary a STOP requested on the next call would stop at: the stop
 * ends standing at u = 0 with out->cycles equal to this number, the next
 * boundary (completed cycles + 1) when the stopping distance f (slew_ticks - 1)
 * / 2 fits in what remains of the current cycle, else the one after (+ 2).
 * Outside RUN returns the completed cycles. Constant time, no side effects. */
uint64_t vsa_exec_stop_boundary(const vsa_exec *ex);

/* One wake-up: take the measurement, the elapsed time and the requests in *in,
 * update the state, write the command in *out (the order of the work is listed
 * above). Always writes every field of *out, also on refused requests; the
 * output obeys the step bound. Requires ex initialised, in and out non-NULL
 * (else it returns without effect) and the three not overlapping. Constant
 * time. */
void vsa_exec_step(vsa_exec *ex, const vsa_exec_input *in, vsa_exec_output *out);

/* Static name of a mode ("RUN", "QUICK_STOP", ...); "?" when out of range. */
const char *vsa_mode_name(unsigned mode);
/* Static name of a stop kind ("NONE", "NORMAL", "QUICK", "FREEZE"); "?" when out of range. */
const char *vsa_stop_name(unsigned stop);
/* Static English message for a status; "unknown executor status" when out of range. */
const char *vsa_exec_strerror(vsa_exec_status status);
/* Writes a '|'-separated list of the names of `faults` ("WATCHDOG|FOLLOWING")
 * into buf (size n, truncated to fit), NUL-terminated; returns buf ("" when
 * buf is NULL or n is 0). */
const char *vsa_fault_names(uint32_t faults, char *buf, unsigned n);

#ifdef __cplusplus
}
#endif
#endif /* VSA_EXEC_H */
