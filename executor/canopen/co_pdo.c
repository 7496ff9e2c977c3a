/*
 * co_pdo.c -- PDO payload codec and map checks (see co_pdo.h).
 */
#include "co_pdo.h"

uint8_t co_pdo_map_bytes(const co_pdo_map *m)
{
    unsigned b = 0;
    for (uint8_t i = 0; i < m->n && i < CO_PDO_MAX_OBJECTS; ++i) b += m->obj[i].bits / 8u;
    return (uint8_t)b;
}

int co_pdo_map_set(co_pdo_map *m, const uint32_t *entries, uint8_t n)
{
    m->n = 0;
    if (n > CO_PDO_MAX_OBJECTS) return CO_E_VALUE;
    unsigned total = 0;
    for (uint8_t i = 0; i < n; ++i) {
        uint8_t bits = (uint8_t)(entries[i] & 0xFFu);
        if (bits != 8u && bits != 16u && bits != 32u) return CO_E_VALUE;
        total += bits;
        if (total > 64u) return CO_E_VALUE;
        m->obj[i].index = (uint16_t)(entries[i] >> 16);
        m->obj[i].sub = (uint8_t)(entries[i] >> 8);
        m->obj[i].bits = bits;
    }
    m->n = n;
    return CO_OK;
}

int co_pdo_decode(const co_pdo_map *m, const co_frame *f, uint32_t values[CO_PDO_MAX_OBJECTS])
{
    uint8_t need = co_pdo_map_bytes(m);
    if (f->dlc > 8u || f->dlc < need) return CO_E_DLC;
    unsigned off = 0;
    for (uint8_t i = 0; i < m->n && i < CO_PDO_MAX_OBJECTS; ++i) {
        unsigned nb = m->obj[i].bits / 8u;
        uint32_t v = 0;
        for (unsigned b = 0; b < nb; ++b) v |= (uint32_t)f->data[off + b] << (8u * b);
        values[i] = v;
        off += nb;
    }
    return CO_OK;
}

void co_pdo_encode(const co_pdo_map *m, const uint32_t values[CO_PDO_MAX_OBJECTS], uint32_t id, co_frame *f)
{
    f->id = id;
    for (unsigned i = 0; i < 8u; ++i) f->data[i] = 0;
    unsigned off = 0;
    for (uint8_t i = 0; i < m->n && i < CO_PDO_MAX_OBJECTS; ++i) {
        unsigned nb = m->obj[i].bits / 8u;
        for (unsigned b = 0; b < nb && off + b < 8u; ++b) f->data[off + b] = (uint8_t)(values[i] >> (8u * b));
        off += nb;
    }
    f->dlc = (uint8_t)(off > 8u ? 8u : off);
}

int co_pdo_map_from_od(const co_od *od, uint16_t map_index, co_pdo_map *m)
{
    uint32_t e[CO_PDO_MAX_OBJECTS];
    m->n = 0;
    const co_od_entry *n0 = co_od_find(od, map_index, 0);
    if (!n0) return CO_E_VALUE;
    uint8_t n = (uint8_t)n0->value;
    if (n > CO_PDO_MAX_OBJECTS) return CO_E_VALUE;
    for (uint8_t i = 0; i < n; ++i) {
        const co_od_entry *x = co_od_find(od, map_index, (uint8_t)(i + 1u));
        if (!x) return CO_E_VALUE;
        e[i] = x->value;
    }
    return co_pdo_map_set(m, e, n);
}

uint32_t co_pdo_check_entry(const co_od *od, uint32_t entry, int rx)
{
    uint16_t index = (uint16_t)(entry >> 16);
    uint8_t sub = (uint8_t)(entry >> 8), bits = (uint8_t)entry;
    if (entry == 0) return 0;   /* an empty entry (cleared map) */
    const co_od_entry *o = co_od_find(od, index, sub);
    if (!o) return CO_ABORT_NO_OBJECT;
    if (!o->pdo_map) return CO_ABORT_NOT_MAPPABLE;
    if ((unsigned)co_type_size(o->type) * 8u != bits) return CO_ABORT_PARAM_INCOMPAT;
    if (rx && !(o->access & CO_ACC_W)) return CO_ABORT_NOT_MAPPABLE;
    if (!rx && !(o->access & (CO_ACC_R | CO_ACC_CONST))) return CO_ABORT_NOT_MAPPABLE;
    return 0;
}
