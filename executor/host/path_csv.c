/* path_csv.c -- reader for the planner's path.csv and the FNV-1a task hash;
 * see table_writer.h. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "file_util.h"
#include "table_writer.h"

uint64_t vsa_fnv1a64(const void *data, size_t len)
{
    const unsigned char *p = data;
    uint64_t h = UINT64_C(0xcbf29ce484222325);
    for (size_t i = 0; i < len; i++) {
        h ^= p[i];
        h *= UINT64_C(0x100000001b3);
    }
    return h;
}

int vsa_hash_file(const char *filename, uint64_t *hash)
{
    uint8_t *b;
    size_t n;
    if (vsa_file_read(filename, &b, &n, (size_t)1 << 30) != 0) return -1;
    *hash = vsa_fnv1a64(b, n);
    free(b);
    return 0;
}

void vsa_path_free(vsa_path *p)
{
    if (!p) return;
    free(p->t);
    free(p->q);
    free(p->phi);
    memset(p, 0, sizeof *p);
}

vsa_writer_status vsa_path_csv_read(const char *filename, vsa_path *path, char *err, size_t errlen)
{
    memset(path, 0, sizeof *path);
    FILE *f = fopen(filename, "r");
    if (!f) {
        if (err) snprintf(err, errlen, "%s: %s", filename, strerror(errno));
        return VSA_WRITER_ERR_IO;
    }
    char *line = NULL;
    size_t cap = 0, lineno = 0, n = 0, rows_cap = 0;
    ssize_t len;
    vsa_writer_status st = VSA_WRITER_OK;
    while ((len = getline(&line, &cap, f)) >= 0) {
        lineno++;
        while (len > 0 && (line[len - 1] == '\n' || line[len - 1] == '\r')) line[--len] = '\0';
        if (lineno == 1) {
            if (strcmp(line, VSA_PATH_CSV_HEADER) != 0) {
                if (err) snprintf(err, errlen, "%s:1: header must be exactly '%s'", filename, VSA_PATH_CSV_HEADER);
                st = VSA_WRITER_ERR_FORMAT;
                break;
            }
            continue;
        }
        if (len == 0) continue; /* tolerate a blank last line */
        if (n == rows_cap) {
            rows_cap = rows_cap ? rows_cap * 2 : 1024;
            double *t = realloc(path->t, rows_cap * sizeof *t);
            if (t) path->t = t;
            double *q = realloc(path->q, rows_cap * 6 * sizeof *q);
            if (q) path->q = q;
            double *ph = realloc(path->phi, rows_cap * 6 * sizeof *ph);
            if (ph) path->phi = ph;
            if (!t || !q || !ph) {
                if (err) snprintf(err, errlen, "out of memory");
                st = VSA_WRITER_ERR_NOMEM;
                break;
            }
        }
        double v[VSA_PATH_CSV_COLUMNS];
        char *s = line;
        int col;
        for (col = 0; col < VSA_PATH_CSV_COLUMNS; col++) {
            char *end;
            errno = 0;
            v[col] = strtod(s, &end);
            if (end == s || (*end != ',' && *end != '\0') || (*end == '\0' && col != VSA_PATH_CSV_COLUMNS - 1) ||
                (*end == ',' && col == VSA_PATH_CSV_COLUMNS - 1))
                break;
            if (!isfinite(v[col])) {
                if (err) snprintf(err, errlen, "%s:%zu: column %d not finite", filename, lineno, col + 1);
                st = VSA_WRITER_ERR_NONFINITE;
                break;
            }
            s = end + 1;
        }
        if (st != VSA_WRITER_OK) break;
        if (col != VSA_PATH_CSV_COLUMNS) {
            if (err) snprintf(err, errlen, "%s:%zu: expected %d numeric columns, column %d malformed", filename, lineno,
                              VSA_PATH_CSV_COLUMNS, col + 1);
            st = VSA_WRITER_ERR_FORMAT;
            break;
        }
        path->t[n] = v[0];
        for (int c = 0; c < 6; c++) {
            path->q[n * 6 + c] = v[1 + c];
            path->phi[n * 6 + c] = v[7 + c];
        }
        n++;
    }
    free(line);
    if (st == VSA_WRITER_OK && ferror(f)) {
        if (err) snprintf(err, errlen, "%s: read error: %s", filename, strerror(errno));
        st = VSA_WRITER_ERR_IO;
    }
    fclose(f);
    if (st == VSA_WRITER_OK && lineno == 0) {
        if (err) snprintf(err, errlen, "%s: empty file", filename);
        st = VSA_WRITER_ERR_FORMAT;
    }
    if (st != VSA_WRITER_OK) {
        vsa_path_free(path);
        return st;
    }
    path->n = n;
    return VSA_WRITER_OK;
}
