/*
 * co_tool -- the CANopen master's encoders and decoders (executor/canopen/
 * co_master.c, the code vsaexec sends and reads frames with) on the command
 * line, for tests/runtime/test_protocol_dbc.py, which checks them against the
 * DBC with cantools and against python-canopen's CiA 402 tables. Built with
 * ASan+UBSan. The three nodes (ids 1, 2, 3, two axes) are taken as
 * OPERATIONAL and one SYNC as sent and echoed, so every decoder is live.
 *
 * One command per input line, one answer line each:
 *   targets K P1 P2 V1 V2 VO   RPDO1 (and RPDO3 with VO = 1) of node index K:
 *                              "ID#HEX ..." (positions and speeds in counts)
 *   cw K S1 S2 WANT RESET      the sequencer's RPDO2 for axis states S1, S2
 *                              (co402_state numbers), want (co402_want), reset
 *   dec ID HEX                 a received frame: "position K P1 P2 SYNC",
 *                              "status K SW1 SW2 S1 S2", "emcy K CODE REG AXIS NAME",
 *                              "hb K STATE", "none", "stale", "duplicate",
 *                              "other_master", "bad", "foreign"
 *   sync | nmt CS K | hb       SYNC, an NMT command, our heartbeat
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../../executor/canopen/co_master.h"
#include "../../executor/canopen/co_names.h"

static void print_queue(co_txq *q)
{
    co_frame f;
    int first = 1;
    while (co_txq_pop(q, &f)) {
        printf("%s%03X#", first ? "" : " ", f.id);
        for (unsigned i = 0; i < f.dlc; ++i) printf("%02X", f.data[i]);
        first = 0;
    }
    printf("%s\n", first ? "-" : "");
}

static int hex_frame(const char *id, const char *hex, co_frame *f)
{
    f->id = (uint32_t)strtoul(id, NULL, 16);
    size_t n = strcmp(hex, "-") ? strlen(hex) : 0;
    if (n % 2 || n > 16) return -1;
    f->dlc = (uint8_t)(n / 2);
    for (unsigned i = 0; i < 8; ++i) f->data[i] = 0;
    for (unsigned i = 0; i < f->dlc; ++i) {
        char b[3] = {hex[2 * i], hex[2 * i + 1], 0};
        f->data[i] = (uint8_t)strtoul(b, NULL, 16);
    }
    return 0;
}

static void operational(co_master *m)
{
    m->started = 1;
    m->all_up = 1;
    for (unsigned k = 0; k < m->cfg.n_nodes; ++k) {
        m->node[k].phase = CO_MN_OPERATIONAL;
        m->node[k].nmt = CO_NMT_OPERATIONAL;
    }
}

int main(void)
{
    static co_master m;
    co_master_config cfg;
    co_master_config_default(&cfg);
    if (co_master_init(&m, &cfg)) return 2;
    operational(&m);
    co_txq q;
    co_txq_init(&q);
    co_frame s;
    co_master_sync_frame(&s);
    co_master_sync_sent(&m, 0);
    unsigned k0;
    (void)co_master_on_frame(&m, &s, 1, 0, &q, &k0);
    char line[256];
    uint64_t now = 1000000;
    while (fgets(line, sizeof line, stdin)) {
        char cmd[16] = "", a1[32] = "", a2[32] = "";
        if (sscanf(line, "%15s", cmd) != 1) continue;
        co_txq_init(&q);
        if (!strcmp(cmd, "targets")) {
            unsigned k, vo;
            long long p1, p2, v1, v2;
            if (sscanf(line, "%*s %u %lld %lld %lld %lld %u", &k, &p1, &p2, &v1, &v2, &vo) != 6 || k > 2) return 2;
            m.cfg.velocity_offset = (uint8_t)vo;
            int32_t p[2] = {(int32_t)p1, (int32_t)p2}, v[2] = {(int32_t)v1, (int32_t)v2};
            co_master_targets(&m, k, p, v, &q);
            print_queue(&q);
        } else if (!strcmp(cmd, "cw")) {
            unsigned k, s1, s2, want, reset;
            if (sscanf(line, "%*s %u %u %u %u %u", &k, &s1, &s2, &want, &reset) != 5 || k > 2) return 2;
            co_master_node *d = &m.node[k];
            d->state[0] = (uint8_t)s1;
            d->state[1] = (uint8_t)s2;
            d->controlword[0] = d->controlword[1] = 0;
            d->faults = 0;
            co_master_want(&m, k, 0, (co402_want)want);
            co_master_want(&m, k, 1, (co402_want)want);
            if (reset) d->reset_req[0] = d->reset_req[1] = 1;
            d->cw_sent = 0;
            now += 1000000;
            m.hb_next_us = now + 1000000;   /* only the controlword */
            d->hb_us = now;
            co_master_poll(&m, now, &q);
            co_frame f;
            int printed = 0;
            while (co_txq_pop(&q, &f))
                if (f.id == CO_ID_RPDO(1, d->id) && !printed) {
                    printf("%03X#", f.id);
                    for (unsigned i = 0; i < f.dlc; ++i) printf("%02X", f.data[i]);
                    printf("\n");
                    printed = 1;
                }
            if (!printed) printf("-\n");
            d->reset_req[0] = d->reset_req[1] = 0;
        } else if (!strcmp(cmd, "dec")) {
            co_frame f;
            if (sscanf(line, "%*s %31s %31s", a1, a2) != 2 || hex_frame(a1, a2, &f)) return 2;
            unsigned k = 0;
            for (unsigned j = 0; j < 3; ++j) m.node[j].pos_seen = 0;   /* each frame on its own */
            co_mrx r = co_master_on_frame(&m, &f, 0, now, &q, &k);
            const co_master_node *d = &m.node[k];
            switch (r) {
            case CO_MRX_POSITION: printf("position %u %d %d %u\n", k, d->pos[0], d->pos[1], d->pos_sync); break;
            case CO_MRX_STALE: printf("stale\n"); break;
            case CO_MRX_DUPLICATE: printf("duplicate\n"); break;
            case CO_MRX_OTHER_MASTER: printf("other_master\n"); break;
            case CO_MRX_BAD: printf("bad\n"); break;
            case CO_MRX_FOREIGN: printf("foreign\n"); break;
            default:
                if (co_classify(f.id, NULL, NULL) == CO_KIND_TPDO)
                    printf("status %u %u %u %u %u\n", k, d->statusword[0], d->statusword[1], d->state[0], d->state[1]);
                else if (co_classify(f.id, NULL, NULL) == CO_KIND_EMCY)
                    printf("emcy %u %u %u %u %s\n", k, d->emcy.code, d->emcy.reg, d->emcy.mfr[0], co_emcy_name(d->emcy.code));
                else if (co_classify(f.id, NULL, NULL) == CO_KIND_HB)
                    printf("hb %u %u\n", k, d->nmt);
                else
                    printf("none\n");
                break;
            }
            operational(&m);   /* a decoded heartbeat or boot-up must not change what the next line sees */
            for (unsigned j = 0; j < 3; ++j) m.node[j].faults = 0;
        } else if (!strcmp(cmd, "sync")) {
            co_master_sync_frame(&s);
            co_txq_push(&q, &s);
            print_queue(&q);
        } else if (!strcmp(cmd, "nmt")) {
            unsigned cs, k;
            if (sscanf(line, "%*s %u %u", &cs, &k) != 2 || k > 2) return 2;
            co_master_nmt(&m, k, (uint8_t)cs, &q);
            print_queue(&q);
        } else if (!strcmp(cmd, "hb")) {
            m.hb_next_us = 0;
            for (unsigned j = 0; j < 3; ++j) m.node[j].hb_us = now, m.node[j].cw_us = now;
            co_master_poll(&m, now, &q);
            co_frame f;
            while (co_txq_pop(&q, &f))
                if (f.id == CO_ID_HB(m.cfg.master_id)) printf("%03X#%02X\n", f.id, f.data[0]);
        } else {
            return 2;
        }
        fflush(stdout);
    }
    return 0;
}
