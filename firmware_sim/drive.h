/*
 * drive.h -- one simulated VSA joint drive: a CANopen device (executor/canopen
 * co_device) with two CiA 402 axes in cyclic synchronous position mode
 * (axis 1: the primary motor, axis 2: the VSA motor; objects of axis 2 at
 * +0x800), the object dictionary of executor/protocol/vsa_drive.eds, the
 * actuator dynamics (actuator.h) and the fault injections of vsafw
 * (firmware_sim/README.md). Protocol: executor/protocol/PROTOCOL.md.
 *
 * CSP (CiA 402-2 "cyclic synchronous position"): at each SYNC the target
 * position 0x607A received before it (RPDO1, synchronous) becomes the axis'
 * target; its feed-forward speed is the velocity offset 0x60B1 where the
 * master sends it (RPDO3), else the target's change over the interpolation
 * time period 0x60C2 (a drive's own velocity feed-forward); the goal is
 * extrapolated with it for at most 1.5 communication periods; the position
 * actual value 0x6064 sampled at that SYNC leaves in TPDO1 right after it.
 *
 * Portable C11: no allocation, no OS calls; the Linux shell vsafw.c owns the
 * clock, the CAN transport and the delay/drop of frames.
 */
#ifndef VSA_DRIVE_H
#define VSA_DRIVE_H

#include <stdint.h>

#include "../executor/canopen/co_402.h"
#include "../executor/canopen/co_device.h"
#include "actuator.h"

#define DRIVE_OD_MAX 256u
#define DRIVE_AXES 2u

/* Fault injection of one drive (times in s from start; < 0: never). */
typedef struct {
    double fault_at, fault_until;   /* an error (fault_code) active in [at, until) (until < 0: for good) */
    uint16_t fault_code;            /* EMCY code of that error (--fault-flag: 0x5000, --emcy: given) */
    double nmt_loss_at;             /* the node leaves OPERATIONAL by itself */
    double hb_loss_at;              /* the node stops sending its heartbeat */
    uint16_t refuse_index;          /* an SDO write to (index, sub) is refused with refuse_code */
    uint8_t refuse_sub;
    uint32_t refuse_code;           /* 0: none */
} drive_faults;

typedef struct {
    co_device dev;
    co_od od;
    co_od_entry entries[DRIVE_OD_MAX];
    co402_device fsa[DRIVE_AXES];
    actuator act[DRIVE_AXES];
    double target[DRIVE_AXES];      /* CSP target, rad, multi-turn */
    int32_t target_counts[DRIVE_AXES];
    double ff[DRIVE_AXES];          /* velocity offset, rad/s */
    double ramp_v[DRIVE_AXES];      /* quick stop / fault reaction ramp speed */
    double last_sync;               /* time of the last SYNC */
    double period;                  /* communication cycle period, s (0x1006, default 2 ms) */
    double tau;
    double follow_since[DRIVE_AXES];/* time the following error window was first exceeded (< 0: inside) */
    uint16_t error[DRIVE_AXES];     /* active latched error code (0x603F), 0: none */
    uint8_t fresh_target;           /* RPDO1 received since the last SYNC */
    uint8_t warn[DRIVE_AXES];       /* statusword warning bit for this period */
    uint8_t nmt_lost_done, hb_lost;
    drive_faults fi;
    /* counters (only go up) */
    uint32_t syncs, stale_syncs, emcys, transitions;
} drive;

/* Build drive `node` from the EDS text (parsed for this node id); actuators at
 * init[0..1] rad with the given limits. Returns 0, or -1 with a message. */
int drive_init(drive *d, uint8_t node, const char *eds, unsigned long eds_len, const double init[2],
               double vmax, double tau, char *err, unsigned long errlen);
/* One received frame at time t (s). Queues answers into q. */
void drive_on_frame(drive *d, const co_frame *f, double t, co_txq *q);
/* Advance dynamics and state from t - dt to t; timers; queues frames into q. */
void drive_step(drive *d, double t, double dt, co_txq *q);
/* The latched error of either axis (0 if none) and the NMT state. */
uint16_t drive_error(const drive *d);

#endif
