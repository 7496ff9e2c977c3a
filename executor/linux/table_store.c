/* table_store.c -- table files into static, validated slots (see runtime.h). */
#include "runtime.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>

ts_slot g_tables[TS_SLOTS];

void ts_release(int slot)
{
    if (slot >= 0 && slot < TS_SLOTS) atomic_store(&g_tables[slot].state, TS_FREE);
}

int ts_load(const char *path, char *err, size_t errlen)
{
    int slot = -1;
    for (int i = 0; i < TS_SLOTS && slot < 0; ++i) {
        int expect = TS_FREE;
        if (atomic_compare_exchange_strong(&g_tables[i].state, &expect, TS_LOADED)) slot = i;
    }
    if (slot < 0) {
        snprintf(err, errlen, "table %s: no free table slot (a swap is already pending)", path);
        return -1;
    }
    ts_slot *s = &g_tables[slot];
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(err, errlen, "table %s: open: %s", path, strerror(errno));
        ts_release(slot);
        return -1;
    }
    size_t n = fread(s->buf, 1, sizeof s->buf, f);
    int extra = fgetc(f) != EOF;
    int rerr = ferror(f);
    fclose(f);
    if (rerr) {
        snprintf(err, errlen, "table %s: read error", path);
        ts_release(slot);
        return -1;
    }
    if (extra) {
        snprintf(err, errlen, "table %s refused: larger than the largest valid table (%u bytes)", path,
                 (unsigned)sizeof s->buf);
        ts_release(slot);
        return -1;
    }
    vsa_table_diag d;
    vsa_table_status st = vsa_table_open(&s->table, s->buf, n, &d);
    if (st != VSA_TABLE_OK) {
        snprintf(err, errlen, "table %s refused: %s (%s at byte %u, channel %d, knot %d)", path,
                 vsa_table_strerror(st), vsa_table_status_name(st), (unsigned)d.offset, (int)d.channel,
                 (int)d.knot);
        ts_release(slot);
        return -1;
    }
    s->len = n;
    return slot;
}
