/*
 * fuzz_canopen -- libFuzzer target for the CANopen decoders and state machines
 * (executor/canopen): the input is a sequence of Linux struct can_frame
 * records as a bus delivers them (frame_conv.h), fed to every decoder, to an
 * SDO server over a small dictionary, to an SDO client in the middle of a
 * transfer, to a device (co_device), to the master (co_master: each frame as
 * received and re-addressed to one of its nodes, as its own echo or another
 * node's, with time jumps, SYNCs, targets, wanted states, fault resets and a
 * shutdown between), to the PDO codec with a map taken from the input, and the
 * same bytes to the EDS reader. Properties: no crash or UB (ASan+UBSan);
 * decoded fields in range; encode(decode(x)) reproduces valid NMT, heartbeat,
 * EMCY and SDO frames; every frame the state machines queue is a well-formed
 * frame of their own identifiers (8-byte SDO on 0x580+n / 0x600+n, heartbeat,
 * EMCY, TPDO; the master: NMT to its nodes, SYNC, SDO requests and RPDOs of its
 * nodes, its own heartbeat, nothing else).
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "../../executor/can/frame_conv.h"
#include "../../executor/canopen/co_402.h"
#include "../../executor/canopen/co_device.h"
#include "../../executor/canopen/co_eds.h"
#include "../../executor/canopen/co_frame.h"
#include "../../executor/canopen/co_master.h"
#include "../../executor/canopen/co_names.h"
#include "../../executor/canopen/co_pdo.h"
#include "../../executor/canopen/co_sdo.h"

#define CHECK(c) do { if (!(c)) abort(); } while (0)

static void check_queue(co_txq *q, uint8_t node)
{
    co_frame f;
    while (co_txq_pop(q, &f)) {
        uint8_t n = 0;
        co_kind k = co_classify(f.id, &n, 0);
        CHECK(f.dlc <= 8);
        if (k == CO_KIND_SDO_TX || k == CO_KIND_SDO_RX) CHECK(f.dlc == 8 && n == node);
        else if (k == CO_KIND_HB) CHECK(f.dlc == 1 && n == node);
        else if (k == CO_KIND_EMCY) CHECK(f.dlc == 8 && n == node);
        else CHECK(k == CO_KIND_TPDO);
    }
}

/* Every frame the master queues is one of its own kinds, well formed, for one of its nodes. */
static void check_master_queue(co_txq *q, const co_master *m)
{
    co_frame f;
    while (co_txq_pop(q, &f)) {
        uint8_t n = 0, p = 0;
        co_kind k = co_classify(f.id, &n, &p);
        int ours = 0;
        for (unsigned i = 0; i < m->cfg.n_nodes; ++i) ours |= m->node[i].id == n;
        switch (k) {
        case CO_KIND_NMT: {
            uint8_t cs, node;
            CHECK(co_nmt_decode(&f, &cs, &node) == CO_OK);
            int to_ours = 0;
            for (unsigned i = 0; i < m->cfg.n_nodes; ++i) to_ours |= m->node[i].id == node;
            CHECK(to_ours);
            break;
        }
        case CO_KIND_SYNC: CHECK(f.dlc == 0); break;
        case CO_KIND_SDO_RX: {
            co_sdo_msg msg;
            CHECK(ours && co_sdo_decode(&f, 1, &msg) == CO_OK);
            break;
        }
        case CO_KIND_RPDO:
            CHECK(ours && p <= 2 && f.dlc == (p == 1 ? 2u : 4u) * m->cfg.axes);
            break;
        case CO_KIND_HB: {
            uint8_t node, st;
            CHECK(co_hb_decode(&f, &node, &st) == CO_OK && node == m->cfg.master_id);
            break;
        }
        default: CHECK(0);
        }
    }
}

static void init_od(co_od *od, co_od_entry *e, uint16_t cap)
{
    static const struct { uint16_t i; uint8_t s, t, a, m; uint32_t v; } defs[] = {
        {0x1000, 0, CO_T_U32, CO_ACC_R, 0, 0x00020192}, {0x1001, 0, CO_T_U8, CO_ACC_R, 1, 0},
        {0x1008, 0, CO_T_VSTR, CO_ACC_R | CO_ACC_CONST, 0, 0}, {0x1015, 0, CO_T_U16, CO_ACC_RW, 0, 0},
        {0x1016, 1, CO_T_U32, CO_ACC_RW, 0, 0x7F0064}, {0x1017, 0, CO_T_U16, CO_ACC_RW, 0, 10},
        {0x1400, 1, CO_T_U32, CO_ACC_RW, 0, 0x205}, {0x1400, 2, CO_T_U8, CO_ACC_RW, 0, 1},
        {0x1400, 5, CO_T_U16, CO_ACC_RW, 0, 5},
        {0x1600, 0, CO_T_U8, CO_ACC_RW, 0, 2}, {0x1600, 1, CO_T_U32, CO_ACC_RW, 0, 0x607A0020},
        {0x1600, 2, CO_T_U32, CO_ACC_RW, 0, 0x60400010},
        {0x1800, 1, CO_T_U32, CO_ACC_RW, 0, 0x185}, {0x1800, 2, CO_T_U8, CO_ACC_RW, 0, 255},
        {0x1800, 3, CO_T_U16, CO_ACC_RW, 0, 0}, {0x1800, 5, CO_T_U16, CO_ACC_RW, 0, 1},
        {0x1A00, 0, CO_T_U8, CO_ACC_RW, 0, 2}, {0x1A00, 1, CO_T_U32, CO_ACC_RW, 0, 0x60640020},
        {0x1A00, 2, CO_T_U32, CO_ACC_RW, 0, 0x60410010},
        {0x6040, 0, CO_T_U16, CO_ACC_RW, 1, 0}, {0x6041, 0, CO_T_U16, CO_ACC_R, 1, 0},
        {0x6060, 0, CO_T_I8, CO_ACC_RW, 1, 0}, {0x6064, 0, CO_T_I32, CO_ACC_R, 1, 0},
        {0x607A, 0, CO_T_I32, CO_ACC_RW, 1, 0},
    };
    co_od_init(od, e, cap);
    for (unsigned i = 0; i < sizeof defs / sizeof defs[0] && i < cap; ++i) {
        co_od_entry *x = &e[od->n++];
        memset(x, 0, sizeof *x);
        x->index = defs[i].i; x->sub = defs[i].s; x->type = defs[i].t; x->access = defs[i].a;
        x->pdo_map = defs[i].m; x->value = x->dflt = defs[i].v;
        if (x->type == CO_T_VSTR) { memcpy(x->str, "fuzzed drive name", 17); x->str_len = 17; }
        if (x->index == 0x6060) { x->has_low = x->has_high = 1; x->low = -1; x->high = 10; }
    }
    co_od_sort(od);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static co_od_entry e1[32], e2[32], e3[64];
    co_od od3;
    char err[96];
    co_od_init(&od3, e3, 64);
    /* the same bytes as an EDS text: accepted or refused with a message, never more entries than room */
    if (co_eds_parse((const char *)data, size, 5, &od3, err, sizeof err) == 0) {
        CHECK(od3.n <= 64);
        for (uint16_t i = 1; i < od3.n; ++i)
            CHECK(od3.e[i - 1].index < od3.e[i].index ||
                  (od3.e[i - 1].index == od3.e[i].index && od3.e[i - 1].sub < od3.e[i].sub));
    } else {
        CHECK(err[0] != 0);
    }
    co_od od1, od2;
    init_od(&od1, e1, 32);
    init_od(&od2, e2, 32);
    co_txq q;
    co_txq_init(&q);
    co_sdo_server srv;
    co_sdos_init(&srv, 5, &od1, 0, 0, 1000);
    co_sdo_client cli;
    co_sdoc_init(&cli, 5, 1000);
    uint8_t payload[20] = {0};
    if (size & 1) co_sdoc_upload(&cli, 0x1008, 0, 0, &q);
    else co_sdoc_download(&cli, 0x1008, 0, payload, (uint8_t)(1 + size % 20), 0, &q);
    co_device dev;
    co_device_init(&dev, 5, &od2, 0, 0);
    co_pdo_map map;
    uint32_t ents[8];
    for (unsigned i = 0; i < 8; ++i) ents[i] = size > 4 * i + 4 ? (uint32_t)data[4 * i] << 24 | (uint32_t)data[4 * i + 1] << 16 | (uint32_t)data[4 * i + 2] << 8 | data[4 * i + 3] : 0;
    int map_ok = co_pdo_map_set(&map, ents, (uint8_t)(size % 9)) == CO_OK;
    check_queue(&q, 5);
    uint64_t t = 0;
    co402_device fsa;
    co402_device_init(&fsa);
    static co_master mst;
    co_master_config mc;
    co_master_config_default(&mc);
    mc.velocity_offset = (uint8_t)((size >> 1) & 1u);
    mc.axes = (uint8_t)(1u + ((size >> 2) & 1u));
    CHECK(co_master_init(&mst, &mc) == 0);
    co_master_start(&mst, 0, &q);
    check_master_queue(&q, &mst);
    unsigned nframe = 0;
    for (size_t off = 0; off + sizeof(struct can_frame) <= size; off += sizeof(struct can_frame)) {
        struct can_frame cf;
        memcpy(&cf, data + off, sizeof cf);
        co_frame f;
        t += 250;
        if (co_from_can(&cf, &f)) continue;
        co_frame g;
        uint8_t a, b;
        if (co_nmt_decode(&f, &a, &b) == CO_OK) { co_nmt_encode(a, b, &g); CHECK(!memcmp(g.data, f.data, 2)); }
        if (co_sync_decode(&f, &a) == CO_OK) CHECK(a <= 240);
        if (co_hb_decode(&f, &a, &b) == CO_OK) {
            co_hb_encode(a, b, &g);
            CHECK(g.id == f.id && g.data[0] == f.data[0]);
            (void)co_nmt_state_name(b);
        }
        co_emcy em;
        if (co_emcy_decode(&f, &a, &em) == CO_OK) {
            char buf[80];
            co_emcy_encode(a, &em, &g);
            CHECK(g.id == f.id && !memcmp(g.data, f.data, 8));
            CHECK(co_emcy_name(em.code) && co_errreg_names(em.reg, buf, sizeof buf) == buf);
        }
        co_sdo_msg m;
        for (int dir = 0; dir < 2; ++dir) {
            if (co_sdo_decode(&f, dir, &m) != CO_OK) continue;
            CHECK(m.len <= 7);
            if (m.cmd == CO_SDO_BLOCK) continue;
            CHECK(co_sdo_encode(f.id, &m, &g) == CO_OK);
            co_sdo_msg m2;
            CHECK(co_sdo_decode(&g, dir, &m2) == CO_OK && m2.cmd == m.cmd && m2.index == m.index && m2.len == m.len);
            if (m.cmd == CO_SDO_ABORT) (void)co_abort_name(m.size);
        }
        if (map_ok) {
            uint32_t vals[8];
            if (co_pdo_decode(&map, &f, vals) == CO_OK) {
                co_pdo_encode(&map, vals, f.id, &g);
                CHECK(g.dlc == co_pdo_map_bytes(&map) && !memcmp(g.data, f.data, g.dlc));
            } else {
                CHECK(f.dlc < co_pdo_map_bytes(&map));
            }
        }
        /* the state machines: the frame re-addressed to them */
        co_frame r = f;
        r.id = CO_ID_SDO_RX(5);
        co_sdos_on_frame(&srv, &r, t, &q, 0, 0);
        co_sdos_poll(&srv, t, &q);
        r.id = CO_ID_SDO_TX(5);
        co_sdoc_on_frame(&cli, &r, t, &q);
        co_sdoc_poll(&cli, t, &q);
        check_queue(&q, 5);
        (void)co_device_on_frame(&dev, &f, t, &q);
        (void)co_device_poll(&dev, t, &q);
        co_device_sync_tpdos(&dev, t, &q);
        check_queue(&q, 5);
        /* the master: the frame as it came and re-addressed to one of its nodes */
        for (int pass = 0; pass < 2; ++pass) {
            co_frame r2 = f;
            if (pass) r2.id = (f.id & 0x780u) | mst.node[f.data[0] % mst.cfg.n_nodes].id;
            unsigned k = 99;
            (void)co_master_on_frame(&mst, &r2, (f.data[1] & 0x81u) == 0x81u, t, &q, &k);
            CHECK(k < mst.cfg.n_nodes);
            check_master_queue(&q, &mst);
        }
        t += 1000u * (f.data[2] & 0x3Fu);   /* time also jumps: deadlines and timeouts expire */
        co_master_poll(&mst, t, &q);
        check_master_queue(&q, &mst);
        if ((++nframe & 3u) == 0) {
            co_frame sy;
            co_master_sync_frame(&sy);
            CHECK(sy.id == CO_ID_SYNC && sy.dlc == 0);
            co_master_sync_sent(&mst, f.data[3] & 1);
            for (unsigned k = 0; k < mst.cfg.n_nodes; ++k) {
                int32_t pv[2] = {(int32_t)co_get_u32(f.data), (int32_t)co_get_u32(&f.data[4])};
                co_master_want(&mst, k, f.data[3] & 1u, (co402_want)(f.data[4] % 3u));
                co_master_targets(&mst, k, pv, pv, &q);
            }
            if ((f.data[5] & 0x0Fu) == 0) co_master_fault_reset(&mst, f.data[6] % mst.cfg.n_nodes, t, &q);
            if ((f.data[5] & 0xF0u) == 0) co_master_shutdown(&mst, &q);
            check_master_queue(&q, &mst);
            for (unsigned k = 0; k < mst.cfg.n_nodes; ++k) {
                (void)co_master_take_events(&mst, k);
                (void)co_master_enabled(&mst, k);
                const co_master_node *d = &mst.node[k];
                CHECK(d->phase <= CO_MN_FAILED && d->fail <= CO_MFAIL_DUPLICATE);
            }
            unsigned fk = 99;
            int st = co_master_started(&mst, &fk);
            CHECK(st >= -1 && st <= 1 && (st != -1 || fk < mst.cfg.n_nodes));
        }
        uint16_t cw = (uint16_t)(f.data[0] | f.data[1] << 8);
        co402_state s = co402_device_step(&fsa, cw, f.data[2] & 1, f.data[3] & 7, f.data[4] & 1);
        CHECK((unsigned)s <= CO402_FAULT);
        CHECK(co402_state_of(co402_state_bits(s)) == s);
        uint16_t mc = co402_master_cw(co402_state_of(cw), (co402_want)(f.data[5] % 3), f.data[6] & 1, cw);
        CHECK((mc & ~0x8Fu) == 0);
    }
    return 0;
}
