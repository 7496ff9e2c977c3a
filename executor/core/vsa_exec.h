/*
 * vsa_exec.h -- the executor state machine: one step function per loop tick.
 *
 * Spec: SYSTEM.md "Executor" (start-up ramp, cycles, period changes, controlled
 * stop, emergency hold, per-channel position and speed limits, feedback
 * watchdog, refusal to start on an invalid table or a too-short period).
 *
 * Protocol-agnostic: the runtime decodes feedback frames into a vsa_exec_input,
 * calls vsa_exec_step() once per tick, and encodes vsa_exec_output into command
 * frames (the CANopen master, executor/linux/can_io.c). No allocation, no OS calls; all state in
 * the caller's vsa_exec.
 *
 * Modes and transitions (requests are bits in vsa_exec_input.requests):
 *
 *   IDLE --START--> WAIT_FEEDBACK --all joints fresh--> RAMP --arrived--> RUN
 *   RUN --STOP--> STOPPING (runs on, decelerates to stand exactly at u = 0 of the
 *                 boundary vsa_exec_stop_boundary() names)
 *   RUN --STOP_NOW--> STOPPING (decelerates along the path at once)
 *   STOPPING --standstill--> STOPPED --START--> RAMP (from measured) --> RUN
 *   any active mode --HOLD or fault--> HOLD (command frozen, speed 0)
 *   HOLD --RESUME (no fault active)--> RAMP (back onto the path at the held phase) --> RUN
 *   RAMP --STOP/STOP_NOW--> the ramp finishes, then STOPPED instead of RUN
 *   WAIT_FEEDBACK/STOPPED/HOLD --STOP/STOP_NOW--> IDLE (actuators disabled)
 *
 * Commanded speed stays continuous in every transition except into HOLD (an
 * emergency stop of the set-point). In RUN the phase rate is 1/period, and a
 * PERIOD request slews it over cfg.slew_ticks (see vsa_phase.h), so position
 * and speed do not jump; in IDLE, WAIT_FEEDBACK, RAMP, STOPPED and HOLD it sets
 * the period the next run uses; in STOPPING it is refused. START, PERIOD and
 * SWAP_TABLE are refused (VSA_EXEC_ERR_PERIOD_TOO_SHORT) when the period is
 * shorter than max|dphi/du| / vmax on any channel.
 *
 * Hot swap: SWAP_TABLE in IDLE switches at once; otherwise the new table must
 * have the same windings and match the running one at u = 0 within
 * cfg.swap_pos_tol / cfg.swap_slope_tol (else VSA_EXEC_ERR_TABLE_INCOMPATIBLE),
 * and is switched in on the tick the phase wraps (out->table_swapped). The
 * caller keeps both tables alive until then (ex->pending_table is the one
 * waiting).
 *
 * Winding channels (k != 0): the command is phi(u) + 2*pi*k*cycles + 2*pi*m,
 * continuous across cycles; m (a whole number of turns) is chosen when the ramp
 * starts so that the path is the nearest copy to the measured position. Position
 * limits apply to the in-cycle value phi(u) (and the measured position reduced
 * by the same whole turns).
 *
 * Faults (latched in out->faults until a RESUME or START clears them): feedback
 * older than cfg.watchdog_ticks on any joint (checked in RAMP, RUN, STOPPING,
 * STOPPED and HOLD; WAIT_FEEDBACK waits until every joint is fresh),
 * a joint's fault flag, a non-finite measurement, a measured position outside
 * the table limits + cfg.meas_margin (channels with winding 0: a winding
 * channel's limits bound its in-cycle value, not a physical angle; a sensor
 * reporting the impossible), a commanded position outside
 * the table limits + cfg.limit_margin, a commanded speed above cfg.vmax, a
 * tracking error above cfg.tracking_limit (when > 0). Each fault moves to HOLD
 * within the same tick; the worst-case time from a silent joint to HOLD is
 * (watchdog_ticks + 1) ticks.
 *
 * Thread safety: none; one thread owns a vsa_exec.
 */
#ifndef VSA_EXEC_H
#define VSA_EXEC_H

#include <stddef.h>
#include <stdint.h>

#include "vsa_config.h"
#include "vsa_phase.h"
#include "vsa_table.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum {
    VSA_MODE_IDLE = 0,      /* not enabled; commands mirror the measurement */
    VSA_MODE_WAIT_FEEDBACK, /* start requested, waiting for fresh feedback of every joint */
    VSA_MODE_RAMP,          /* speed-limited move onto the path (phase frozen) */
    VSA_MODE_RUN,           /* cycling */
    VSA_MODE_STOPPING,      /* decelerating along the path */
    VSA_MODE_STOPPED,       /* standing on the path, enabled */
    VSA_MODE_HOLD,          /* emergency hold: set-point frozen, speed 0 */
    VSA_MODE_COUNT
} vsa_mode;

/* Request bits (vsa_exec_input.requests); several may be set, handled in the
 * order HOLD, STOP_NOW, STOP, RESUME, START, PERIOD, SWAP_TABLE. */
#define VSA_REQ_START 0x01u      /* uses in->period_ns if non-zero, else the configured period */
#define VSA_REQ_STOP 0x02u       /* controlled stop at the next cycle boundary */
#define VSA_REQ_STOP_NOW 0x04u   /* controlled stop now (decelerate along the path) */
#define VSA_REQ_HOLD 0x08u       /* emergency hold */
#define VSA_REQ_RESUME 0x10u     /* leave HOLD: clear faults, ramp back onto the path, run */
#define VSA_REQ_PERIOD 0x20u     /* change the period to in->period_ns (slewed) */
#define VSA_REQ_SWAP_TABLE 0x40u /* switch to in->table at the next cycle boundary */

/* Fault bits (latched). */
#define VSA_FAULT_WATCHDOG 0x01u     /* a joint's feedback is older than watchdog_ticks */
#define VSA_FAULT_JOINT 0x02u        /* a joint controller reports a fault */
#define VSA_FAULT_BAD_INPUT 0x04u    /* a measured position is NaN or infinite */
#define VSA_FAULT_POS_LIMIT 0x08u    /* commanded position outside the table's limits */
#define VSA_FAULT_SPEED_LIMIT 0x10u  /* commanded speed above vmax */
#define VSA_FAULT_TRACKING 0x20u     /* |measured - commanded| above tracking_limit */
#define VSA_FAULT_HOLD_REQUEST 0x40u /* an operator HOLD request */
#define VSA_FAULT_MEAS_RANGE 0x80u   /* a measured position outside the table's limits + meas_margin */

/* Why a request was refused (out->reject_reason; also counted in diag). */
typedef enum {
    VSA_EXEC_OK = 0,
    VSA_EXEC_ERR_NULL,              /* NULL argument */
    VSA_EXEC_ERR_CONFIG,            /* configuration value out of range */
    VSA_EXEC_ERR_STATE,             /* request not allowed in the current mode */
    VSA_EXEC_ERR_PERIOD_RANGE,      /* period outside the phase accumulator's range */
    VSA_EXEC_ERR_PERIOD_TOO_SHORT,  /* max|dphi/du| / period exceeds vmax on some channel */
    VSA_EXEC_ERR_FAULT_ACTIVE,      /* RESUME/START while a fault condition persists */
    VSA_EXEC_ERR_OUT_OF_LIMITS,     /* measured position outside the table limits at start */
    VSA_EXEC_ERR_TABLE_INCOMPATIBLE,/* swap refused: windings, position or slope at u = 0 differ */
    VSA_EXEC_ERR_NO_TABLE,          /* swap requested with in->table == NULL */
    VSA_EXEC_STATUS_COUNT
} vsa_exec_status;

typedef struct {
    uint32_t tick_ns;                        /* loop period; default 1 000 000 (1 kHz) */
    uint64_t period_ns;                      /* default cycle period; default 2 s */
    double vmax[VSA_NUM_CHANNELS];           /* actuator speed limits, rad/s; default 3.0 */
    double ramp_speed_fraction;              /* ramp peak speed / vmax, (0,1]; default 0.5 */
    uint32_t ramp_min_ticks;                 /* shortest ramp; default 100 */
    uint32_t watchdog_ticks;                 /* feedback age giving a hold; default 50 */
    uint32_t slew_ticks;                     /* start/stop/period-change slew; default 1000 */
    double tracking_limit[VSA_NUM_CHANNELS]; /* rad; 0 disables; default 0 */
    double limit_margin;                     /* rad tolerated beyond table limits; default 1e-3 */
    double meas_margin;                      /* rad a measurement may lie beyond them; default 0.05 */
    double swap_pos_tol;                     /* hot swap: rad at u = 0; default 1e-4 */
    double swap_slope_tol;                   /* hot swap: rad per unit phase at u = 0; default 1e-2 */
} vsa_exec_config;

typedef struct {
    double meas[VSA_NUM_CHANNELS]; /* latest measured positions, rad (unwrapped) */
    uint8_t fresh_mask;            /* bit j: joint j sent new feedback since the last step */
    uint8_t fault_mask;            /* bit j: joint j reports a fault */
    uint32_t requests;             /* VSA_REQ_* bits */
    uint64_t period_ns;            /* for START (0 = keep) and PERIOD */
    const vsa_table *table;        /* for SWAP_TABLE; must stay valid while in use */
} vsa_exec_input;

typedef struct {
    double pos[VSA_NUM_CHANNELS];       /* commanded position, rad */
    double vel[VSA_NUM_CHANNELS];       /* commanded speed (feed-forward), rad/s */
    double track_err[VSA_NUM_CHANNELS]; /* meas - commanded, rad */
    uint8_t enable;                     /* 1: send commands and enable the actuators */
    uint8_t mode;                       /* vsa_mode */
    uint8_t cycle_wrapped;              /* 1 on the tick a cycle completed */
    uint8_t table_swapped;              /* 1 on the tick a pending table was switched in */
    uint32_t faults;                    /* latched VSA_FAULT_* bits */
    int32_t fault_channel;              /* channel of the first limit/tracking fault, or -1 */
    double phase;                       /* u in [0,1) */
    uint64_t cycles;                    /* completed cycles since the last START */
    double rate;                        /* du/dt, cycles per second */
    uint32_t accepted;                  /* request bits accepted this tick */
    uint32_t rejected;                  /* request bits refused this tick */
    vsa_exec_status reject_reason;      /* reason for the last refused bit this tick */
} vsa_exec_output;

/* Counters that only go up (wrap only after 2^32 / 2^64 events). */
typedef struct {
    uint64_t ticks;
    uint64_t cycles;             /* cycles completed, all runs */
    uint32_t requests_accepted;
    uint32_t requests_rejected;
    uint32_t holds;              /* entries into HOLD, for any reason */
    uint32_t watchdog_trips;
    uint32_t joint_fault_trips;
    uint32_t bad_input_trips;
    uint32_t pos_limit_trips;
    uint32_t speed_limit_trips;
    uint32_t tracking_trips;
    uint32_t meas_range_trips;
    uint32_t period_changes;
    uint32_t table_swaps;
    uint32_t starts;
    uint32_t stops;
} vsa_exec_diag;

typedef struct {
    vsa_exec_config cfg;
    const vsa_table *table;
    const vsa_table *pending_table;
    uint8_t mode;
    uint8_t stop_at_boundary;    /* STOPPING: 2 = wait for a wrap, 1 = wait for the decel point,
                                    3 = decelerating onto the boundary, 0 = decelerating (STOP_NOW) */
    uint8_t stop_after_ramp;     /* RAMP ends in STOPPED instead of RUN */
    uint32_t faults;
    int32_t fault_channel;
    vsa_phase phase;
    uint64_t run_period_ns;      /* period to run at after the ramp */
    double tick_s;
    int64_t turn[VSA_NUM_CHANNELS]; /* whole turns added to phi(u): k*cycles + m */
    /* ramp */
    double ramp_from[VSA_NUM_CHANNELS];
    double ramp_to[VSA_NUM_CHANNELS];
    uint32_t ramp_len, ramp_pos;
    /* last command */
    double cmd_pos[VSA_NUM_CHANNELS];
    double cmd_vel[VSA_NUM_CHANNELS];
    uint32_t fb_age[VSA_NUM_JOINTS]; /* ticks since the joint's last fresh feedback (saturating) */
    uint8_t fb_seen;                 /* bit j: joint j has sent feedback at least once */
    vsa_exec_diag diag;
} vsa_exec;

/* Fill *cfg with the defaults listed in vsa_exec_config. */
void vsa_exec_config_default(vsa_exec_config *cfg);

/* Initialise *ex in IDLE with a copy of *cfg and a table already accepted by
 * vsa_table_open() (the table and its buffer must outlive *ex's use of it).
 * Returns VSA_EXEC_ERR_NULL, or VSA_EXEC_ERR_CONFIG when a config value is out
 * of range (tick_ns == 0, non-positive or non-finite vmax, ramp fraction outside
 * (0,1], watchdog_ticks == 0, negative tolerances or margins, or a default period the phase
 * accumulator cannot represent). Constant time. */
vsa_exec_status vsa_exec_init(vsa_exec *ex, const vsa_exec_config *cfg, const vsa_table *table);

/* Check a period against the actuator speed limits: for every channel,
 * max|dphi/du| / period_s <= vmax[c]. Returns VSA_EXEC_OK,
 * VSA_EXEC_ERR_PERIOD_RANGE or VSA_EXEC_ERR_PERIOD_TOO_SHORT (and *channel, may
 * be NULL, the first offending channel or -1). Constant time. */
vsa_exec_status vsa_exec_check_period(const vsa_table *table, const double vmax[VSA_NUM_CHANNELS],
                                      uint32_t tick_ns, uint64_t period_ns, int *channel);

/* Shortest period (ns, rounded up) that vsa_exec_check_period() accepts. */
uint64_t vsa_exec_min_period_ns(const vsa_table *table, const double vmax[VSA_NUM_CHANNELS], uint32_t tick_ns);

/* The cycle boundary a STOP requested on the next step would stop at: the
 * stop ends standing at u = 0 with out->cycles equal to this number, which is
 * the next boundary (completed cycles + 1) when the stopping distance
 * f (slew_ticks - 1) / 2 fits in what remains of the current cycle, else the
 * one after (+ 2). Outside RUN returns
 * the completed cycles. Constant time, no side effects. */
uint64_t vsa_exec_stop_boundary(const vsa_exec *ex);

/* One loop tick: take the measurement and requests in *in, update the state,
 * write the command in *out. Always writes every field of *out, also on refused
 * requests. Requires ex initialised, in and out non-NULL (else it returns
 * without effect). Constant time (bounded work per tick). */
void vsa_exec_step(vsa_exec *ex, const vsa_exec_input *in, vsa_exec_output *out);

/* Static names for logs: "RUN", "HOLD", ...; "?" when out of range. */
const char *vsa_mode_name(unsigned mode);
const char *vsa_exec_strerror(vsa_exec_status status);
/* Writes a '|'-separated list of fault names for `faults` into buf (size n),
 * NUL-terminated; returns buf. */
const char *vsa_fault_names(uint32_t faults, char *buf, unsigned n);

#ifdef __cplusplus
}
#endif
#endif /* VSA_EXEC_H */
