/*
 * co_device.c -- CANopen device communication (see co_device.h; CiA 301 7.2,
 * 7.3.2 NMT slave state machine).
 */
#include "co_device.h"

#define RPDO_COMM(k) ((uint16_t)(0x1400u + (k)))
#define RPDO_MAP(k)  ((uint16_t)(0x1600u + (k)))
#define TPDO_COMM(k) ((uint16_t)(0x1800u + (k)))
#define TPDO_MAP(k)  ((uint16_t)(0x1A00u + (k)))

static uint32_t get_u(const co_od *od, uint16_t index, uint8_t sub, uint32_t dflt)
{
    const co_od_entry *e = co_od_find(od, index, sub);
    return e ? e->value : dflt;
}

static int pdo_valid(const co_od *od, uint16_t comm)
{
    const co_od_entry *e = co_od_find(od, comm, 1);
    return e && !(e->value & CO_PDO_COBID_INVALID);
}

static void rebuild_maps(co_device *d)
{
    for (unsigned k = 0; k < CO_DEV_PDOS; ++k) {
        if (co_pdo_map_from_od(d->od, RPDO_MAP(k), &d->rmap[k]) != CO_OK) d->rmap[k].n = 0;
        if (co_pdo_map_from_od(d->od, TPDO_MAP(k), &d->tmap[k]) != CO_OK) d->tmap[k].n = 0;
        d->rpdo_pending[k] = 0;
        d->tpdo_sent[k] = 0;
        d->rpdo_seen[k] = 0;
        d->rpdo_late[k] = 0;
    }
}

/* CiA 301 7.5.2.35-38: PDO parameters change only in the order disable,
 * re-map, enable; mapped objects must exist and be mappable. */
static uint32_t check_write(void *ctx, uint16_t index, uint8_t sub, const uint8_t *data, uint8_t len)
{
    co_device *d = (co_device *)ctx;
    if (d->app_check) {
        uint32_t c = d->app_check(d->app_ctx, index, sub, data, len);
        if (c) return c;
    }
    uint32_t v = 0;
    for (uint8_t i = 0; i < len && i < 4u; ++i) v |= (uint32_t)data[i] << (8u * i);
    int rx = index >= 0x1400u && index < 0x1800u;
    uint16_t comm = (uint16_t)(index & 0xF9FFu);   /* 0x16xx -> 0x14xx, 0x1Axx -> 0x18xx */
    if ((index >= 0x1400u && index < 0x1404u) || (index >= 0x1800u && index < 0x1804u)) {
        if (sub == 1 && len == 4) {
            const co_od_entry *e = co_od_find(d->od, index, 1);
            if (e && !(e->value & CO_PDO_COBID_INVALID) && !(v & CO_PDO_COBID_INVALID) &&
                (e->value & 0x7FFu) != (v & 0x7FFu))
                return CO_ABORT_PARAM_INCOMPAT;   /* a valid PDO's identifier is changed only while invalid */
            if (v & 0x20000000u) return CO_ABORT_VALUE_RANGE;   /* 29-bit identifiers: not supported */
        }
        return 0;
    }
    if ((index >= 0x1600u && index < 0x1604u) || (index >= 0x1A00u && index < 0x1A04u)) {
        if (pdo_valid(d->od, comm)) return CO_ABORT_STATE;
        if (sub == 0) {
            if (v > CO_PDO_MAX_OBJECTS) return CO_ABORT_VALUE_HIGH;
            unsigned bits = 0;
            for (uint8_t s = 1; s <= v; ++s) {
                uint32_t ent = get_u(d->od, index, s, 0);
                uint32_t c = co_pdo_check_entry(d->od, ent, rx);
                if (c) return c;
                bits += ent & 0xFFu;
            }
            if (bits > 64u) return CO_ABORT_PDO_LENGTH;
            return 0;
        }
        if (get_u(d->od, index, 0, 0) != 0) return CO_ABORT_STATE;   /* sub 0 must be 0 while re-mapping */
        return co_pdo_check_entry(d->od, v, rx);
    }
    return 0;
}

void co_device_init(co_device *d, uint8_t node, co_od *od, co_sdo_check_fn app_check, void *app_ctx)
{
    uint8_t *p = (uint8_t *)d;
    for (unsigned i = 0; i < sizeof *d; ++i) p[i] = 0;
    d->node = node;
    d->od = od;
    d->nmt = CO_NMT_INITIALISING;
    d->app_check = app_check;
    d->app_ctx = app_ctx;
    co_sdos_init(&d->sdo, node, od, check_write, d, 1000000u);
    rebuild_maps(d);
}

static void set_nmt(co_device *d, uint8_t s, unsigned *ev)
{
    if (d->nmt == s) return;
    d->nmt = s;
    *ev |= CO_DEV_EV_NMT;
    for (unsigned k = 0; k < CO_DEV_PDOS; ++k) {
        d->tpdo_sent[k] = 0;   /* event PDOs go out once on entering OPERATIONAL */
        d->rpdo_pending[k] = 0;
        d->rpdo_seen[k] = 0;
        d->rpdo_late[k] = 0;
    }
}

static void boot(co_device *d, uint64_t now_us, co_txq *q, unsigned *ev)
{
    co_frame f;
    co_hb_encode(d->node, CO_NMT_BOOTUP, &f);
    co_txq_push(q, &f);
    d->hbs++;
    set_nmt(d, CO_NMT_PREOP, ev);
    uint32_t hb_ms = get_u(d->od, 0x1017, 0, 0);
    d->hb_next_us = now_us + (uint64_t)hb_ms * 1000u;
    d->master_hb_seen = 0;
    d->master_hb_lost = 0;
    d->emcy_pending = 0;
    rebuild_maps(d);
}

static void apply_rpdo(co_device *d, unsigned k)
{
    const co_pdo_map *m = &d->rmap[k];
    for (uint8_t i = 0; i < m->n; ++i) co_od_set(d->od, m->obj[i].index, m->obj[i].sub, (int64_t)d->rpdo_vals[k][i]);
}

static unsigned on_rpdo(co_device *d, unsigned k, const co_frame *f, uint64_t now_us)
{
    if (d->nmt != CO_NMT_OPERATIONAL || !pdo_valid(d->od, RPDO_COMM(k))) return 0;
    if ((get_u(d->od, RPDO_COMM(k), 1, 0) & 0x7FFu) != f->id) return 0;
    if (d->rmap[k].n == 0) return 0;
    uint32_t vals[CO_PDO_MAX_OBJECTS];
    if (co_pdo_decode(&d->rmap[k], f, vals) != CO_OK) { d->rpdo_bad++; return CO_DEV_EV_PDO_LENGTH; }
    d->rpdos++;
    for (unsigned i = 0; i < CO_PDO_MAX_OBJECTS; ++i) d->rpdo_vals[k][i] = vals[i];
    d->rpdo_last_us[k] = now_us;
    d->rpdo_seen[k] = 1;
    d->rpdo_late[k] = 0;
    uint32_t type = get_u(d->od, RPDO_COMM(k), 2, 255);
    if (type <= 240u) { d->rpdo_pending[k] = 1; return 0; }
    apply_rpdo(d, k);
    return CO_DEV_EV_WRITE;
}

static unsigned on_nmt(co_device *d, const co_frame *f, uint64_t now_us, co_txq *q)
{
    uint8_t cs, node;
    unsigned ev = 0;
    if (co_nmt_decode(f, &cs, &node) != CO_OK) return 0;
    if (node != 0 && node != d->node) return 0;
    d->nmt_cmds++;
    if (d->nmt == CO_NMT_INITIALISING) return 0;
    switch (cs) {
    case CO_NMT_CS_START: set_nmt(d, CO_NMT_OPERATIONAL, &ev); break;
    case CO_NMT_CS_STOP: set_nmt(d, CO_NMT_STOPPED, &ev); break;
    case CO_NMT_CS_PREOP: set_nmt(d, CO_NMT_PREOP, &ev); break;
    case CO_NMT_CS_RESET_NODE:
        co_od_reset_range(d->od, 0x0000u, 0xFFFFu);
        d->resets++;
        ev |= CO_DEV_EV_RESET_APP;
        d->nmt = CO_NMT_INITIALISING;
        boot(d, now_us, q, &ev);
        break;
    case CO_NMT_CS_RESET_COMM:
        co_od_reset_range(d->od, 0x1000u, 0x1FFFu);
        d->resets++;
        d->nmt = CO_NMT_INITIALISING;
        boot(d, now_us, q, &ev);
        break;
    default: break;
    }
    return ev;
}

unsigned co_device_on_frame(co_device *d, const co_frame *f, uint64_t now_us, co_txq *q)
{
    uint8_t node = 0, pdo = 0;
    unsigned ev = 0;
    switch (co_classify(f->id, &node, &pdo)) {
    case CO_KIND_NMT:
        return on_nmt(d, f, now_us, q);
    case CO_KIND_SYNC: {
        uint8_t counter;
        if (co_sync_decode(f, &counter) != CO_OK || d->nmt != CO_NMT_OPERATIONAL) return 0;
        d->syncs++;
        for (unsigned k = 0; k < CO_DEV_PDOS; ++k)
            if (d->rpdo_pending[k]) { apply_rpdo(d, k); d->rpdo_pending[k] = 0; }
        return CO_DEV_EV_SYNC;
    }
    case CO_KIND_RPDO:
    case CO_KIND_TPDO:
    case CO_KIND_EMCY:
        /* an RPDO's COB-ID may be configured anywhere: match by identifier */
        for (unsigned k = 0; k < CO_DEV_PDOS; ++k)
            if ((get_u(d->od, RPDO_COMM(k), 1, CO_PDO_COBID_INVALID) & 0x7FFu) == f->id) ev |= on_rpdo(d, k, f, now_us);
        return ev;
    case CO_KIND_SDO_RX: {
        if (node != d->node || d->nmt == CO_NMT_STOPPED || d->nmt == CO_NMT_INITIALISING) return 0;
        uint16_t idx = 0;
        uint8_t sub = 0;
        if (co_sdos_on_frame(&d->sdo, f, now_us, q, &idx, &sub)) {
            ev |= CO_DEV_EV_WRITE;
            if (idx >= 0x1400u && idx < 0x1C00u) rebuild_maps(d);
            if (idx == 0x1017u) d->hb_next_us = now_us;
        }
        return ev;
    }
    case CO_KIND_HB: {
        uint8_t n, st;
        uint32_t c = get_u(d->od, 0x1016, 1, 0);
        if (co_hb_decode(f, &n, &st) != CO_OK || c == 0 || n != ((c >> 16) & 0x7Fu)) return 0;
        d->master_hb_us = now_us;
        d->master_hb_seen = 1;
        d->master_hb_lost = 0;
        return 0;
    }
    default:
        return 0;
    }
}

static void send_tpdo(co_device *d, unsigned k, uint64_t now_us, co_txq *q)
{
    co_frame f;
    uint32_t vals[CO_PDO_MAX_OBJECTS] = {0};
    const co_pdo_map *m = &d->tmap[k];
    for (uint8_t i = 0; i < m->n; ++i) vals[i] = (uint32_t)co_od_get(d->od, m->obj[i].index, m->obj[i].sub);
    co_pdo_encode(m, vals, get_u(d->od, TPDO_COMM(k), 1, 0) & 0x7FFu, &f);
    co_txq_push(q, &f);
    for (unsigned i = 0; i < CO_PDO_MAX_OBJECTS; ++i) d->tpdo_last[k][i] = vals[i];
    d->tpdo_sent[k] = 1;
    d->tpdo_last_us[k] = now_us;
    d->tpdos++;
}

static int tpdo_changed(const co_device *d, unsigned k)
{
    const co_pdo_map *m = &d->tmap[k];
    for (uint8_t i = 0; i < m->n; ++i)
        if ((uint32_t)co_od_get(d->od, m->obj[i].index, m->obj[i].sub) != d->tpdo_last[k][i]) return 1;
    return !d->tpdo_sent[k];
}

void co_device_sync_tpdos(co_device *d, uint64_t now_us, co_txq *q)
{
    if (d->nmt != CO_NMT_OPERATIONAL) return;
    d->sync_count++;
    for (unsigned k = 0; k < CO_DEV_PDOS; ++k) {
        if (!pdo_valid(d->od, TPDO_COMM(k)) || d->tmap[k].n == 0) continue;
        uint32_t type = get_u(d->od, TPDO_COMM(k), 2, 255);
        if (type == 0u) { if (tpdo_changed(d, k)) send_tpdo(d, k, now_us, q); }
        else if (type <= 240u && (d->sync_count % type) == 0u) send_tpdo(d, k, now_us, q);
    }
    if (d->sync_count >= 240u) d->sync_count = 0;
}

static void emit_emcy(co_device *d, const co_emcy *e, uint64_t now_us, co_txq *q)
{
    co_frame f;
    co_emcy_encode(d->node, e, &f);
    co_txq_push(q, &f);
    d->emcy_last_us = now_us;
    d->emcys++;
}

void co_device_emcy(co_device *d, uint16_t code, uint8_t reg, uint8_t axis, uint64_t now_us, co_txq *q)
{
    co_emcy e = {code, reg, {axis, 0, 0, 0, 0}};
    co_od_set(d->od, 0x1001, 0, reg);
    if (d->nmt == CO_NMT_STOPPED || d->nmt == CO_NMT_INITIALISING) return;
    uint64_t inhibit = (uint64_t)get_u(d->od, 0x1015, 0, 0) * 100u;
    if (d->emcys && now_us - d->emcy_last_us < inhibit) {
        d->emcy_next = e;          /* the newest wins; the register says what is still active */
        d->emcy_pending = 1;
        return;
    }
    emit_emcy(d, &e, now_us, q);
}

void co_device_enter_preop(co_device *d)
{
    unsigned ev = 0;
    if (d->nmt == CO_NMT_OPERATIONAL) set_nmt(d, CO_NMT_PREOP, &ev);
}

unsigned co_device_poll(co_device *d, uint64_t now_us, co_txq *q)
{
    unsigned ev = 0;
    if (d->nmt == CO_NMT_INITIALISING) boot(d, now_us, q, &ev);
    uint32_t hb_ms = get_u(d->od, 0x1017, 0, 0);
    if (hb_ms && now_us >= d->hb_next_us) {
        co_frame f;
        co_hb_encode(d->node, d->nmt, &f);
        co_txq_push(q, &f);
        d->hbs++;
        d->hb_next_us += (uint64_t)hb_ms * 1000u;
        if (d->hb_next_us <= now_us) d->hb_next_us = now_us + (uint64_t)hb_ms * 1000u;
    }
    co_sdos_poll(&d->sdo, now_us, q);
    uint32_t c = get_u(d->od, 0x1016, 1, 0);
    uint64_t hb_to = (uint64_t)(c & 0xFFFFu) * 1000u;
    if (hb_to && d->master_hb_seen && !d->master_hb_lost && now_us - d->master_hb_us > hb_to) {
        d->master_hb_lost = 1;
        ev |= CO_DEV_EV_HB_LOST;
    }
    if (d->emcy_pending && d->nmt != CO_NMT_STOPPED &&
        now_us - d->emcy_last_us >= (uint64_t)get_u(d->od, 0x1015, 0, 0) * 100u) {
        d->emcy_pending = 0;
        emit_emcy(d, &d->emcy_next, now_us, q);
    }
    if (d->nmt != CO_NMT_OPERATIONAL) return ev;
    for (unsigned k = 0; k < CO_DEV_PDOS; ++k) {
        uint32_t dl = get_u(d->od, RPDO_COMM(k), 5, 0);
        if (dl && pdo_valid(d->od, RPDO_COMM(k)) && d->rpdo_seen[k] && !d->rpdo_late[k] &&
            now_us - d->rpdo_last_us[k] > (uint64_t)dl * 1000u) {
            d->rpdo_late[k] = 1;
            ev |= CO_DEV_EV_RPDO_TIMEOUT;
        }
        if (!pdo_valid(d->od, TPDO_COMM(k)) || d->tmap[k].n == 0) continue;
        uint32_t type = get_u(d->od, TPDO_COMM(k), 2, 255);
        if (type < 254u) continue;
        uint64_t inhibit = (uint64_t)get_u(d->od, TPDO_COMM(k), 3, 0) * 100u;
        uint64_t timer = (uint64_t)get_u(d->od, TPDO_COMM(k), 5, 0) * 1000u;
        int due_inhibit = !d->tpdo_sent[k] || now_us - d->tpdo_last_us[k] >= inhibit;
        if (due_inhibit && (tpdo_changed(d, k) || (timer && now_us - d->tpdo_last_us[k] >= timer)))
            send_tpdo(d, k, now_us, q);
    }
    return ev;
}
