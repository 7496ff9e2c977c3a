/*
 * co_frame.c -- CANopen frame codecs (see co_frame.h; CiA 301 v4.2 7.2).
 */
#include "co_frame.h"

static void frame_init(co_frame *f, uint32_t id, uint8_t dlc)
{
    f->id = id;
    f->dlc = dlc;
    for (unsigned i = 0; i < 8u; ++i) f->data[i] = 0;
}

co_kind co_classify(uint32_t id, uint8_t *node, uint8_t *pdo)
{
    co_kind k = CO_KIND_UNKNOWN;
    uint8_t n = (uint8_t)(id & 0x7Fu), p = 0;
    uint32_t fn = id & 0x780u;   /* function code: the top 4 bits of the 11 */
    if (id > 0x7FFu) {
        n = 0;
    } else if (id == CO_ID_NMT) {
        k = CO_KIND_NMT;
    } else if (id == CO_ID_SYNC) {
        k = CO_KIND_SYNC;
    } else if (n != 0) {
        switch (fn) {
        case 0x080u: k = CO_KIND_EMCY; break;
        case 0x180u: case 0x280u: case 0x380u: case 0x480u:
            k = CO_KIND_TPDO; p = (uint8_t)((fn - 0x180u) >> 8); break;
        case 0x200u: case 0x300u: case 0x400u: case 0x500u:
            k = CO_KIND_RPDO; p = (uint8_t)((fn - 0x200u) >> 8); break;
        case 0x580u: k = CO_KIND_SDO_TX; break;
        case 0x600u: k = CO_KIND_SDO_RX; break;
        case 0x700u: k = CO_KIND_HB; break;
        default: break;
        }
    }
    if (k == CO_KIND_UNKNOWN || k == CO_KIND_NMT || k == CO_KIND_SYNC) n = 0;
    if (node) *node = n;
    if (pdo) *pdo = p;
    return k;
}

void co_nmt_encode(uint8_t cs, uint8_t node, co_frame *out)
{
    frame_init(out, CO_ID_NMT, 2);
    out->data[0] = cs;
    out->data[1] = node;
}

int co_nmt_decode(const co_frame *in, uint8_t *cs, uint8_t *node)
{
    if (in->id != CO_ID_NMT) return CO_E_ID;
    if (in->dlc != 2u) return CO_E_DLC;
    *cs = in->data[0];
    *node = in->data[1];
    switch (*cs) {
    case CO_NMT_CS_START: case CO_NMT_CS_STOP: case CO_NMT_CS_PREOP:
    case CO_NMT_CS_RESET_NODE: case CO_NMT_CS_RESET_COMM:
        return *node > 127u ? CO_E_VALUE : CO_OK;
    default:
        return CO_E_VALUE;
    }
}

void co_sync_encode(uint8_t counter, co_frame *out)
{
    frame_init(out, CO_ID_SYNC, counter ? 1u : 0u);
    out->data[0] = counter;
}

int co_sync_decode(const co_frame *in, uint8_t *counter)
{
    if (in->id != CO_ID_SYNC) return CO_E_ID;
    if (in->dlc > 1u) return CO_E_DLC;
    *counter = in->dlc ? in->data[0] : 0u;
    if (in->dlc && (*counter == 0u || *counter > 240u)) return CO_E_VALUE;
    return CO_OK;
}

void co_hb_encode(uint8_t node, uint8_t state, co_frame *out)
{
    frame_init(out, CO_ID_HB(node & 0x7Fu), 1);
    out->data[0] = state;
}

int co_hb_decode(const co_frame *in, uint8_t *node, uint8_t *state)
{
    uint8_t n = 0;
    if (co_classify(in->id, &n, 0) != CO_KIND_HB) return CO_E_ID;
    if (in->dlc != 1u) return CO_E_DLC;
    *node = n;
    *state = in->data[0];
    switch (*state) {
    case CO_NMT_BOOTUP: case CO_NMT_STOPPED: case CO_NMT_OPERATIONAL: case CO_NMT_PREOP: return CO_OK;
    default: return CO_E_VALUE;
    }
}

void co_emcy_encode(uint8_t node, const co_emcy *in, co_frame *out)
{
    frame_init(out, CO_ID_EMCY(node & 0x7Fu), 8);
    co_put_u16(out->data, in->code);
    out->data[2] = in->reg;
    for (unsigned i = 0; i < 5u; ++i) out->data[3 + i] = in->mfr[i];
}

int co_emcy_decode(const co_frame *in, uint8_t *node, co_emcy *out)
{
    uint8_t n = 0;
    if (co_classify(in->id, &n, 0) != CO_KIND_EMCY) return CO_E_ID;
    if (in->dlc != 8u) return CO_E_DLC;
    *node = n;
    out->code = co_get_u16(in->data);
    out->reg = in->data[2];
    for (unsigned i = 0; i < 5u; ++i) out->mfr[i] = in->data[3 + i];
    return CO_OK;
}

/* Command specifiers, bits 7..5 of byte 0 (CiA 301 7.2.4.3). */
enum { CCS_DN_SEG = 0, CCS_DN_INIT = 1, CCS_UP_INIT = 2, CCS_UP_SEG = 3, CS_ABORT = 4, CS_BLOCK_A = 5, CS_BLOCK_B = 6 };
enum { SCS_UP_SEG = 0, SCS_DN_SEG = 1, SCS_UP_INIT = 2, SCS_DN_INIT = 3 };

int co_sdo_decode(const co_frame *in, int from_client, co_sdo_msg *out)
{
    const uint8_t *d = in->data;
    for (unsigned i = 0; i < sizeof *out; ++i) ((uint8_t *)out)[i] = 0;
    out->cmd = CO_SDO_INVALID;
    if (in->dlc != 8u) return CO_E_DLC;
    uint8_t b0 = d[0], cs = (uint8_t)(b0 >> 5);
    if (cs == CS_ABORT) {
        out->cmd = CO_SDO_ABORT;
        out->index = co_get_u16(d + 1);
        out->sub = d[3];
        out->size = co_get_u32(d + 4);
        return CO_OK;
    }
    if (cs == CS_BLOCK_A || cs == CS_BLOCK_B) { out->cmd = CO_SDO_BLOCK; return CO_OK; }
    if (cs == 7u) return CO_E_VALUE;
    /* initiate frames (download request, upload response) share one layout */
    int init_with_data = from_client ? cs == CCS_DN_INIT : cs == SCS_UP_INIT;
    int init_bare = from_client ? cs == CCS_UP_INIT : cs == SCS_DN_INIT;
    int segment = from_client ? (cs == CCS_DN_SEG) : (cs == SCS_UP_SEG);
    int seg_ack = from_client ? (cs == CCS_UP_SEG) : (cs == SCS_DN_SEG);
    if (init_with_data) {
        out->cmd = from_client ? CO_SDO_REQ_DOWNLOAD_INIT : CO_SDO_RSP_UPLOAD_INIT;
        out->index = co_get_u16(d + 1);
        out->sub = d[3];
        out->expedited = (uint8_t)((b0 >> 1) & 1u);
        out->size_ind = (uint8_t)(b0 & 1u);
        if (out->expedited) {
            out->len = out->size_ind ? (uint8_t)(4u - ((b0 >> 2) & 3u)) : 4u;
            for (unsigned i = 0; i < 4u; ++i) out->data[i] = d[4 + i];
        } else {
            out->size = out->size_ind ? co_get_u32(d + 4) : 0u;
        }
        return CO_OK;
    }
    if (init_bare) {
        out->cmd = from_client ? CO_SDO_REQ_UPLOAD_INIT : CO_SDO_RSP_DOWNLOAD_INIT;
        out->index = co_get_u16(d + 1);
        out->sub = d[3];
        return CO_OK;
    }
    if (segment) {
        out->cmd = from_client ? CO_SDO_REQ_DOWNLOAD_SEG : CO_SDO_RSP_UPLOAD_SEG;
        out->toggle = (uint8_t)((b0 >> 4) & 1u);
        out->last = (uint8_t)(b0 & 1u);
        out->len = (uint8_t)(7u - ((b0 >> 1) & 7u));
        for (unsigned i = 0; i < 7u; ++i) out->data[i] = d[1 + i];
        return CO_OK;
    }
    if (seg_ack) {
        out->cmd = from_client ? CO_SDO_REQ_UPLOAD_SEG : CO_SDO_RSP_DOWNLOAD_SEG;
        out->toggle = (uint8_t)((b0 >> 4) & 1u);
        return CO_OK;
    }
    return CO_E_VALUE;   /* a client's specifier in a response or the reverse */
}

int co_sdo_encode(uint32_t id, const co_sdo_msg *m, co_frame *out)
{
    frame_init(out, id, 8);
    uint8_t *d = out->data;
    switch (m->cmd) {
    case CO_SDO_REQ_DOWNLOAD_INIT:
    case CO_SDO_RSP_UPLOAD_INIT:
        co_put_u16(d + 1, m->index);
        d[3] = m->sub;
        if (m->expedited) {
            if (m->len < 1u || m->len > 4u) return CO_E_VALUE;
            d[0] = (uint8_t)(((m->cmd == CO_SDO_REQ_DOWNLOAD_INIT ? CCS_DN_INIT : SCS_UP_INIT) << 5) |
                             ((4u - m->len) << 2) | 0x3u);
            for (unsigned i = 0; i < m->len; ++i) d[4 + i] = m->data[i];
        } else {
            d[0] = (uint8_t)(((m->cmd == CO_SDO_REQ_DOWNLOAD_INIT ? CCS_DN_INIT : SCS_UP_INIT) << 5) | 0x1u);
            co_put_u32(d + 4, m->size);
        }
        return CO_OK;
    case CO_SDO_REQ_UPLOAD_INIT:
    case CO_SDO_RSP_DOWNLOAD_INIT:
        d[0] = (uint8_t)((m->cmd == CO_SDO_REQ_UPLOAD_INIT ? CCS_UP_INIT : SCS_DN_INIT) << 5);
        co_put_u16(d + 1, m->index);
        d[3] = m->sub;
        return CO_OK;
    case CO_SDO_REQ_DOWNLOAD_SEG:
    case CO_SDO_RSP_UPLOAD_SEG:
        if (m->len > 7u) return CO_E_VALUE;
        d[0] = (uint8_t)(((m->cmd == CO_SDO_REQ_DOWNLOAD_SEG ? CCS_DN_SEG : SCS_UP_SEG) << 5) |
                         ((m->toggle & 1u) << 4) | ((7u - m->len) << 1) | (m->last & 1u));
        for (unsigned i = 0; i < m->len; ++i) d[1 + i] = m->data[i];
        return CO_OK;
    case CO_SDO_REQ_UPLOAD_SEG:
    case CO_SDO_RSP_DOWNLOAD_SEG:
        d[0] = (uint8_t)(((m->cmd == CO_SDO_REQ_UPLOAD_SEG ? CCS_UP_SEG : SCS_DN_SEG) << 5) | ((m->toggle & 1u) << 4));
        return CO_OK;
    case CO_SDO_ABORT:
        d[0] = (uint8_t)(CS_ABORT << 5);
        co_put_u16(d + 1, m->index);
        d[3] = m->sub;
        co_put_u32(d + 4, m->size);
        return CO_OK;
    default:
        return CO_E_VALUE;
    }
}

void co_txq_init(co_txq *q)
{
    q->head = 0;
    q->len = 0;
    q->dropped = 0;
}

int co_txq_push(co_txq *q, const co_frame *f)
{
    if (q->len == CO_TXQ_LEN) { q->dropped++; return -1; }
    q->f[(q->head + q->len) & (CO_TXQ_LEN - 1u)] = *f;
    q->len++;
    return 0;
}

int co_txq_pop(co_txq *q, co_frame *f)
{
    if (!q->len) return 0;
    *f = q->f[q->head];
    q->head = (q->head + 1u) & (CO_TXQ_LEN - 1u);
    q->len--;
    return 1;
}
