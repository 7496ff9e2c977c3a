/*
 * drive.c -- the simulated two-axis CiA 402 drive (see drive.h).
 */
#include "drive.h"

#include "../executor/canopen/co_eds.h"
#include "../executor/core/vsa_units.h"

#define AX(a) CO402_AXIS_OFFSET(a)

static uint8_t errreg_of(uint16_t code)
{
    uint8_t r = 0x01u;                       /* generic */
    switch (code >> 12) {
    case 0x2: r |= 0x02u; break;             /* current */
    case 0x3: r |= 0x04u; break;             /* voltage */
    case 0x4: r |= 0x08u; break;             /* temperature */
    case 0x8: r |= (code >> 8) == 0x86u ? 0x20u : 0x10u; break;   /* device profile / communication */
    default: break;
    }
    return r;
}

/* The simulator's position unit is fixed (2^-20 turn): a factor group that
 * would give another one is refused; so are modes other than CSP, and the
 * injected refusal. */
static uint32_t app_check(void *ctx, uint16_t index, uint8_t sub, const uint8_t *data, uint8_t len)
{
    drive *d = (drive *)ctx;
    uint32_t v = 0;
    for (uint8_t i = 0; i < len && i < 4u; ++i) v |= (uint32_t)data[i] << (8u * i);
    if (d->fi.refuse_code && index == d->fi.refuse_index && sub == d->fi.refuse_sub) return d->fi.refuse_code;
    for (unsigned a = 0; a < DRIVE_AXES; ++a) {
        uint16_t o = AX(a);
        if (index == 0x6060u + o && len == 1 && v != 0u && v != CO402_MODE_CSP) return CO_ABORT_VALUE_RANGE;
        if ((index == 0x6091u + o && (sub == 1 || sub == 2) && v != 1u) ||
            (index == 0x6092u + o && sub == 1 && v != (uint32_t)VSA_POS_PER_TURN) ||
            (index == 0x6092u + o && sub == 2 && v != 1u))
            return CO_ABORT_VALUE_RANGE;
    }
    return 0;
}

int drive_init(drive *d, uint8_t node, const char *eds, unsigned long eds_len, const double init[2],
               double vmax, double tau, char *err, unsigned long errlen)
{
    uint8_t *p = (uint8_t *)d;
    for (unsigned long i = 0; i < sizeof *d; ++i) p[i] = 0;
    co_od_init(&d->od, d->entries, DRIVE_OD_MAX);
    if (co_eds_parse(eds, eds_len, node, &d->od, err, errlen)) return -1;
    co_od_entry *serial = co_od_find(&d->od, 0x1018, 4);
    if (serial) serial->value = serial->dflt = node;   /* one serial number per node */
    co_device_init(&d->dev, node, &d->od, app_check, d);
    for (unsigned a = 0; a < DRIVE_AXES; ++a) {
        co402_device_init(&d->fsa[a]);
        actuator *A = &d->act[a];
        A->x = init[a];
        A->vmax = vmax;
        A->pmin = -1e6;
        A->pmax = 1e6;
        A->stuck_at = -1;
        A->fb_offset_at = -1;
        d->target[a] = init[a];
        d->target_counts[a] = (int32_t)(uint32_t)(int64_t)(init[a] * VSA_COUNTS_PER_RAD + (init[a] >= 0 ? 0.5 : -0.5));
        d->follow_since[a] = -1;
    }
    d->tau = tau;
    d->period = 0.002;
    d->fi.fault_at = d->fi.fault_until = d->fi.nmt_loss_at = d->fi.hb_loss_at = -1;
    return 0;
}

/* A multi-turn position in counts, wrapped modulo 2^32 as the drive's counter. */
static int32_t counts_of(double rad)
{
    double c = rad * VSA_COUNTS_PER_RAD;
    int64_t k = (int64_t)(c >= 0 ? c + 0.5 : c - 0.5);
    return (int32_t)(uint32_t)(uint64_t)k;
}

static void raise_error(drive *d, unsigned a, uint16_t code, double t, co_txq *q)
{
    if (d->error[a] == code) return;
    d->error[a] = code;
    co_od_set(&d->od, (uint16_t)(0x603Fu + AX(a)), 0, code);
    d->emcys++;
    co_device_emcy(&d->dev, code, errreg_of(code), (uint8_t)a, (uint64_t)(t * 1e6), q);
}

static int injected_fault_active(const drive *d, double t)
{
    return d->fi.fault_at >= 0 && t >= d->fi.fault_at && (d->fi.fault_until < 0 || t < d->fi.fault_until);
}

static void update_status(drive *d, unsigned a)
{
    co402_state s = (co402_state)d->fsa[a].state;
    uint16_t sw = (uint16_t)(co402_state_bits(s) | CO402_SW_REMOTE);
    if (s == CO402_READY_TO_SWITCH_ON || s == CO402_SWITCHED_ON || s == CO402_OPERATION_ENABLED ||
        s == CO402_QUICK_STOP_ACTIVE || s == CO402_FAULT_REACTION_ACTIVE)
        sw |= CO402_SW_VOLTAGE_ENABLED;
    if (s == CO402_OPERATION_ENABLED) sw |= CO402_SW_CSP_FOLLOWING;
    if (d->follow_since[a] >= 0) sw |= CO402_SW_CSP_FOLLOWING_ERR;
    if (d->act[a].limited) sw |= CO402_SW_INTERNAL_LIMIT;
    if (d->warn[a]) sw |= CO402_SW_WARNING;
    co_od_set(&d->od, (uint16_t)(0x6041u + AX(a)), 0, sw);
    int8_t mode = (int8_t)co_od_get(&d->od, (uint16_t)(0x6060u + AX(a)), 0);
    co_od_set(&d->od, (uint16_t)(0x6061u + AX(a)), 0, mode);
}

/* The state machine of both axes, with the current controlword and faults. */
static void step_fsa(drive *d, double t, co_txq *q)
{
    for (unsigned a = 0; a < DRIVE_AXES; ++a) {
        uint16_t o = AX(a);
        co402_state before = (co402_state)d->fsa[a].state;
        uint16_t cw = (uint16_t)co_od_get(&d->od, (uint16_t)(0x6040u + o), 0);
        int qs = (int)co_od_get(&d->od, (uint16_t)(0x605Au + o), 0);
        int fault = d->error[a] != 0;
        int at_rest = d->ramp_v[a] == 0.0;
        int cause_gone = !(injected_fault_active(d, t) && (d->error[a] == d->fi.fault_code));
        /* a reset clears a latched error whose cause has gone */
        if (before == CO402_FAULT && (cw & CO402_CW_FAULT_RESET) && !(d->fsa[a].last_cw & CO402_CW_FAULT_RESET) &&
            cause_gone && d->dev.nmt == CO_NMT_OPERATIONAL) {
            d->error[a] = 0;
            co_od_set(&d->od, (uint16_t)(0x603Fu + o), 0, 0);
            fault = 0;
            if (!d->error[a ^ 1u]) co_device_emcy(&d->dev, 0x0000, 0, (uint8_t)a, (uint64_t)(t * 1e6), q);
        }
        co402_state s = co402_device_step(&d->fsa[a], cw, fault, qs, at_rest);
        if (s != before) {
            d->transitions++;
            if (s == CO402_OPERATION_ENABLED && before != CO402_QUICK_STOP_ACTIVE) {
                /* enabled: hold where the axis is until the next SYNC brings a target */
                d->target[a] = d->act[a].x;
                d->target_counts[a] = counts_of(d->act[a].x);
                d->ff[a] = 0;
            }
            if (s == CO402_QUICK_STOP_ACTIVE || s == CO402_FAULT_REACTION_ACTIVE) {
                int fr = (int)co_od_get(&d->od, (uint16_t)(0x605Eu + o), 0);
                d->ramp_v[a] = (s == CO402_FAULT_REACTION_ACTIVE && fr == 0) ? 0.0 : d->act[a].v;
                d->target[a] = d->act[a].x;
            }
            if (s != CO402_OPERATION_ENABLED && s != CO402_QUICK_STOP_ACTIVE && s != CO402_FAULT_REACTION_ACTIVE) {
                d->target[a] = d->act[a].x;   /* power stage off or fault: the brake holds */
                d->ff[a] = 0;
                d->ramp_v[a] = 0;
            }
        }
        update_status(d, a);
    }
}

/* The interpolation time period 0x60C2 of axis offset o, s (value x 10^index); the
 * communication cycle period when it is not set. */
static double interp_period(const drive *d, uint16_t o)
{
    double v = (double)co_od_get(&d->od, (uint16_t)(0x60C2u + o), 1);
    int idx = (int)co_od_get(&d->od, (uint16_t)(0x60C2u + o), 2);
    double p = v;
    for (; idx < 0; ++idx) p *= 0.1;
    for (; idx > 0; --idx) p *= 10.0;
    return p > 0 ? p : d->period;
}

static void on_sync(drive *d, double t, co_txq *q)
{
    /* feed-forward: the velocity offset 0x60B1 where the master sends it (RPDO3 valid),
     * else the drive's own, the target's change over the interpolation time period */
    int offset_sent = !((uint32_t)co_od_get(&d->od, 0x1402, 1) & 0x80000000u);
    d->syncs++;
    d->last_sync = t;
    if (!d->fresh_target) d->stale_syncs++;
    for (unsigned a = 0; a < DRIVE_AXES; ++a) {
        uint16_t o = AX(a);
        d->warn[a] = 0;
        if (d->fsa[a].state == CO402_OPERATION_ENABLED &&
            co_od_get(&d->od, (uint16_t)(0x6061u + o), 0) == CO402_MODE_CSP) {
            if (d->fresh_target) {
                int32_t tc = (int32_t)co_od_get(&d->od, (uint16_t)(0x607Au + o), 0);
                double step = (double)vsa_pos_diff(tc, d->target_counts[a]) * VSA_RAD_PER_COUNT;
                d->target[a] += step;
                d->target_counts[a] = tc;
                d->ff[a] = offset_sent ? (double)(int32_t)co_od_get(&d->od, (uint16_t)(0x60B1u + o), 0) * VSA_RAD_PER_COUNT
                                       : step / interp_period(d, o);
            } else {
                d->warn[a] = 1;   /* a SYNC without a new target: the old one is kept */
                d->ff[a] = 0;
            }
        }
        double meas = actuator_sensor(&d->act[a], t);
        co_od_set(&d->od, (uint16_t)(0x6064u + o), 0, counts_of(meas));
        co_od_set(&d->od, (uint16_t)(0x606Cu + o), 0, (int32_t)(d->act[a].v * VSA_COUNTS_PER_RAD));
        co_od_set(&d->od, (uint16_t)(0x60F4u + o), 0, (int32_t)((d->target[a] - d->act[a].x) * VSA_COUNTS_PER_RAD));
        update_status(d, a);
    }
    d->fresh_target = 0;
    co_device_sync_tpdos(&d->dev, (uint64_t)(t * 1e6), q);
}

void drive_on_frame(drive *d, const co_frame *f, double t, co_txq *q)
{
    unsigned ev = co_device_on_frame(&d->dev, f, (uint64_t)(t * 1e6), q);
    uint32_t rpdo1 = (uint32_t)co_od_get(&d->od, 0x1400, 1) & 0x7FFu;
    if (f->id == rpdo1 && d->dev.nmt == CO_NMT_OPERATIONAL && !(ev & CO_DEV_EV_PDO_LENGTH)) d->fresh_target = 1;
    if (ev & CO_DEV_EV_RESET_APP) {
        for (unsigned a = 0; a < DRIVE_AXES; ++a) {
            co402_device_init(&d->fsa[a]);
            d->error[a] = 0;
            d->target[a] = d->act[a].x;
            d->ff[a] = 0;
        }
    }
    if (ev & CO_DEV_EV_PDO_LENGTH) co_device_emcy(&d->dev, 0x8210, 0x11, 0, (uint64_t)(t * 1e6), q);
    uint32_t period_us = (uint32_t)co_od_get(&d->od, 0x1006, 0);
    d->period = period_us ? period_us * 1e-6 : 0.002;
    if (ev & CO_DEV_EV_SYNC) on_sync(d, t, q);
    if (ev & (CO_DEV_EV_WRITE | CO_DEV_EV_NMT | CO_DEV_EV_RESET_APP)) step_fsa(d, t, q);
}

static void connection_lost(drive *d, uint16_t code, double t, co_txq *q)
{
    for (unsigned a = 0; a < DRIVE_AXES; ++a) {
        int opt = (int)co_od_get(&d->od, (uint16_t)(0x6007u + AX(a)), 0);
        co402_state s = (co402_state)d->fsa[a].state;
        if (s != CO402_OPERATION_ENABLED && s != CO402_QUICK_STOP_ACTIVE) continue;
        if (opt == 1) raise_error(d, a, code, t, q);
        else if (opt == 2) co_od_set(&d->od, (uint16_t)(0x6040u + AX(a)), 0, CO402_CW_DISABLE_VOLTAGE);
        else if (opt == 3) co_od_set(&d->od, (uint16_t)(0x6040u + AX(a)), 0, CO402_CW_QUICK_STOP);
    }
}

void drive_step(drive *d, double t, double dt, co_txq *q)
{
    uint64_t now = (uint64_t)(t * 1e6);
    /* dynamics */
    for (unsigned a = 0; a < DRIVE_AXES; ++a) {
        actuator *A = &d->act[a];
        co402_state s = (co402_state)d->fsa[a].state;
        double goal = d->target[a], ff = 0;
        if (s == CO402_OPERATION_ENABLED) {
            double since = t - d->last_sync;
            if (since > 1.5 * d->period) since = 1.5 * d->period;   /* no runaway when SYNCs are late */
            if (since < 0) since = 0;
            goal = d->target[a] + d->ff[a] * since;
            ff = d->ff[a];
        } else if (s == CO402_QUICK_STOP_ACTIVE || s == CO402_FAULT_REACTION_ACTIVE) {
            double dec = (double)(uint32_t)co_od_get(&d->od, (uint16_t)(0x6085u + AX(a)), 0) * VSA_RAD_PER_COUNT;
            double v = d->ramp_v[a], dv = dec * dt;
            v = v > dv ? v - dv : v < -dv ? v + dv : 0.0;
            d->ramp_v[a] = v;
            d->target[a] += v * dt;
            goal = d->target[a];
            ff = v;
        }
        actuator_step(A, goal, ff, d->tau, t, dt);
        /* following error (0x6065 window, 0x6066 time): a stuck or overloaded axis */
        if (s == CO402_OPERATION_ENABLED) {
            double win = (double)(uint32_t)co_od_get(&d->od, (uint16_t)(0x6065u + AX(a)), 0) * VSA_RAD_PER_COUNT;
            double tmo = (double)(uint16_t)co_od_get(&d->od, (uint16_t)(0x6066u + AX(a)), 0) * 1e-3;
            double e = d->target[a] - A->x;
            if (e > win || e < -win) {
                if (d->follow_since[a] < 0) d->follow_since[a] = t;
                if (t - d->follow_since[a] >= tmo) raise_error(d, a, 0x8611, t, q);
            } else {
                d->follow_since[a] = -1;
            }
        } else {
            d->follow_since[a] = -1;
        }
    }
    /* injected faults */
    if (injected_fault_active(d, t))
        for (unsigned a = 0; a < DRIVE_AXES; ++a) if (!d->error[a]) raise_error(d, a, d->fi.fault_code, t, q);
    if (d->fi.nmt_loss_at >= 0 && t >= d->fi.nmt_loss_at && !d->nmt_lost_done && d->dev.nmt == CO_NMT_OPERATIONAL) {
        d->nmt_lost_done = 1;
        co_device_enter_preop(&d->dev);
        connection_lost(d, 0x8100, t, q);
    }
    d->hb_lost = d->fi.hb_loss_at >= 0 && t >= d->fi.hb_loss_at;
    unsigned ev = co_device_poll(&d->dev, now, q);
    if (ev & CO_DEV_EV_RPDO_TIMEOUT)
        for (unsigned a = 0; a < DRIVE_AXES; ++a)
            if (d->fsa[a].state == CO402_OPERATION_ENABLED) raise_error(d, a, 0x8250, t, q);
    if (ev & CO_DEV_EV_HB_LOST) connection_lost(d, 0x8130, t, q);
    step_fsa(d, t, q);
}

uint16_t drive_error(const drive *d)
{
    return d->error[0] ? d->error[0] : d->error[1];
}
