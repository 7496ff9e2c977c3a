/*
 * co_master.c -- the CANopen master of CiA 402 drives (see co_master.h;
 * CiA 301 7.2.8 NMT and heartbeat, 7.2.4 SDO, 7.2.5 SYNC, 7.2.7 EMCY; CiA 402-2
 * 6.4 state machine; PROTOCOL.md "Start-up" for the configuration list).
 */
#include "co_master.h"

#include "co_pdo.h"

#define BOOT_RESEND_US 500000u   /* reset communication is repeated this often while waiting */
#define SDO_ATTEMPTS 2u          /* a step whose answer timed out is sent once more */
/* After a boot-up the first SDO request waits this long, and SDO answers that
 * arrive meanwhile are dropped: a node that booted twice (its own power-on
 * boot-up, then the one of our reset communication) answers a request sent
 * between the two only after its second boot-up, and that answer must not be
 * taken for one of the new configuration. */
#define BOOT_SETTLE_US 10000u
/* SDO answers beyond one per request that mean a duplicated node (one can be a
 * late answer to a request that timed out and was sent again) */
#define SDO_EXTRA_DUPLICATE 3u

#define AX(a) CO402_AXIS_OFFSET(a)

void co_master_config_default(co_master_config *c)
{
    uint8_t *p = (uint8_t *)c;
    for (unsigned i = 0; i < sizeof *c; ++i) p[i] = 0;
    c->master_id = 127;
    c->n_nodes = 3;
    c->node_id[0] = 1;
    c->node_id[1] = 2;
    c->node_id[2] = 3;
    c->axes = 2;
    c->sync_us = 2000;
    c->hb_ms = 100;
    c->hb_timeout_ms = 300;
    c->rpdo_timeout_ms = 50;
    c->status_inhibit_100us = 100;
    c->status_timer_ms = 100;
    c->control_min_ms = 10;
    c->emcy_inhibit_100us = 100;
    c->velocity_offset = 0;
    c->follow_window = 50066;        /* 0.3 rad */
    c->follow_timeout_ms = 10;
    c->qs_decel = 16688605;          /* 100 rad/s^2 */
    c->gear_motor = 1;
    c->gear_shaft = 1;
    c->feed = 1u << 20;
    c->boot_timeout_ms = 2000;
    c->sdo_timeout_us = 250000;
    c->own_echo = 1;
}

/* ------------------------------------------------------------------ steps */
static int put(co_master *m, uint16_t index, uint8_t sub, uint8_t size, uint32_t value, uint8_t check,
               uint32_t mask, uint8_t add_node)
{
    if (m->n_steps >= CO_MASTER_MAX_STEPS) return -1;
    co_mstep *s = &m->steps[m->n_steps++];
    s->index = index;
    s->sub = sub;
    s->size = size;
    s->check = check;
    s->add_node = add_node;
    s->value = size == 4 ? value : value & ((1u << (8u * size)) - 1u);
    s->mask = mask;
    return 0;
}
static int wr(co_master *m, uint16_t index, uint8_t sub, uint8_t size, uint32_t value)
{
    return put(m, index, sub, size, value, 0, 0, 0);
}

/* One PDO: disabled (COB-ID bit 31), or disable, transmission type, the extra
 * communication entries, mapping cleared, one entry per axis, count, enable
 * (CiA 301 7.5.2.35-38: a mapping changes only while the PDO is invalid and its
 * count is 0). */
static int pdo(co_master *m, uint16_t comm, uint32_t cob_base, int enable, uint8_t type, uint16_t object,
               uint8_t bits, const uint16_t *extra_sub, const uint32_t *extra_val, unsigned n_extra)
{
    uint16_t map = (uint16_t)(comm + 0x200u);
    int r = put(m, comm, 1, 4, CO_PDO_COBID_INVALID | cob_base, 0, 0, 1);
    if (!enable) return r;
    r |= wr(m, comm, 2, 1, type);
    for (unsigned i = 0; i < n_extra; ++i) r |= wr(m, comm, (uint8_t)extra_sub[i], 2, extra_val[i]);
    r |= wr(m, map, 0, 1, 0);
    for (unsigned a = 0; a < m->cfg.axes; ++a)
        r |= wr(m, map, (uint8_t)(a + 1u), 4, co_pdo_entry((uint16_t)(object + AX(a)), 0, bits));
    r |= wr(m, map, 0, 1, m->cfg.axes);
    r |= put(m, comm, 1, 4, cob_base, 0, 0, 1);
    return r;
}

/* The configuration list (PROTOCOL.md "Start-up"), the same for every node. */
static int build_steps(co_master *m)
{
    const co_master_config *c = &m->cfg;
    int r = 0;
    m->n_steps = 0;
    r |= put(m, 0x1000, 0, 4, 402u, 1, 0xFFFFu, 0);                  /* device profile CiA 402 */
    for (unsigned a = 0; a < c->axes; ++a)
        r |= put(m, (uint16_t)(0x6502u + AX(a)), 0, 4, CO402_SUPPORTED_CSP, 1, CO402_SUPPORTED_CSP, 0);
    r |= wr(m, 0x1017, 0, 2, c->hb_ms);
    r |= wr(m, 0x1016, 1, 4, ((uint32_t)c->master_id << 16) | c->hb_timeout_ms);
    r |= wr(m, 0x1006, 0, 4, c->sync_us);
    r |= wr(m, 0x1015, 0, 2, c->emcy_inhibit_100us);
    const uint16_t rp1_sub[] = {5};
    const uint32_t rp1_val[] = {c->rpdo_timeout_ms};
    r |= pdo(m, 0x1400, 0x200, 1, 1, 0x607A, 32, rp1_sub, rp1_val, 1);       /* RPDO1 targets, synchronous */
    r |= pdo(m, 0x1401, 0x300, 1, 255, 0x6040, 16, 0, 0, 0);                 /* RPDO2 controlwords, event */
    r |= pdo(m, 0x1402, 0x400, c->velocity_offset, 1, 0x60B1, 32, 0, 0, 0);  /* RPDO3 velocity offsets */
    r |= pdo(m, 0x1403, 0x500, 0, 0, 0, 0, 0, 0, 0);
    r |= pdo(m, 0x1800, 0x180, 1, 1, 0x6064, 32, 0, 0, 0);                   /* TPDO1 positions, every SYNC */
    const uint16_t tp2_sub[] = {3, 5};
    const uint32_t tp2_val[] = {c->status_inhibit_100us, c->status_timer_ms};
    r |= pdo(m, 0x1801, 0x280, 1, 255, 0x6041, 16, tp2_sub, tp2_val, 2);     /* TPDO2 statuswords, on change */
    r |= pdo(m, 0x1802, 0x380, 0, 0, 0, 0, 0, 0, 0);
    r |= pdo(m, 0x1803, 0x480, 0, 0, 0, 0, 0, 0, 0);
    for (unsigned a = 0; a < c->axes; ++a) {
        uint16_t o = AX(a);
        r |= wr(m, (uint16_t)(0x6060u + o), 0, 1, CO402_MODE_CSP);
        r |= wr(m, (uint16_t)(0x60C2u + o), 1, 1, m->interp_value);
        r |= wr(m, (uint16_t)(0x60C2u + o), 2, 1, (uint32_t)(uint8_t)m->interp_index);
        r |= wr(m, (uint16_t)(0x6065u + o), 0, 4, c->follow_window);
        r |= wr(m, (uint16_t)(0x6066u + o), 0, 2, c->follow_timeout_ms);
        r |= wr(m, (uint16_t)(0x605Au + o), 0, 2, CO402_QS_STOP_THEN_DISABLE);
        r |= wr(m, (uint16_t)(0x605Eu + o), 0, 2, 2);                        /* fault reaction: quick stop ramp */
        r |= wr(m, (uint16_t)(0x6007u + o), 0, 2, 1);                        /* loss of the master: Fault */
        r |= wr(m, (uint16_t)(0x6085u + o), 0, 4, c->qs_decel);
        r |= wr(m, (uint16_t)(0x6091u + o), 1, 4, c->gear_motor);
        r |= wr(m, (uint16_t)(0x6091u + o), 2, 4, c->gear_shaft);
        r |= wr(m, (uint16_t)(0x6092u + o), 1, 4, c->feed);
        r |= wr(m, (uint16_t)(0x6092u + o), 2, 4, 1);
    }
    return r;
}

const co_mstep *co_master_step_at(const co_master *m, unsigned i)
{
    return i < m->n_steps ? &m->steps[i] : 0;
}

const char *co_master_init(co_master *m, const co_master_config *cfg)
{
    uint8_t *p = (uint8_t *)m;
    for (unsigned i = 0; i < sizeof *m; ++i) p[i] = 0;
    m->cfg = *cfg;
    const co_master_config *c = &m->cfg;
    if (c->n_nodes < 1 || c->n_nodes > CO_MASTER_MAX_NODES) return "number of nodes out of range";
    if (c->axes < 1 || c->axes > CO_MASTER_AXES) return "axes per drive must be 1 or 2";
    if (c->master_id < 1 || c->master_id > 127) return "master node id must be 1..127";
    for (unsigned k = 0; k < c->n_nodes; ++k) {
        if (c->node_id[k] < 1 || c->node_id[k] > 127) return "node ids must be 1..127";
        if (c->node_id[k] == c->master_id) return "a node id equals the master's";
        for (unsigned j = 0; j < k; ++j)
            if (c->node_id[j] == c->node_id[k]) return "node ids must be distinct";
    }
    if (c->hb_ms == 0 || c->hb_timeout_ms <= c->hb_ms) return "heartbeat consumer time must exceed the producer time";
    if (c->control_min_ms == 0 || c->status_timer_ms == 0) return "controlword spacing and refresh must be > 0";
    /* 0x60C2: period = value * 10^index s, value 1..255, index -3..-6 (the drive's EDS range) */
    uint32_t scale = 1000u;
    int8_t index = -3;
    while (index >= -6 && (c->sync_us % scale != 0u || c->sync_us / scale > 255u || c->sync_us / scale == 0u)) {
        scale /= 10u;
        index--;
    }
    if (index < -6 || c->sync_us == 0u) return "SYNC period not expressible as 1..255 x 10^-3..10^-6 s (0x60C2)";
    m->interp_value = (uint8_t)(c->sync_us / scale);
    m->interp_index = index;
    if (build_steps(m)) return "configuration list longer than CO_MASTER_MAX_STEPS";
    for (unsigned k = 0; k < c->n_nodes; ++k) {
        co_master_node *d = &m->node[k];
        d->id = c->node_id[k];
        d->nmt = CO_MASTER_NMT_UNKNOWN;
        for (unsigned a = 0; a < CO_MASTER_AXES; ++a) {
            d->state[a] = CO402_UNKNOWN;
            d->want[a] = CO402_WANT_DISABLED;
        }
        co_sdoc_init(&d->sdo, d->id, c->sdo_timeout_us);
    }
    return 0;
}

/* ------------------------------------------------------------------ helpers */
static int node_index(const co_master *m, uint8_t id)
{
    if (id == 0) return -1;
    for (unsigned k = 0; k < m->cfg.n_nodes; ++k)
        if (m->node[k].id == id) return (int)k;
    return -1;
}

static void send_nmt(co_txq *q, uint8_t cs, uint8_t id)
{
    co_frame f;
    co_nmt_encode(cs, id, &f);
    co_txq_push(q, &f);
}

static int in_fault(uint8_t s) { return s == CO402_FAULT || s == CO402_FAULT_REACTION_ACTIVE; }

static void update_axis_faults(co_master *m, co_master_node *d)
{
    int any = 0;
    for (unsigned a = 0; a < m->cfg.axes; ++a) any |= in_fault(d->state[a]);
    if (any) d->faults |= CO_MF_AXIS;
    else d->faults &= ~CO_MF_AXIS;
}

static void begin_boot(co_master_node *d, uint64_t now, co_txq *q)
{
    send_nmt(q, CO_NMT_CS_RESET_COMM, d->id);
    d->phase = CO_MN_BOOT;
    d->phase_us = d->since_us = now;
    d->boot_seen = 0;
}

static void begin_config(co_master *m, co_master_node *d, uint64_t now, uint64_t settle_us)
{
    d->phase = CO_MN_CONFIG;
    d->phase_us = now;
    d->since_us = now + settle_us;   /* no request before; answers before are stale */
    d->step = 0;
    d->reading = 0;
    d->attempt = 0;
    d->configs++;
    d->sdo_extra = 0;
    co_sdoc_init(&d->sdo, d->id, m->cfg.sdo_timeout_us);
}

static void node_started(co_master_node *d, uint64_t now)
{
    d->phase = CO_MN_OPERATIONAL;
    d->phase_us = now;
    d->hb_us = now;                  /* the consumer time runs from here */
    d->faults &= ~(CO_MF_NMT | CO_MF_CONFIG | CO_MF_BOOT | CO_MF_HEARTBEAT);
    d->fail = CO_MFAIL_NONE;
    d->cw_sent = 0;
    d->events |= CO_ME_STARTED;
}

static void fail(co_master_node *d, co_mfail why, uint16_t index, uint8_t sub, uint32_t code, uint32_t value,
                 uint32_t expected)
{
    d->phase = CO_MN_FAILED;
    d->fail = (uint8_t)why;
    d->fail_index = index;
    d->fail_sub = sub;
    d->fail_code = code;
    d->fail_value = value;
    d->fail_expected = expected;
    d->faults |= why == CO_MFAIL_NO_BOOT ? CO_MF_BOOT : CO_MF_CONFIG;
    d->events |= CO_ME_FAILED;
}

/* The node is not OPERATIONAL although it should be: what the drive does now
 * is unknown until it is configured and started again. */
static void nmt_lost(co_master *m, co_master_node *d)
{
    d->faults |= CO_MF_NMT;
    for (unsigned a = 0; a < m->cfg.axes; ++a) d->state[a] = CO402_UNKNOWN;
}

/* ------------------------------------------------------------------ start */
void co_master_start(co_master *m, uint64_t now_us, co_txq *q)
{
    m->started = 1;
    m->all_up = 0;
    for (unsigned k = 0; k < m->cfg.n_nodes; ++k) begin_boot(&m->node[k], now_us, q);
    co_frame f;
    co_hb_encode(m->cfg.master_id, CO_NMT_BOOTUP, &f);   /* the master's own boot-up (CiA 302) */
    co_txq_push(q, &f);
    m->hb_next_us = now_us + (uint64_t)m->cfg.hb_ms * 1000u;
}

int co_master_started(const co_master *m, unsigned *k)
{
    if (m->all_up) return 1;
    for (unsigned i = 0; i < m->cfg.n_nodes; ++i)
        if (m->node[i].phase == CO_MN_FAILED) {
            if (k) *k = i;
            return -1;
        }
    return 0;
}

/* Issue the request of the current step (its write, or its read). */
static void request_step(co_master *m, co_master_node *d, uint64_t now, co_txq *q)
{
    const co_mstep *s = &m->steps[d->step];
    if (s->check || d->reading) {
        (void)co_sdoc_upload(&d->sdo, s->index, s->sub, now, q);
        return;
    }
    uint32_t v = s->value + (s->add_node ? d->id : 0u);
    uint8_t b[4];
    co_put_u32(b, v);
    (void)co_sdoc_download(&d->sdo, s->index, s->sub, b, s->size, now, q);
}

/* The answer of the current transfer: go on, retry, or fail. */
static void config_progress(co_master *m, co_master_node *d, uint64_t now, co_txq *q)
{
    co_sdo_client *c = &d->sdo;
    co_sdoc_poll(c, now, q);
    if (c->state == CO_SDOC_BUSY) return;
    if (c->state == CO_SDOC_IDLE) {
        d->attempt = 1;
        request_step(m, d, now, q);
        return;
    }
    const co_mstep *s = &m->steps[d->step];
    uint32_t want = s->value + (s->add_node ? d->id : 0u);
    if (c->state == CO_SDOC_ABORTED) {
        uint32_t code = c->abort_code;
        int by_server = c->abort_by_server;
        co_sdoc_ack(c);
        if (by_server) {
            fail(d, CO_MFAIL_ABORT, s->index, s->sub, code, 0, want);
        } else if (code == CO_ABORT_TIMEOUT && d->attempt < SDO_ATTEMPTS) {
            d->attempt++;
            request_step(m, d, now, q);
        } else {
            fail(d, code == CO_ABORT_TIMEOUT ? CO_MFAIL_TIMEOUT : CO_MFAIL_PROTOCOL, s->index, s->sub, code, 0, want);
        }
        return;
    }
    /* DONE */
    uint8_t len = c->len;
    uint32_t got = co_sdoc_value(c);
    co_sdoc_ack(c);
    if (s->check) {
        if ((got & s->mask) != want) {
            fail(d, CO_MFAIL_CHECK, s->index, s->sub, 0, got, want);
            return;
        }
    } else if (!d->reading) {
        d->reading = 1;                      /* written: now read it back */
        d->attempt = 1;
        request_step(m, d, now, q);
        return;
    } else {
        uint32_t mask = s->size == 4 ? 0xFFFFFFFFu : (1u << (8u * s->size)) - 1u;
        if (len != s->size || (got & mask) != want) {
            fail(d, CO_MFAIL_READBACK, s->index, s->sub, 0, got, want);
            return;
        }
    }
    d->reading = 0;
    d->attempt = 1;
    if (++d->step < m->n_steps) {
        request_step(m, d, now, q);
        return;
    }
    send_nmt(q, CO_NMT_CS_START, d->id);
    d->phase = CO_MN_STARTING;
    d->phase_us = now;
    /* our heartbeat at once: the drive's consumer (0x1016:01) is armed by the
     * first heartbeat after its configuration, so from now on it watches us */
    m->hb_next_us = now;
}

/* The CiA 402 sequencer of one node: the next controlword of each axis, sent
 * in RPDO2 when it changes (at least control_min_ms apart) and refreshed every
 * status_timer_ms (an event RPDO lost on the way is not repeated otherwise). */
static void sequence(co_master *m, co_master_node *d, uint64_t now, co_txq *q)
{
    uint16_t cw[CO_MASTER_AXES] = {0, 0};
    int changed = !d->cw_sent;
    for (unsigned a = 0; a < m->cfg.axes; ++a) {
        if (d->reset_req[a] && !in_fault(d->state[a]) && d->state[a] != CO402_UNKNOWN) d->reset_req[a] = 0;
        cw[a] = co402_master_cw((co402_state)d->state[a], (co402_want)d->want[a], d->reset_req[a] && d->state[a] == CO402_FAULT,
                                d->controlword[a]);
        changed |= cw[a] != d->controlword[a];
    }
    uint64_t since = now - d->cw_us;
    if (!((changed && since >= (uint64_t)m->cfg.control_min_ms * 1000u) || since >= (uint64_t)m->cfg.status_timer_ms * 1000u))
        return;
    co_frame f;
    f.id = CO_ID_RPDO(1, d->id);
    f.dlc = (uint8_t)(2u * m->cfg.axes);
    for (unsigned i = 0; i < 8u; ++i) f.data[i] = 0;
    for (unsigned a = 0; a < m->cfg.axes; ++a) {
        co_put_u16(&f.data[2u * a], cw[a]);
        d->controlword[a] = cw[a];
        if (cw[a] == CO402_CW_FAULT_RESET) d->reset_req[a] = 0;   /* the edge is out: one per request */
    }
    co_txq_push(q, &f);
    d->cw_us = now;
    d->cw_sent = 1;
}

static void node_poll(co_master *m, co_master_node *d, uint64_t now, co_txq *q)
{
    const co_master_config *c = &m->cfg;
    switch (d->phase) {
    case CO_MN_BOOT:
        if (now - d->phase_us >= (uint64_t)c->boot_timeout_ms * 1000u) {
            fail(d, CO_MFAIL_NO_BOOT, 0, 0, 0, 0, 0);
        } else if (now - d->since_us >= BOOT_RESEND_US) {
            send_nmt(q, CO_NMT_CS_RESET_COMM, d->id);
            d->since_us = now;
        }
        break;
    case CO_MN_CONFIG:
        if (now >= d->since_us) config_progress(m, d, now, q);
        break;
    case CO_MN_STARTING:
        if (now - d->phase_us >= (uint64_t)c->boot_timeout_ms * 1000u) fail(d, CO_MFAIL_NO_START, 0, 0, 0, 0, 0);
        break;
    case CO_MN_OPERATIONAL:
        if (!(d->faults & CO_MF_HEARTBEAT) && now - d->hb_us > (uint64_t)c->hb_timeout_ms * 1000u) {
            d->faults |= CO_MF_HEARTBEAT;
            d->events |= CO_ME_HB_LOST;
        }
        if (!(d->faults & CO_MF_NMT)) sequence(m, d, now, q);
        break;
    default:
        break;
    }
}

void co_master_poll(co_master *m, uint64_t now_us, co_txq *q)
{
    if (!m->started) return;
    if (now_us >= m->hb_next_us) {
        co_frame f;
        co_hb_encode(m->cfg.master_id, m->all_up ? CO_NMT_OPERATIONAL : CO_NMT_PREOP, &f);
        co_txq_push(q, &f);
        m->hbs_sent++;
        m->hb_next_us += (uint64_t)m->cfg.hb_ms * 1000u;
        if (m->hb_next_us <= now_us) m->hb_next_us = now_us + (uint64_t)m->cfg.hb_ms * 1000u;
    }
    int up = 1;
    for (unsigned k = 0; k < m->cfg.n_nodes; ++k) {
        node_poll(m, &m->node[k], now_us, q);
        up &= m->node[k].phase == CO_MN_OPERATIONAL;
    }
    if (up) m->all_up = 1;
}

/* ------------------------------------------------------------------ receive */
static co_mrx on_heartbeat(co_master *m, co_master_node *d, const co_frame *f, uint64_t now, co_txq *q)
{
    uint8_t n, st;
    if (co_hb_decode(f, &n, &st) != CO_OK) {
        m->bad++;
        return CO_MRX_BAD;
    }
    d->hbs++;
    d->hb_us = now;
    if (d->faults & CO_MF_HEARTBEAT) {
        d->faults &= ~CO_MF_HEARTBEAT;
        d->events |= CO_ME_HB_BACK;
    }
    if (st != d->nmt) d->events |= CO_ME_NMT;
    d->nmt = st;
    if (st == CO_NMT_BOOTUP) {
        d->boots++;
        d->boot_seen = 1;
        d->events |= CO_ME_BOOT;
        if (d->phase == CO_MN_BOOT || d->phase == CO_MN_CONFIG || d->phase == CO_MN_STARTING)
            begin_config(m, d, now, BOOT_SETTLE_US);   /* (re)configure from the first step: the node was reset */
        else if (d->phase == CO_MN_OPERATIONAL)
            nmt_lost(m, d);
        (void)q;
        return CO_MRX_NONE;
    }
    if (d->phase == CO_MN_STARTING && st == CO_NMT_OPERATIONAL) node_started(d, now);
    else if (d->phase == CO_MN_OPERATIONAL && st != CO_NMT_OPERATIONAL) nmt_lost(m, d);
    return CO_MRX_NONE;
}

static co_mrx on_emcy(co_master *m, co_master_node *d, const co_frame *f)
{
    uint8_t n;
    co_emcy e;
    if (co_emcy_decode(f, &n, &e) != CO_OK) {
        m->bad++;
        return CO_MRX_BAD;
    }
    d->emcy = e;
    d->emcys++;
    d->events |= CO_ME_EMCY;
    if (e.code) d->faults |= CO_MF_EMCY;
    else d->faults &= ~CO_MF_EMCY;           /* error reset: no error left in the drive */
    return CO_MRX_NONE;
}

/* A TPDO of node d with bytes_per_axis of our map per axis: 0 when it is
 * shorter (not processed, CiA 301); else 1, and the node is OPERATIONAL
 * (CiA 301: PDOs only there). */
static int take_tpdo(co_master *m, co_master_node *d, const co_frame *f, unsigned bytes_per_axis, uint64_t now)
{
    if (f->dlc < bytes_per_axis * m->cfg.axes) {
        m->bad++;
        return 0;
    }
    if (d->phase == CO_MN_STARTING) node_started(d, now);
    return 1;
}

static co_mrx on_positions(co_master *m, co_master_node *d, const co_frame *f, uint64_t now)
{
    if (!take_tpdo(m, d, f, 4, now)) return CO_MRX_BAD;
    d->tpdo_pos++;
    if (m->sync_echoed == 0 || m->echo_missing) {
        m->stale++;
        return CO_MRX_STALE;
    }
    co_mrx r = CO_MRX_POSITION;
    if (d->pos_seen && d->pos_sync == m->sync_echoed) {
        if (d->in_interval < 255u) d->in_interval++;
        if (!d->pos_late) {
            m->duplicate++;
            return CO_MRX_DUPLICATE;
        }
        m->late++;                   /* the one before was the answer to a SYNC the drive had missed */
        d->pos_late--;
        r = CO_MRX_LATE;
    } else {
        /* The SYNCs it missed before stay to its credit: a drive one SYNC behind for a
         * while answers one per interval, then two to catch up; one whose host stalled
         * answers the SYNCs it missed in bursts over the next intervals. Once it has
         * answered once an interval for CO_MASTER_STEADY_INTERVALS, what is left of the
         * credit is lost frames, carried up to CO_MASTER_LATE_CARRY; until then up to
         * CO_MASTER_STALL_CARRY. Before its first answer every earlier SYNC is one it
         * may still answer: the first TPDO1 seen after SYNC 2 is often the answer to
         * SYNC 1, its own follows it. */
        uint32_t missed = d->pos_seen ? m->sync_echoed - d->pos_sync - 1u : m->sync_echoed - 1u;
        if (d->pos_seen && missed == 0u && d->in_interval == 1u) {
            if (d->steady < 255u) d->steady++;
        } else {
            d->steady = 0;
        }
        d->in_interval = 1;
        const uint32_t cap = d->steady >= CO_MASTER_STEADY_INTERVALS ? CO_MASTER_LATE_CARRY : CO_MASTER_STALL_CARRY;
        uint32_t carried = d->pos_late < cap ? d->pos_late : cap;
        if (!d->pos_seen && missed > cap) missed = cap;
        missed += carried;
        d->pos_late = (uint8_t)(missed > 255u ? 255u : missed);
    }
    for (unsigned a = 0; a < m->cfg.axes; ++a) d->pos[a] = (int32_t)co_get_u32(&f->data[4u * a]);
    d->pos_sync = m->sync_echoed;
    d->pos_seen = 1;
    return r;
}

static co_mrx on_status(co_master *m, co_master_node *d, const co_frame *f, uint64_t now)
{
    if (!take_tpdo(m, d, f, 2, now)) return CO_MRX_BAD;
    d->tpdo_status++;
    int any_fault = 0;
    for (unsigned a = 0; a < m->cfg.axes; ++a) {
        uint16_t sw = co_get_u16(&f->data[2u * a]);
        uint8_t s = (uint8_t)co402_state_of(sw);
        if (s != d->state[a]) d->events |= CO_ME_STATE;
        d->statusword[a] = sw;
        d->state[a] = s;
        any_fault |= in_fault(s);
    }
    int was = (d->faults & CO_MF_AXIS) != 0;
    update_axis_faults(m, d);
    /* a Fault is left only through a fault reset, which clears the drive's error:
     * that also ends an EMCY the drive did not reset by message */
    if (was && !any_fault) d->faults &= ~CO_MF_EMCY;
    return CO_MRX_NONE;
}

/* An SDO answer that cannot belong to the outstanding expedited request (another
 * object, or a write's confirmation while we read) is dropped instead of ending
 * the transfer: a late answer to an earlier request, or the second answer of a
 * duplicated node, which the running master then detects by its PDOs. */
static int sdo_answers_request(const co_sdo_client *c, const co_frame *f)
{
    co_sdo_msg msg;
    if (c->state != CO_SDOC_BUSY || co_sdo_decode(f, 0, &msg) != CO_OK) return 1;   /* the client judges it */
    switch (msg.cmd) {
    case CO_SDO_RSP_UPLOAD_INIT: return c->upload && msg.index == c->index && msg.sub == c->sub;
    case CO_SDO_RSP_DOWNLOAD_INIT: return !c->upload && msg.index == c->index && msg.sub == c->sub;
    case CO_SDO_ABORT: return msg.index == c->index && msg.sub == c->sub;
    default: return 1;
    }
}

co_mrx co_master_on_frame(co_master *m, const co_frame *f, int own, uint64_t now_us, co_txq *q, unsigned *k)
{
    uint8_t n = 0, p = 0;
    co_kind kind = co_classify(f->id, &n, &p);
    int ki = node_index(m, n);
    if (k) *k = ki >= 0 ? (unsigned)ki : 0u;
    m->frames_in++;
    if (own) {
        if (kind == CO_KIND_SYNC && m->cfg.own_echo) {
            m->sync_echoed += 1u + m->echo_missing;   /* echoes that never came were SYNCs on the bus */
            m->echo_missing = 0;
        }
        return CO_MRX_NONE;
    }
    switch (kind) {
    case CO_KIND_NMT:
    case CO_KIND_SYNC:
        m->other_master++;
        return CO_MRX_OTHER_MASTER;
    case CO_KIND_RPDO:
        if (ki < 0) return CO_MRX_FOREIGN;
        m->other_master++;
        return CO_MRX_OTHER_MASTER;
    default:
        break;
    }
    if (ki < 0) return CO_MRX_FOREIGN;
    co_master_node *d = &m->node[ki];
    switch (kind) {
    case CO_KIND_HB:
        return on_heartbeat(m, d, f, now_us, q);
    case CO_KIND_EMCY:
        return on_emcy(m, d, f);
    case CO_KIND_SDO_TX:
        if (f->dlc != 8u) {
            m->bad++;
            return CO_MRX_BAD;
        }
        if (d->phase == CO_MN_CONFIG && now_us < d->since_us) return CO_MRX_NONE;   /* stale (BOOT_SETTLE_US) */
        if (d->sdo.state != CO_SDOC_BUSY || !sdo_answers_request(&d->sdo, f)) {
            m->sdo_unrelated++;
            if (d->phase == CO_MN_CONFIG && ++d->sdo_extra >= SDO_EXTRA_DUPLICATE)
                fail(d, CO_MFAIL_DUPLICATE, d->sdo.index, d->sdo.sub, 0, d->sdo_extra, 1);
            return CO_MRX_NONE;
        }
        co_sdoc_on_frame(&d->sdo, f, now_us, q);
        return CO_MRX_NONE;
    case CO_KIND_TPDO:
        if (p == 0) return on_positions(m, d, f, now_us);
        if (p == 1) return on_status(m, d, f, now_us);
        return CO_MRX_FOREIGN;
    default:
        return CO_MRX_FOREIGN;
    }
}

/* ------------------------------------------------------------------ process data */
void co_master_sync_frame(co_frame *out) { co_sync_encode(0, out); }

void co_master_sync_sent(co_master *m, int echo_lost)
{
    m->sync_sent++;
    if (!m->cfg.own_echo) m->sync_echoed = m->sync_sent;
    else if (echo_lost) m->echo_missing++;
}

void co_master_targets(co_master *m, unsigned k, const int32_t pos[CO_MASTER_AXES], const int32_t vel[CO_MASTER_AXES],
                       co_txq *q)
{
    if (k >= m->cfg.n_nodes) return;
    const co_master_node *d = &m->node[k];
    if (d->phase != CO_MN_OPERATIONAL || (d->faults & CO_MF_NMT)) return;
    co_frame f;
    for (unsigned i = 0; i < 8u; ++i) f.data[i] = 0;
    f.id = CO_ID_RPDO(0, d->id);
    f.dlc = (uint8_t)(4u * m->cfg.axes);
    for (unsigned a = 0; a < m->cfg.axes; ++a) co_put_u32(&f.data[4u * a], (uint32_t)pos[a]);
    co_txq_push(q, &f);
    if (!m->cfg.velocity_offset) return;
    f.id = CO_ID_RPDO(2, d->id);
    for (unsigned a = 0; a < m->cfg.axes; ++a) co_put_u32(&f.data[4u * a], (uint32_t)vel[a]);
    co_txq_push(q, &f);
}

void co_master_want(co_master *m, unsigned k, unsigned a, co402_want want)
{
    if (k < m->cfg.n_nodes && a < m->cfg.axes) m->node[k].want[a] = (uint8_t)want;
}

void co_master_fault_reset(co_master *m, unsigned k, uint64_t now_us, co_txq *q)
{
    if (k >= m->cfg.n_nodes) return;
    co_master_node *d = &m->node[k];
    d->resets++;
    if (d->phase == CO_MN_FAILED || (d->faults & (CO_MF_NMT | CO_MF_CONFIG | CO_MF_BOOT))) {
        if (!d->boot_seen && d->phase != CO_MN_OPERATIONAL) {
            begin_boot(d, now_us, q);
        } else {
            send_nmt(q, CO_NMT_CS_PREOP, d->id);   /* SDO needs PRE-OPERATIONAL (not STOPPED) */
            begin_config(m, d, now_us, 0);
        }
    }
    int any_fault = 0;
    for (unsigned a = 0; a < m->cfg.axes; ++a) {
        if (in_fault(d->state[a]) || (d->faults & CO_MF_NMT)) d->reset_req[a] = 1;
        any_fault |= in_fault(d->state[a]);
    }
    if (!any_fault) d->faults &= ~CO_MF_EMCY;      /* a warning: acknowledged */
}

void co_master_nmt(co_master *m, unsigned k, uint8_t cs, co_txq *q)
{
    if (k < m->cfg.n_nodes) send_nmt(q, cs, m->node[k].id);
}

void co_master_shutdown(co_master *m, co_txq *q)
{
    for (unsigned k = 0; k < m->cfg.n_nodes; ++k) {
        co_master_node *d = &m->node[k];
        if (d->phase != CO_MN_OPERATIONAL) continue;
        co_frame f;
        for (unsigned i = 0; i < 8u; ++i) f.data[i] = 0;
        f.id = CO_ID_RPDO(1, d->id);
        f.dlc = (uint8_t)(2u * m->cfg.axes);
        co_txq_push(q, &f);
        for (unsigned a = 0; a < m->cfg.axes; ++a) {
            d->controlword[a] = CO402_CW_DISABLE_VOLTAGE;
            d->want[a] = CO402_WANT_DISABLED;
        }
        send_nmt(q, CO_NMT_CS_PREOP, d->id);
    }
}

uint32_t co_master_take_events(co_master *m, unsigned k)
{
    if (k >= m->cfg.n_nodes) return 0;
    uint32_t e = m->node[k].events;
    m->node[k].events = 0;
    return e;
}

int co_master_enabled(const co_master *m, unsigned k)
{
    if (k >= m->cfg.n_nodes) return 0;
    const co_master_node *d = &m->node[k];
    if (d->phase != CO_MN_OPERATIONAL || (d->faults & CO_MF_NMT)) return 0;
    for (unsigned a = 0; a < m->cfg.axes; ++a)
        if (d->state[a] != CO402_OPERATION_ENABLED) return 0;
    return 1;
}
