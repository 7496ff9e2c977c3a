/*
 * runtime.h -- data shared between the parts of the Linux runtime vsaexec:
 * the real-time loop (vsaexec.c), the LCM bridge thread (lcm_bridge.c) and the
 * table store (table_store.c). See executor/linux/README.md.
 */
#ifndef VSA_RUNTIME_H
#define VSA_RUNTIME_H

#include <stdatomic.h>
#include <stdint.h>

#include "../core/vsa_exec.h"
#include "../core/vsa_table.h"
#include "rt_mailbox.h"

#define RT_NAME_MAX 32
#define RT_EVENT_MAX 120

/* Published modes (lcmtypes/exec_state_t.lcm MODE_*). */
enum {
    RT_MODE_INIT = 0, RT_MODE_WAIT_FEEDBACK = 1, RT_MODE_READY = 2, RT_MODE_RAMP_IN = 3,
    RT_MODE_RUN = 4, RT_MODE_STOPPING = 5, RT_MODE_STOPPED = 6, RT_MODE_HOLD = 7, RT_MODE_FAULT = 8,
    RT_MODE_QUICK_STOP = 9
};
/* Published fault bits (lcmtypes/exec_state_t.lcm FAULT_*). */
enum {
    RT_FAULT_FEEDBACK_TIMEOUT = 1, RT_FAULT_JOINT_FAULT = 2, RT_FAULT_TRACKING = 4, RT_FAULT_LIMIT = 8,
    RT_FAULT_CAN_BUS = 16, RT_FAULT_STALE = 32, RT_FAULT_TABLE = 64, RT_FAULT_OVERRUN = 128,
    RT_FAULT_CORE = 256, RT_FAULT_HOLD_REQUEST = 512, RT_FAULT_BAD_FEEDBACK = 1024,
    RT_FAULT_FEEDBACK_RANGE = 2048, RT_FAULT_DUPLICATE_NODE = 4096, RT_FAULT_NMT_STATE = 8192,
    RT_FAULT_HEARTBEAT = 16384, RT_FAULT_EMCY = 32768, RT_FAULT_SDO_CONFIG = 65536,
    RT_FAULT_START_TIMEOUT = 131072
};
/* Control commands (lcmtypes/control_t.lcm CMD_*). */
enum { RT_CMD_START = 1, RT_CMD_STOP = 2, RT_CMD_HOLD = 3, RT_CMD_RESUME = 4, RT_CMD_PERIOD = 5,
       RT_CMD_STOP_NOW = 6, RT_CMD_SWAP_TABLE = 7, RT_CMD_FAULT_RESET = 8 };

/* Everything the LCM thread publishes; written by the loop once per tick. */
typedef struct {
    int64_t utime;
    uint64_t tick;
    int32_t rate_hz;
    int8_t mode;
    int8_t stop_kind;            /* vsa_stop_kind */
    double phase;
    uint64_t cycle;
    double period_s, period_target_s;
    double cmd_pos[6], cmd_vel[6], meas_pos[6], track_err[6], follow_window[6];
    double max_abs_track_err;
    uint64_t overruns, slipped_ticks;
    int32_t max_late_us;
    int32_t fault_bits;
    int8_t joint_state[3];       /* 0 BOOT (not OPERATIONAL), 1 DISABLED, 2 ENABLED, 3 FAULT */
    int16_t joint_faults[3];     /* the master's fault causes of joint j's drive (co_master.h CO_MF_*) */
    /* CANopen per drive (node) and per channel (axis a of node j = channel j + 3a) */
    int8_t node_id[3];
    int8_t nmt_state[3];         /* of the last heartbeat; -1 none yet */
    int8_t axis_state[6];        /* co402_state */
    int32_t statusword[6];
    int32_t emcy_code[3];        /* the last EMCY's error code (0: none, or its reset) */
    int32_t emcy_register[3];
    uint64_t can_rx_other_master, can_rx_duplicate;
    uint64_t can_tx, can_tx_fail, can_rx, can_rx_stale, can_rx_bad, can_rx_foreign, can_err_frames;
    uint64_t ctrl_accepted, ctrl_rejected;  /* loop-side decisions; the bridge adds its own */
    char last_event[RT_EVENT_MAX];
    int64_t last_event_ns;       /* CLOCK_MONOTONIC of last_event */
    uint32_t table_crc;
    uint64_t table_swaps, table_swaps_refused;
    /* last command period on the bus */
    uint64_t cmd_tick;
    uint8_t seq;
    uint8_t req_bits;            /* 2 bits per joint: 0 disable, 1 enable, 2 fault reset */
    double sent_pos[6], sent_vel[6];
    /* last feedback per joint */
    uint64_t fb_tick[3];
    uint8_t fb_seq[3];           /* the SYNC number (mod 256) it belongs to */
    double fb_pos[6];
} rt_snapshot;

RT_TRIPLE(rt_snap_buf, rt_snapshot)

/* A control request that passed the bridge's checks (target, run id, range). */
typedef struct {
    uint32_t id;
    int8_t command;             /* RT_CMD_* */
    double value;               /* PERIOD: seconds */
    int table_slot;             /* SWAP_TABLE: table_store slot holding the validated table */
} rt_request;

typedef struct {
    uint32_t id;
    int8_t command;
    int accepted;
    char reason[RT_EVENT_MAX];
} rt_result;

RT_RING(rt_req_ring, rt_request, 8)
RT_RING(rt_res_ring, rt_result, 8)

/* ---- table store (table_store.c) --------------------------------------
 * Three static slots big enough for the largest table. A slot is FREE, LOADED
 * (validated by the bridge, not yet handed over), PENDING (accepted by the core,
 * waiting for the cycle boundary) or ACTIVE (the table the core runs). State
 * changes: bridge FREE->LOADED (load) and LOADED->FREE (its own refusal); loop
 * LOADED->PENDING/FREE, PENDING->ACTIVE and old ACTIVE->FREE at the swap. */
enum { TS_FREE = 0, TS_LOADED, TS_PENDING, TS_ACTIVE };
#define TS_SLOTS 3

typedef struct {
    atomic_int state;
    vsa_table table;
    size_t len;
    uint8_t buf[VSA_TABLE_MAX_FILE_SIZE];
} ts_slot;

extern ts_slot g_tables[TS_SLOTS];

/* Load and validate `path` into a FREE slot and mark it LOADED. Returns the slot
 * index, or -1 with a message (naming the file and the failed check) in err. */
int ts_load(const char *path, char *err, size_t errlen);
/* Return a slot to FREE. */
void ts_release(int slot);

#endif
