/*
 * co_sdo.c -- SDO client and server (see co_sdo.h; CiA 301 7.2.4.3).
 */
#include "co_sdo.h"

static void send_abort(uint32_t id, uint16_t index, uint8_t sub, uint32_t code, co_txq *q)
{
    co_sdo_msg m = {0};
    co_frame f;
    m.cmd = CO_SDO_ABORT;
    m.index = index;
    m.sub = sub;
    m.size = code;
    co_sdo_encode(id, &m, &f);
    co_txq_push(q, &f);
}

static void send_msg(uint32_t id, const co_sdo_msg *m, co_txq *q)
{
    co_frame f;
    if (co_sdo_encode(id, m, &f) == CO_OK) co_txq_push(q, &f);
}

/* ======================================================================= client */
void co_sdoc_init(co_sdo_client *c, uint8_t node, uint32_t timeout_us)
{
    uint8_t *p = (uint8_t *)c;
    for (unsigned i = 0; i < sizeof *c; ++i) p[i] = 0;
    c->node = node;
    c->timeout_us = timeout_us;
}

static void client_fail(co_sdo_client *c, uint32_t code, int by_server, co_txq *q)
{
    if (!by_server) send_abort(CO_ID_SDO_RX(c->node), c->index, c->sub, code, q);
    c->state = CO_SDOC_ABORTED;
    c->abort_code = code;
    c->abort_by_server = (uint8_t)by_server;
    c->aborts++;
}

int co_sdoc_upload(co_sdo_client *c, uint16_t index, uint8_t sub, uint64_t now_us, co_txq *q)
{
    if (c->state == CO_SDOC_BUSY) return -1;
    c->state = CO_SDOC_BUSY;
    c->upload = 1;
    c->index = index;
    c->sub = sub;
    c->len = 0;
    c->pos = 0;
    c->toggle = 0;
    c->abort_code = 0;
    c->transfers++;
    co_sdo_msg m = {0};
    m.cmd = CO_SDO_REQ_UPLOAD_INIT;
    m.index = index;
    m.sub = sub;
    send_msg(CO_ID_SDO_RX(c->node), &m, q);
    c->deadline_us = now_us + c->timeout_us;
    return 0;
}

/* The next segment of a segmented transfer (CiA 301 7.2.4.3.3, at most 7 bytes
 * each): data[*pos..] into m, the last flag set on the final one, *pos moved on. */
static void next_segment(co_sdo_msg *m, uint8_t toggle, const uint8_t *data, uint8_t len, uint8_t *pos)
{
    uint8_t n = (uint8_t)(len - *pos);
    if (n > 7u) n = 7u;
    m->toggle = toggle;
    m->len = n;
    m->last = (uint8_t)(*pos + n == len);
    for (uint8_t i = 0; i < n; ++i) m->data[i] = data[*pos + i];
    *pos = (uint8_t)(*pos + n);
}

static void send_download_segment(co_sdo_client *c, co_txq *q)
{
    co_sdo_msg m = {0};
    m.cmd = CO_SDO_REQ_DOWNLOAD_SEG;
    next_segment(&m, c->toggle, c->data, c->len, &c->pos);
    send_msg(CO_ID_SDO_RX(c->node), &m, q);
}

int co_sdoc_download(co_sdo_client *c, uint16_t index, uint8_t sub, const uint8_t *data, uint8_t len,
                     uint64_t now_us, co_txq *q)
{
    if (c->state == CO_SDOC_BUSY || len == 0 || len > CO_SDO_BUF) return -1;
    c->state = CO_SDOC_BUSY;
    c->upload = 0;
    c->index = index;
    c->sub = sub;
    c->len = len;
    c->pos = 0;
    c->toggle = 0;
    c->abort_code = 0;
    c->transfers++;
    for (uint8_t i = 0; i < len; ++i) c->data[i] = data[i];
    co_sdo_msg m = {0};
    m.cmd = CO_SDO_REQ_DOWNLOAD_INIT;
    m.index = index;
    m.sub = sub;
    if (len <= 4u) {
        m.expedited = 1;
        m.size_ind = 1;
        m.len = len;
        for (uint8_t i = 0; i < len; ++i) m.data[i] = data[i];
        c->pos = len;
    } else {
        m.size_ind = 1;
        m.size = len;
    }
    send_msg(CO_ID_SDO_RX(c->node), &m, q);
    c->deadline_us = now_us + c->timeout_us;
    return 0;
}

void co_sdoc_on_frame(co_sdo_client *c, const co_frame *f, uint64_t now_us, co_txq *q)
{
    co_sdo_msg m;
    if (c->state != CO_SDOC_BUSY) { c->unexpected++; return; }
    if (co_sdo_decode(f, 0, &m) != CO_OK) { client_fail(c, CO_ABORT_COMMAND, 0, q); return; }
    if (m.cmd == CO_SDO_ABORT) {
        /* an abort of another object is still the end of our transfer: one transfer per channel */
        client_fail(c, m.size, 1, q);
        return;
    }
    c->deadline_us = now_us + c->timeout_us;
    if (c->upload) {
        if (m.cmd == CO_SDO_RSP_UPLOAD_INIT && c->len == 0 && c->pos == 0) {
            if (m.index != c->index || m.sub != c->sub) { client_fail(c, CO_ABORT_COMMAND, 0, q); return; }
            if (m.expedited) {
                for (uint8_t i = 0; i < m.len; ++i) c->data[i] = m.data[i];
                c->len = m.len;
                c->state = CO_SDOC_DONE;
                return;
            }
            if (m.size_ind && m.size > CO_SDO_BUF) { client_fail(c, CO_ABORT_OUT_OF_MEMORY, 0, q); return; }
            c->pos = 1;   /* segments follow */
            co_sdo_msg r = {0};
            r.cmd = CO_SDO_REQ_UPLOAD_SEG;
            r.toggle = c->toggle;
            send_msg(CO_ID_SDO_RX(c->node), &r, q);
            return;
        }
        if (m.cmd == CO_SDO_RSP_UPLOAD_SEG && c->pos == 1) {
            if (m.toggle != c->toggle) { client_fail(c, CO_ABORT_TOGGLE, 0, q); return; }
            if ((unsigned)c->len + m.len > CO_SDO_BUF) { client_fail(c, CO_ABORT_OUT_OF_MEMORY, 0, q); return; }
            for (uint8_t i = 0; i < m.len; ++i) c->data[c->len + i] = m.data[i];
            c->len = (uint8_t)(c->len + m.len);
            if (m.last) { c->state = CO_SDOC_DONE; return; }
            c->toggle ^= 1u;
            co_sdo_msg r = {0};
            r.cmd = CO_SDO_REQ_UPLOAD_SEG;
            r.toggle = c->toggle;
            send_msg(CO_ID_SDO_RX(c->node), &r, q);
            return;
        }
        client_fail(c, CO_ABORT_COMMAND, 0, q);
        return;
    }
    /* download */
    if (m.cmd == CO_SDO_RSP_DOWNLOAD_INIT && (c->pos == c->len ? c->len <= 4u : c->pos == 0)) {
        if (m.index != c->index || m.sub != c->sub) { client_fail(c, CO_ABORT_COMMAND, 0, q); return; }
        if (c->len <= 4u) { c->state = CO_SDOC_DONE; return; }
        send_download_segment(c, q);
        return;
    }
    if (m.cmd == CO_SDO_RSP_DOWNLOAD_SEG && c->len > 4u && c->pos > 0) {
        if (m.toggle != c->toggle) { client_fail(c, CO_ABORT_TOGGLE, 0, q); return; }
        if (c->pos == c->len) { c->state = CO_SDOC_DONE; return; }
        c->toggle ^= 1u;
        send_download_segment(c, q);
        return;
    }
    client_fail(c, CO_ABORT_COMMAND, 0, q);
}

void co_sdoc_poll(co_sdo_client *c, uint64_t now_us, co_txq *q)
{
    if (c->state == CO_SDOC_BUSY && now_us >= c->deadline_us) {
        c->timeouts++;
        client_fail(c, CO_ABORT_TIMEOUT, 0, q);
    }
}

uint32_t co_sdoc_value(const co_sdo_client *c)
{
    uint32_t v = 0;
    for (uint8_t i = 0; i < c->len && i < 4u; ++i) v |= (uint32_t)c->data[i] << (8u * i);
    return v;
}

void co_sdoc_ack(co_sdo_client *c)
{
    if (c->state != CO_SDOC_BUSY) c->state = CO_SDOC_IDLE;
}

/* ======================================================================= server */
void co_sdos_init(co_sdo_server *s, uint8_t node, co_od *od, co_sdo_check_fn check, void *ctx, uint32_t timeout_us)
{
    uint8_t *p = (uint8_t *)s;
    for (unsigned i = 0; i < sizeof *s; ++i) p[i] = 0;
    s->node = node;
    s->od = od;
    s->check = check;
    s->check_ctx = ctx;
    s->timeout_us = timeout_us;
}

static void server_abort(co_sdo_server *s, uint16_t index, uint8_t sub, uint32_t code, co_txq *q)
{
    send_abort(CO_ID_SDO_TX(s->node), index, sub, code, q);
    s->aborts_sent++;
    s->state = 0;
}

static uint32_t store(co_sdo_server *s, uint16_t index, uint8_t sub, const uint8_t *d, uint8_t len)
{
    uint32_t code = s->check ? s->check(s->check_ctx, index, sub, d, len) : 0u;
    if (code) return code;
    return co_od_write(s->od, index, sub, d, len);
}

int co_sdos_on_frame(co_sdo_server *s, const co_frame *f, uint64_t now_us, co_txq *q, uint16_t *index, uint8_t *sub)
{
    co_sdo_msg m, r = {0};
    uint32_t id = CO_ID_SDO_TX(s->node);
    s->requests++;
    int rc = co_sdo_decode(f, 1, &m);
    if (rc == CO_E_DLC) { s->bad_frames++; return 0; }   /* not an SDO frame: no answer (CiA 301 8-byte rule) */
    if (rc != CO_OK || m.cmd == CO_SDO_BLOCK) { s->bad_frames++; server_abort(s, 0, 0, CO_ABORT_COMMAND, q); return 0; }
    s->deadline_us = now_us + s->timeout_us;
    switch (m.cmd) {
    case CO_SDO_ABORT:
        s->aborts_received++;
        s->state = 0;
        return 0;
    case CO_SDO_REQ_DOWNLOAD_INIT:
        s->state = 0;
        if (m.expedited) {
            uint32_t code = store(s, m.index, m.sub, m.data, m.len);
            if (code) { server_abort(s, m.index, m.sub, code, q); return 0; }
            r.cmd = CO_SDO_RSP_DOWNLOAD_INIT;
            r.index = m.index;
            r.sub = m.sub;
            send_msg(id, &r, q);
            if (index) *index = m.index;
            if (sub) *sub = m.sub;
            return 1;
        }
        if (!co_od_find(s->od, m.index, m.sub)) {
            server_abort(s, m.index, m.sub, co_od_has_index(s->od, m.index) ? CO_ABORT_NO_SUB : CO_ABORT_NO_OBJECT, q);
            return 0;
        }
        if (m.size_ind && m.size > CO_SDO_BUF) { server_abort(s, m.index, m.sub, CO_ABORT_OUT_OF_MEMORY, q); return 0; }
        s->state = 1;
        s->index = m.index;
        s->sub = m.sub;
        s->size = m.size_ind ? m.size : 0u;
        s->len = 0;
        s->toggle = 0;
        r.cmd = CO_SDO_RSP_DOWNLOAD_INIT;
        r.index = m.index;
        r.sub = m.sub;
        send_msg(id, &r, q);
        return 0;
    case CO_SDO_REQ_DOWNLOAD_SEG:
        if (s->state != 1) { server_abort(s, 0, 0, CO_ABORT_COMMAND, q); return 0; }
        if (m.toggle != s->toggle) { server_abort(s, s->index, s->sub, CO_ABORT_TOGGLE, q); return 0; }
        if ((unsigned)s->len + m.len > CO_SDO_BUF) { server_abort(s, s->index, s->sub, CO_ABORT_OUT_OF_MEMORY, q); return 0; }
        for (uint8_t i = 0; i < m.len; ++i) s->data[s->len + i] = m.data[i];
        s->len = (uint8_t)(s->len + m.len);
        if (m.last) {
            if (s->size && s->size != s->len) {
                server_abort(s, s->index, s->sub, s->len < s->size ? CO_ABORT_TOO_SHORT : CO_ABORT_TOO_LONG, q);
                return 0;
            }
            uint32_t code = store(s, s->index, s->sub, s->data, s->len);
            if (code) { server_abort(s, s->index, s->sub, code, q); return 0; }
        }
        r.cmd = CO_SDO_RSP_DOWNLOAD_SEG;
        r.toggle = s->toggle;
        send_msg(id, &r, q);
        s->toggle ^= 1u;
        if (m.last) {
            s->state = 0;
            if (index) *index = s->index;
            if (sub) *sub = s->sub;
            return 1;
        }
        return 0;
    case CO_SDO_REQ_UPLOAD_INIT: {
        s->state = 0;
        uint8_t len = 0;
        uint32_t code = co_od_read(s->od, m.index, m.sub, s->data, CO_SDO_BUF, &len, 1);
        if (code) { server_abort(s, m.index, m.sub, code, q); return 0; }
        r.cmd = CO_SDO_RSP_UPLOAD_INIT;
        r.index = m.index;
        r.sub = m.sub;
        if (len >= 1u && len <= 4u) {
            r.expedited = 1;
            r.size_ind = 1;
            r.len = len;
            for (uint8_t i = 0; i < len; ++i) r.data[i] = s->data[i];
        } else {
            /* segmented (also an empty string: one empty last segment follows) */
            r.size_ind = 1;
            r.size = len;
            s->state = 2;
            s->index = m.index;
            s->sub = m.sub;
            s->len = len;
            s->pos = 0;
            s->toggle = 0;
        }
        send_msg(id, &r, q);
        return 0;
    }
    case CO_SDO_REQ_UPLOAD_SEG: {
        if (s->state != 2) { server_abort(s, 0, 0, CO_ABORT_COMMAND, q); return 0; }
        if (m.toggle != s->toggle) { server_abort(s, s->index, s->sub, CO_ABORT_TOGGLE, q); return 0; }
        r.cmd = CO_SDO_RSP_UPLOAD_SEG;
        next_segment(&r, s->toggle, s->data, s->len, &s->pos);
        s->toggle ^= 1u;
        if (r.last) s->state = 0;
        send_msg(id, &r, q);
        return 0;
    }
    default:
        server_abort(s, 0, 0, CO_ABORT_COMMAND, q);
        return 0;
    }
}

void co_sdos_poll(co_sdo_server *s, uint64_t now_us, co_txq *q)
{
    if (s->state && now_us >= s->deadline_us) {
        s->timeouts++;
        server_abort(s, s->index, s->sub, CO_ABORT_TIMEOUT, q);
    }
}
