/*
 * co_402.h -- the CiA 402 drive state machine (CiA 402-2 v4 section 6.4 /
 * IEC 61800-7-201 "PDS states"): states read from the statusword 0x6041,
 * commands written in the controlword 0x6040, the device's transitions
 * (co402_device_step, used by the simulator) and the master's sequencer that
 * walks an axis to a wanted state one legal transition at a time
 * (co402_master_cw). Axis 2 of a multi-axis device uses the same objects at
 * +0x800 (0x6840, 0x6841, ...).
 *
 * Portable C11, pure functions, constant time.
 */
#ifndef CO_402_H
#define CO_402_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Object offset of axis a (0 or 1) in a multi-axis device. */
#define CO402_AXIS_OFFSET(a) ((uint16_t)(0x800u * (unsigned)(a)))

typedef enum {
    CO402_NOT_READY = 0,       /* Not ready to switch on */
    CO402_SWITCH_ON_DISABLED,
    CO402_READY_TO_SWITCH_ON,
    CO402_SWITCHED_ON,
    CO402_OPERATION_ENABLED,
    CO402_QUICK_STOP_ACTIVE,
    CO402_FAULT_REACTION_ACTIVE,
    CO402_FAULT,
    CO402_UNKNOWN              /* a statusword that encodes no state */
} co402_state;

/* Statusword bits (0x6041). */
#define CO402_SW_READY_TO_SWITCH_ON 0x0001u
#define CO402_SW_SWITCHED_ON        0x0002u
#define CO402_SW_OPERATION_ENABLED  0x0004u
#define CO402_SW_FAULT              0x0008u
#define CO402_SW_VOLTAGE_ENABLED    0x0010u
#define CO402_SW_QUICK_STOP         0x0020u   /* 0 = quick stop active */
#define CO402_SW_SWITCH_ON_DISABLED 0x0040u
#define CO402_SW_WARNING            0x0080u
#define CO402_SW_REMOTE             0x0200u
#define CO402_SW_TARGET_REACHED     0x0400u
#define CO402_SW_INTERNAL_LIMIT     0x0800u
#define CO402_SW_CSP_FOLLOWING      0x1000u   /* CSP: drive follows the command value */
#define CO402_SW_CSP_FOLLOWING_ERR  0x2000u   /* CSP: following error */

/* Controlword commands (0x6040, bits 0..3 and 7). */
#define CO402_CW_DISABLE_VOLTAGE  0x0000u
#define CO402_CW_QUICK_STOP       0x0002u
#define CO402_CW_SHUTDOWN         0x0006u
#define CO402_CW_SWITCH_ON        0x0007u
#define CO402_CW_ENABLE_OPERATION 0x000Fu
#define CO402_CW_FAULT_RESET      0x0080u     /* acts on the rising edge of bit 7 */

/* Modes of operation (0x6060 / 0x6061). */
#define CO402_MODE_CSP 8
/* 0x6502 supported drive modes: bit of CSP. */
#define CO402_SUPPORTED_CSP 0x00000080u

/* The state a statusword encodes (masks of CiA 402-2 table 30). */
co402_state co402_state_of(uint16_t statusword);
/* The statusword bits 0..6 of a state (other bits 0); UNKNOWN gives 0. */
uint16_t co402_state_bits(co402_state s);
/* "SWITCH ON DISABLED", ... ; "UNKNOWN" out of range. */
const char *co402_state_name(co402_state s);

/* ---- device side ---------------------------------------------------------- */
/* Quick stop option code 0x605A values the device implements. */
#define CO402_QS_STOP_THEN_DISABLE 2   /* quick stop ramp, then Switch on disabled */
#define CO402_QS_STOP_AND_STAY     6   /* quick stop ramp, stay in Quick stop active */

typedef struct {
    uint8_t  state;          /* co402_state */
    uint16_t last_cw;        /* controlword seen at the previous step (fault reset edge) */
    uint8_t  stopped;        /* the application reports the quick stop / fault reaction ramp ended */
    uint32_t transitions;    /* only goes up */
} co402_device;

/* Power-on: Not ready to switch on; the first step goes to Switch on disabled
 * (transitions 0 and 1). */
void co402_device_init(co402_device *d);
/* One step with the current controlword, whether a fault is present now
 * (fault_active: latched into FAULT REACTION ACTIVE from any state but FAULT;
 * leaving FAULT needs the fault gone and a 0->1 edge of bit 7), the quick stop
 * option code, and whether the motion has come to rest (after a quick stop or
 * a fault reaction). Returns the new state. Implements transitions 1..16. */
co402_state co402_device_step(co402_device *d, uint16_t controlword, int fault_active, int qs_option, int at_rest);

/* ---- master side ---------------------------------------------------------- */
typedef enum {
    CO402_WANT_DISABLED = 0,  /* power stage off: Ready to switch on (Shutdown) */
    CO402_WANT_ENABLED,       /* Operation enabled */
    CO402_WANT_QUICK_STOP     /* Quick stop active (from Operation enabled), else as DISABLED */
} co402_want;

/* The controlword that moves an axis in `state` one legal transition toward
 * `want`. Fault is left only when fault_reset is set: then the result is the
 * fault reset command if `prev_cw` had bit 7 clear (an edge), else the
 * disable-voltage command that re-arms the edge; without fault_reset an axis in
 * FAULT or FAULT REACTION ACTIVE gets DISABLE_VOLTAGE (never folded into an
 * enable). */
uint16_t co402_master_cw(co402_state state, co402_want want, int fault_reset, uint16_t prev_cw);

#ifdef __cplusplus
}
#endif
#endif /* CO_402_H */
