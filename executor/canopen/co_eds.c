/*
 * co_eds.c -- EDS (CiA 306) text to object dictionary (see co_eds.h).
 */
#include "co_eds.h"

/* ---- small string helpers (no libc dependency beyond what C11 freestanding has) */
static int lower(int c) { return (c >= 'A' && c <= 'Z') ? c + 32 : c; }

static int eq_nocase(const char *a, size_t alen, const char *b)
{
    size_t i = 0;
    for (; i < alen && b[i]; ++i) if (lower((unsigned char)a[i]) != lower((unsigned char)b[i])) return 0;
    return i == alen && b[i] == 0;
}

static int hexval(int c)
{
    if (c >= '0' && c <= '9') return c - '0';
    c = lower(c);
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    return -1;
}

/* Parse an integer: [-]decimal or [-]0xHEX; whole string. */
static int parse_int(const char *s, size_t n, int64_t *out)
{
    size_t i = 0;
    int neg = 0;
    uint64_t v = 0;
    while (i < n && (s[i] == ' ' || s[i] == '\t')) ++i;
    while (n > i && (s[n - 1] == ' ' || s[n - 1] == '\t')) --n;
    if (i < n && (s[i] == '-' || s[i] == '+')) { neg = s[i] == '-'; ++i; }
    if (i >= n) return -1;
    if (n - i > 2 && s[i] == '0' && lower((unsigned char)s[i + 1]) == 'x') {
        i += 2;
        if (i >= n || n - i > 16) return -1;
        for (; i < n; ++i) { int h = hexval((unsigned char)s[i]); if (h < 0) return -1; v = v * 16u + (uint64_t)h; }
    } else {
        if (n - i > 19) return -1;
        for (; i < n; ++i) { if (s[i] < '0' || s[i] > '9') return -1; v = v * 10u + (uint64_t)(s[i] - '0'); }
    }
    if (v > (uint64_t)INT64_MAX) return -1;
    *out = neg ? -(int64_t)v : (int64_t)v;
    return 0;
}

/* DefaultValue may be "$NODEID+0x180" or "0x180+$NODEID" (CiA 306-1 4.6.3). */
static int parse_value(const char *s, size_t n, uint8_t node, int64_t *out)
{
    static const char tag[] = "$NODEID";
    for (size_t i = 0; i + 7 <= n; ++i) {
        if (!eq_nocase(s + i, 7, tag)) continue;
        int64_t rest = 0;
        const char *a = s, *b = s + i + 7;
        size_t alen = i, blen = n - i - 7;
        while (blen && (*b == ' ' || *b == '+')) { ++b; --blen; }
        while (alen && (a[alen - 1] == ' ' || a[alen - 1] == '+')) --alen;
        if (alen && blen) return -1;
        if (alen && parse_int(a, alen, &rest)) return -1;
        if (blen && parse_int(b, blen, &rest)) return -1;
        *out = rest + node;
        return 0;
    }
    return parse_int(s, n, out);
}

typedef struct {
    int in_section, is_sub, have_type, have_access, is_var, have_objtype, have_dflt;
    uint16_t index;
    uint8_t sub;
    co_od_entry e;
    unsigned line;
    const char *dflt;
    size_t dflt_len;
} section;

static void set_err(char *err, size_t n, unsigned line, const char *msg)
{
    /* "line N: msg" without stdio */
    char num[12];
    int k = 0;
    unsigned v = line;
    do { num[k++] = (char)('0' + v % 10u); v /= 10u; } while (v && k < 11);
    size_t w = 0;
    const char *pre = "EDS line ";
    if (!n) return;
    while (*pre && w + 1 < n) err[w++] = *pre++;
    while (k > 0 && w + 1 < n) err[w++] = num[--k];
    if (w + 2 < n) { err[w++] = ':'; err[w++] = ' '; }
    while (*msg && w + 1 < n) err[w++] = *msg++;
    err[w] = 0;
}

static int64_t type_min(uint8_t t)
{
    switch (t) {
    case CO_T_I8: return -128; case CO_T_I16: return -32768; case CO_T_I32: return -2147483647LL - 1;
    default: return 0;
    }
}

static int64_t type_max(uint8_t t)
{
    switch (t) {
    case CO_T_BOOL: return 1; case CO_T_I8: return 127; case CO_T_U8: return 255; case CO_T_I16: return 32767;
    case CO_T_U16: return 65535; case CO_T_I32: return 2147483647; case CO_T_U32: return 4294967295LL;
    default: return 0;
    }
}

static int finish(section *s, uint8_t node, co_od *od, char *err, size_t errlen)
{
    if (!s->in_section) return 0;
    if (!s->is_sub && (!s->have_objtype || !s->is_var)) return 0;   /* ARRAY/RECORD header or not an object */
    if (!s->have_type || !s->have_access) { set_err(err, errlen, s->line, "object without DataType or AccessType"); return -1; }
    if (co_type_size(s->e.type) == 0 && s->e.type != CO_T_VSTR) { set_err(err, errlen, s->line, "unsupported DataType"); return -1; }
    co_od_entry *e = &s->e;
    e->index = s->index;
    e->sub = s->sub;
    if (e->type == CO_T_VSTR) {
        size_t n = s->have_dflt ? s->dflt_len : 0;
        if (n > CO_OD_STR_MAX) { set_err(err, errlen, s->line, "DefaultValue string too long"); return -1; }
        for (size_t i = 0; i < n; ++i) e->str[i] = s->dflt[i];
        e->str_len = (uint8_t)n;
    } else {
        int64_t v = 0;
        if (s->have_dflt && s->dflt_len && parse_value(s->dflt, s->dflt_len, node, &v)) {
            set_err(err, errlen, s->line, "DefaultValue is not a number");
            return -1;
        }
        if (v < type_min(e->type) || v > type_max(e->type)) { set_err(err, errlen, s->line, "DefaultValue outside its DataType"); return -1; }
        e->value = e->dflt = (uint32_t)(uint64_t)v;
    }
    for (uint16_t i = 0; i < od->n; ++i)
        if (od->e[i].index == e->index && od->e[i].sub == e->sub) { set_err(err, errlen, s->line, "duplicate object"); return -1; }
    if (od->n >= od->cap) { set_err(err, errlen, s->line, "more objects than the dictionary holds"); return -1; }
    od->e[od->n++] = *e;
    return 0;
}

int co_eds_parse(const char *text, size_t len, uint8_t node, co_od *od, char *err, size_t errlen)
{
    section s;
    size_t pos = 0;
    unsigned line = 0;
    uint8_t *z = (uint8_t *)&s;
    for (size_t i = 0; i < sizeof s; ++i) z[i] = 0;
    if (errlen) err[0] = 0;
    while (pos < len) {
        size_t a = pos, b = pos;
        while (b < len && text[b] != '\n') ++b;
        pos = b + 1;
        ++line;
        if (b > a && text[b - 1] == '\r') --b;
        while (a < b && (text[a] == ' ' || text[a] == '\t')) ++a;
        if (a == b || text[a] == ';' || text[a] == '#') continue;
        if (text[a] == '[') {
            if (finish(&s, node, od, err, errlen)) return -1;
            for (size_t i = 0; i < sizeof s; ++i) z[i] = 0;
            size_t c = a + 1;
            while (c < b && text[c] != ']') ++c;
            if (c >= b) { set_err(err, errlen, line, "section header without ']'"); return -1; }
            /* [XXXX] or [XXXXsubY]: four hex digits; anything else is not an object */
            size_t nlen = c - a - 1;
            const char *nm = text + a + 1;
            int hex4 = nlen >= 4;
            for (size_t i = 0; i < 4 && hex4; ++i) hex4 = hexval((unsigned char)nm[i]) >= 0;
            if (!hex4 || (nlen != 4 && !(nlen > 7 && eq_nocase(nm + 4, 3, "sub")))) continue;
            int64_t idx = 0, sub = 0;
            char buf[8] = {'0', 'x', nm[0], nm[1], nm[2], nm[3], 0, 0};
            if (parse_int(buf, 6, &idx)) continue;
            if (nlen > 7) {
                char sb[8] = {'0', 'x'};
                size_t sl = nlen - 7;
                if (sl > 2) { set_err(err, errlen, line, "sub-index beyond 0xFF"); return -1; }
                for (size_t i = 0; i < sl; ++i) sb[2 + i] = nm[7 + i];
                if (parse_int(sb, 2 + sl, &sub)) { set_err(err, errlen, line, "bad sub-index"); return -1; }
                s.is_sub = 1;
            }
            s.in_section = 1;
            s.index = (uint16_t)idx;
            s.sub = (uint8_t)sub;
            s.line = line;
            continue;
        }
        if (!s.in_section) continue;
        size_t eqp = a;
        while (eqp < b && text[eqp] != '=') ++eqp;
        if (eqp >= b) { set_err(err, errlen, line, "expected KEY=VALUE"); return -1; }
        size_t ke = eqp;
        while (ke > a && (text[ke - 1] == ' ' || text[ke - 1] == '\t')) --ke;
        size_t vs = eqp + 1;
        while (vs < b && (text[vs] == ' ' || text[vs] == '\t')) ++vs;
        size_t vlen = b - vs;
        while (vlen && (text[vs + vlen - 1] == ' ' || text[vs + vlen - 1] == '\t')) --vlen;
        const char *key = text + a, *val = text + vs;
        size_t klen = ke - a;
        int64_t v = 0;
        if (eq_nocase(key, klen, "ObjectType")) {
            if (parse_int(val, vlen, &v)) { set_err(err, errlen, line, "bad ObjectType"); return -1; }
            s.have_objtype = 1;
            s.is_var = v == 0x7;
        } else if (eq_nocase(key, klen, "DataType")) {
            if (parse_int(val, vlen, &v) || v < 0 || v > 0xFF) { set_err(err, errlen, line, "bad DataType"); return -1; }
            s.e.type = (uint8_t)v;
            s.have_type = 1;
        } else if (eq_nocase(key, klen, "AccessType")) {
            if (eq_nocase(val, vlen, "ro")) s.e.access = CO_ACC_R;
            else if (eq_nocase(val, vlen, "wo")) s.e.access = CO_ACC_W;
            else if (eq_nocase(val, vlen, "rw") || eq_nocase(val, vlen, "rww") || eq_nocase(val, vlen, "rwr")) s.e.access = CO_ACC_RW;
            else if (eq_nocase(val, vlen, "const")) s.e.access = CO_ACC_R | CO_ACC_CONST;
            else { set_err(err, errlen, line, "AccessType must be ro, wo, rw, rww, rwr or const"); return -1; }
            s.have_access = 1;
        } else if (eq_nocase(key, klen, "DefaultValue")) {
            s.dflt = val;
            s.dflt_len = vlen;
            s.have_dflt = 1;
        } else if (eq_nocase(key, klen, "PDOMapping")) {
            if (parse_int(val, vlen, &v) || v < 0 || v > 1) { set_err(err, errlen, line, "PDOMapping must be 0 or 1"); return -1; }
            s.e.pdo_map = (uint8_t)v;
        } else if (eq_nocase(key, klen, "LowLimit") || eq_nocase(key, klen, "HighLimit")) {
            if (!vlen) continue;
            if (parse_value(val, vlen, node, &v)) { set_err(err, errlen, line, "limit is not a number"); return -1; }
            if (eq_nocase(key, klen, "LowLimit")) { s.e.low = v; s.e.has_low = 1; }
            else { s.e.high = v; s.e.has_high = 1; }
        }
    }
    if (finish(&s, node, od, err, errlen)) return -1;
    co_od_sort(od);
    return 0;
}
