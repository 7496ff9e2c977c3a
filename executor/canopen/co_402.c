/*
 * co_402.c -- CiA 402 drive state machine (see co_402.h; CiA 402-2 6.4).
 */
#include "co_402.h"

co402_state co402_state_of(uint16_t sw)
{
    if ((sw & 0x4Fu) == 0x00u) return CO402_NOT_READY;
    if ((sw & 0x4Fu) == 0x40u) return CO402_SWITCH_ON_DISABLED;
    if ((sw & 0x6Fu) == 0x21u) return CO402_READY_TO_SWITCH_ON;
    if ((sw & 0x6Fu) == 0x23u) return CO402_SWITCHED_ON;
    if ((sw & 0x6Fu) == 0x27u) return CO402_OPERATION_ENABLED;
    if ((sw & 0x6Fu) == 0x07u) return CO402_QUICK_STOP_ACTIVE;
    if ((sw & 0x4Fu) == 0x0Fu) return CO402_FAULT_REACTION_ACTIVE;
    if ((sw & 0x4Fu) == 0x08u) return CO402_FAULT;
    return CO402_UNKNOWN;
}

uint16_t co402_state_bits(co402_state s)
{
    switch (s) {
    case CO402_NOT_READY: return 0x00u;
    case CO402_SWITCH_ON_DISABLED: return 0x40u;
    case CO402_READY_TO_SWITCH_ON: return 0x21u;
    case CO402_SWITCHED_ON: return 0x23u;
    case CO402_OPERATION_ENABLED: return 0x27u;
    case CO402_QUICK_STOP_ACTIVE: return 0x07u;
    case CO402_FAULT_REACTION_ACTIVE: return 0x0Fu;
    case CO402_FAULT: return 0x08u;
    default: return 0x00u;
    }
}

const char *co402_state_name(co402_state s)
{
    static const char *const n[] = {"NOT READY TO SWITCH ON", "SWITCH ON DISABLED", "READY TO SWITCH ON",
                                    "SWITCHED ON", "OPERATION ENABLED", "QUICK STOP ACTIVE",
                                    "FAULT REACTION ACTIVE", "FAULT"};
    return (unsigned)s < sizeof n / sizeof n[0] ? n[s] : "UNKNOWN";
}

void co402_device_init(co402_device *d)
{
    d->state = CO402_NOT_READY;
    d->last_cw = 0;
    d->stopped = 0;
    d->transitions = 0;
}

/* Command decoding of CiA 402-2 table 28 (bits 7, 3, 2, 1, 0). */
enum { CMD_NONE, CMD_SHUTDOWN, CMD_SWITCH_ON, CMD_DISABLE_VOLTAGE, CMD_QUICK_STOP, CMD_DISABLE_OP, CMD_ENABLE_OP };

static int command_of(uint16_t cw)
{
    if (!(cw & 0x2u)) return CMD_DISABLE_VOLTAGE;               /* xxxx xx0x */
    if (!(cw & 0x4u)) return CMD_QUICK_STOP;                    /* xxxx x01x */
    if ((cw & 0x7u) == 0x6u) return CMD_SHUTDOWN;               /* xxxx x110 */
    if ((cw & 0xFu) == 0x7u) return CMD_SWITCH_ON;              /* xxxx 0111: also disable operation */
    if ((cw & 0xFu) == 0xFu) return CMD_ENABLE_OP;              /* xxxx 1111 */
    return CMD_NONE;
}

co402_state co402_device_step(co402_device *d, uint16_t cw, int fault_active, int qs_option, int at_rest)
{
    co402_state s = (co402_state)d->state, n = s;
    int cmd = command_of(cw);
    int reset_edge = (cw & CO402_CW_FAULT_RESET) && !(d->last_cw & CO402_CW_FAULT_RESET);
    if (fault_active && s != CO402_FAULT && s != CO402_FAULT_REACTION_ACTIVE) {
        n = CO402_FAULT_REACTION_ACTIVE;                                      /* 13 */
    } else {
        switch (s) {
        case CO402_NOT_READY: n = CO402_SWITCH_ON_DISABLED; break;            /* 1 */
        case CO402_SWITCH_ON_DISABLED:
            if (cmd == CMD_SHUTDOWN) n = CO402_READY_TO_SWITCH_ON;            /* 2 */
            break;
        case CO402_READY_TO_SWITCH_ON:
            if (cmd == CMD_SWITCH_ON) n = CO402_SWITCHED_ON;                  /* 3 */
            else if (cmd == CMD_ENABLE_OP) n = CO402_SWITCHED_ON;             /* 3, then 4 next step */
            else if (cmd == CMD_DISABLE_VOLTAGE || cmd == CMD_QUICK_STOP) n = CO402_SWITCH_ON_DISABLED; /* 7 */
            break;
        case CO402_SWITCHED_ON:
            if (cmd == CMD_ENABLE_OP) n = CO402_OPERATION_ENABLED;            /* 4 */
            else if (cmd == CMD_SHUTDOWN) n = CO402_READY_TO_SWITCH_ON;       /* 6 */
            else if (cmd == CMD_DISABLE_VOLTAGE || cmd == CMD_QUICK_STOP) n = CO402_SWITCH_ON_DISABLED; /* 10 */
            break;
        case CO402_OPERATION_ENABLED:
            if (cmd == CMD_SWITCH_ON) n = CO402_SWITCHED_ON;                  /* 5 */
            else if (cmd == CMD_SHUTDOWN) n = CO402_READY_TO_SWITCH_ON;       /* 8 */
            else if (cmd == CMD_DISABLE_VOLTAGE) n = CO402_SWITCH_ON_DISABLED; /* 9 */
            else if (cmd == CMD_QUICK_STOP) { n = CO402_QUICK_STOP_ACTIVE; d->stopped = 0; } /* 11 */
            break;
        case CO402_QUICK_STOP_ACTIVE:
            if (cmd == CMD_DISABLE_VOLTAGE) n = CO402_SWITCH_ON_DISABLED;     /* 12 */
            else if (at_rest && qs_option != CO402_QS_STOP_AND_STAY && qs_option < 5)
                n = CO402_SWITCH_ON_DISABLED;                                 /* 12 after the ramp */
            else if (cmd == CMD_ENABLE_OP && qs_option >= 5 && qs_option <= 8)
                n = CO402_OPERATION_ENABLED;                                  /* 16 */
            break;
        case CO402_FAULT_REACTION_ACTIVE:
            if (at_rest) n = CO402_FAULT;                                     /* 14 */
            break;
        case CO402_FAULT:
            if (reset_edge && !fault_active) n = CO402_SWITCH_ON_DISABLED;    /* 15 */
            break;
        default:
            n = CO402_NOT_READY;
            break;
        }
    }
    d->last_cw = cw;
    if (n != s) d->transitions++;
    d->state = (uint8_t)n;
    return n;
}

uint16_t co402_master_cw(co402_state state, co402_want want, int fault_reset, uint16_t prev_cw)
{
    switch (state) {
    case CO402_FAULT:
    case CO402_FAULT_REACTION_ACTIVE:
        if (fault_reset && state == CO402_FAULT)
            return (prev_cw & CO402_CW_FAULT_RESET) ? CO402_CW_DISABLE_VOLTAGE : CO402_CW_FAULT_RESET;
        return CO402_CW_DISABLE_VOLTAGE;
    case CO402_NOT_READY:
    case CO402_UNKNOWN:
        return CO402_CW_DISABLE_VOLTAGE;
    case CO402_SWITCH_ON_DISABLED:
        return CO402_CW_SHUTDOWN;                                   /* 2 (also for DISABLED) */
    case CO402_READY_TO_SWITCH_ON:
        return want == CO402_WANT_ENABLED ? CO402_CW_SWITCH_ON : CO402_CW_SHUTDOWN;   /* 3 */
    case CO402_SWITCHED_ON:
        return want == CO402_WANT_ENABLED ? CO402_CW_ENABLE_OPERATION : CO402_CW_SHUTDOWN; /* 4 / 6 */
    case CO402_OPERATION_ENABLED:
        if (want == CO402_WANT_ENABLED) return CO402_CW_ENABLE_OPERATION;
        if (want == CO402_WANT_QUICK_STOP) return CO402_CW_QUICK_STOP;                /* 11 */
        return CO402_CW_SHUTDOWN;                                                     /* 8 */
    case CO402_QUICK_STOP_ACTIVE:
        if (want == CO402_WANT_ENABLED) return CO402_CW_ENABLE_OPERATION;             /* 16 */
        if (want == CO402_WANT_QUICK_STOP) return CO402_CW_QUICK_STOP;
        return CO402_CW_DISABLE_VOLTAGE;                                              /* 12 */
    default:
        return CO402_CW_DISABLE_VOLTAGE;
    }
}
