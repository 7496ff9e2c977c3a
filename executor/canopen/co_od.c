/*
 * co_od.c -- object dictionary in a caller-owned array (see co_od.h).
 */
#include "co_od.h"

uint8_t co_type_size(uint8_t type)
{
    switch (type) {
    case CO_T_BOOL: case CO_T_I8: case CO_T_U8: return 1;
    case CO_T_I16: case CO_T_U16: return 2;
    case CO_T_I32: case CO_T_U32: return 4;
    default: return 0;
    }
}

void co_od_init(co_od *od, co_od_entry *array, uint16_t cap)
{
    od->e = array;
    od->n = 0;
    od->cap = cap;
}

static int key_less(const co_od_entry *a, uint16_t index, uint8_t sub)
{
    return a->index < index || (a->index == index && a->sub < sub);
}

void co_od_sort(co_od *od)
{
    for (uint16_t i = 1; i < od->n; ++i) {
        co_od_entry x = od->e[i];
        uint16_t j = i;
        while (j > 0 && !key_less(&od->e[j - 1], x.index, x.sub) &&
               !(od->e[j - 1].index == x.index && od->e[j - 1].sub == x.sub)) {
            od->e[j] = od->e[j - 1];
            --j;
        }
        od->e[j] = x;
    }
}

co_od_entry *co_od_find(const co_od *od, uint16_t index, uint8_t sub)
{
    uint16_t lo = 0, hi = od->n;
    while (lo < hi) {
        uint16_t mid = (uint16_t)(lo + (hi - lo) / 2u);
        co_od_entry *e = &od->e[mid];
        if (e->index == index && e->sub == sub) return e;
        if (key_less(e, index, sub)) lo = (uint16_t)(mid + 1u);
        else hi = mid;
    }
    return 0;
}

int co_od_has_index(const co_od *od, uint16_t index)
{
    uint16_t lo = 0, hi = od->n;
    while (lo < hi) {
        uint16_t mid = (uint16_t)(lo + (hi - lo) / 2u);
        if (od->e[mid].index == index) return 1;
        if (od->e[mid].index < index) lo = (uint16_t)(mid + 1u);
        else hi = mid;
    }
    return 0;
}

static int64_t raw_to_num(uint8_t type, uint32_t raw)
{
    switch (type) {
    case CO_T_I8: return (int8_t)(uint8_t)raw;
    case CO_T_I16: return (int16_t)(uint16_t)raw;
    case CO_T_I32: return (int32_t)raw;
    case CO_T_BOOL: case CO_T_U8: return (uint8_t)raw;
    case CO_T_U16: return (uint16_t)raw;
    default: return raw;
    }
}

static uint32_t trunc_raw(uint8_t type, uint32_t raw)
{
    uint8_t s = co_type_size(type);
    return s == 1 ? (raw & 0xFFu) : s == 2 ? (raw & 0xFFFFu) : raw;
}

int64_t co_od_value(const co_od_entry *e) { return raw_to_num(e->type, e->value); }

int64_t co_od_get(const co_od *od, uint16_t index, uint8_t sub)
{
    const co_od_entry *e = co_od_find(od, index, sub);
    return e ? co_od_value(e) : 0;
}

int co_od_set(co_od *od, uint16_t index, uint8_t sub, int64_t v)
{
    co_od_entry *e = co_od_find(od, index, sub);
    if (!e || e->type == CO_T_VSTR) return -1;
    e->value = trunc_raw(e->type, (uint32_t)(uint64_t)v);
    return 0;
}

static uint32_t missing(const co_od *od, uint16_t index)
{
    return co_od_has_index(od, index) ? CO_ABORT_NO_SUB : CO_ABORT_NO_OBJECT;
}

uint32_t co_od_read(const co_od *od, uint16_t index, uint8_t sub, uint8_t *buf, uint8_t cap, uint8_t *len,
                    int check_access)
{
    const co_od_entry *e = co_od_find(od, index, sub);
    if (!e) return missing(od, index);
    if (check_access && !(e->access & (CO_ACC_R | CO_ACC_CONST))) return CO_ABORT_WRITE_ONLY;
    if (e->type == CO_T_VSTR) {
        if (e->str_len > cap) return CO_ABORT_OUT_OF_MEMORY;
        for (uint8_t i = 0; i < e->str_len; ++i) buf[i] = (uint8_t)e->str[i];
        *len = e->str_len;
        return 0;
    }
    uint8_t s = co_type_size(e->type);
    if (s == 0) return CO_ABORT_UNSUPPORTED;
    if (s > cap) return CO_ABORT_OUT_OF_MEMORY;
    for (uint8_t i = 0; i < s; ++i) buf[i] = (uint8_t)(e->value >> (8u * i));
    *len = s;
    return 0;
}

uint32_t co_od_write(co_od *od, uint16_t index, uint8_t sub, const uint8_t *buf, uint8_t len)
{
    co_od_entry *e = co_od_find(od, index, sub);
    if (!e) return missing(od, index);
    if (!(e->access & CO_ACC_W) || (e->access & CO_ACC_CONST)) return CO_ABORT_READ_ONLY;
    if (e->type == CO_T_VSTR) {
        if (len > CO_OD_STR_MAX) return CO_ABORT_TOO_LONG;
        for (uint8_t i = 0; i < len; ++i) e->str[i] = (char)buf[i];
        e->str_len = len;
        e->writes++;
        return 0;
    }
    uint8_t s = co_type_size(e->type);
    if (s == 0) return CO_ABORT_UNSUPPORTED;
    if (len > s) return CO_ABORT_TOO_LONG;
    if (len < s) return CO_ABORT_TOO_SHORT;
    uint32_t raw = 0;
    for (uint8_t i = 0; i < s; ++i) raw |= (uint32_t)buf[i] << (8u * i);
    int64_t v = raw_to_num(e->type, raw);
    if (e->type == CO_T_BOOL && v > 1) return CO_ABORT_VALUE_RANGE;
    if (e->has_high && v > e->high) return CO_ABORT_VALUE_HIGH;
    if (e->has_low && v < e->low) return CO_ABORT_VALUE_LOW;
    e->value = raw;
    e->writes++;
    return 0;
}

void co_od_reset_range(co_od *od, uint16_t lo, uint16_t hi)
{
    for (uint16_t i = 0; i < od->n; ++i) {
        co_od_entry *e = &od->e[i];
        if (e->index < lo || e->index > hi) continue;
        e->value = e->dflt;
    }
}
