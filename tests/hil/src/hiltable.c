/*
 * hiltable: the HIL tests' table maker and sampler, on the project's table
 * writer (executor/host/table_writer.h) and core evaluator
 * (executor/core/vsa_interp.h). Stands in for `vsatable build/validate/dump`
 * (executor/tools) until that tool exists; same library underneath.
 *
 * Usage:
 *   hiltable build IN.csv OUT.bin     path CSV -> table (writer defaults)
 *   hiltable validate T.bin           exit 0 if the table opens, 1 with the reason
 *   hiltable dump T.bin [N]           N (default 2000) phases u = i/N as CSV
 *                                     u,phi1..phi6,dphi1..dphi6 (rad, rad per unit phase)
 * Examples:
 *   hiltable build nominal.csv nominal.bin && hiltable dump nominal.bin 4000 > n.csv
 * Exit status: 0 ok, 1 refused or failed (message on stderr), 2 usage.
 */
#include "table_writer.h"
#include "vsa_interp.h"
#include "vsa_table.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int usage(void)
{
    fprintf(stderr, "usage: hiltable build IN.csv OUT.bin | validate T.bin | dump T.bin [N]\n"
                    "example: hiltable build nominal.csv nominal.bin && hiltable dump nominal.bin 4000\n");
    return 2;
}

static unsigned char buf[VSA_TABLE_MAX_FILE_SIZE + 1];

static int open_table(const char *path, vsa_table *t)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        perror(path);
        return 1;
    }
    size_t n = fread(buf, 1, sizeof buf, f);
    fclose(f);
    vsa_table_status s = vsa_table_open(t, buf, n, NULL);
    if (s != VSA_TABLE_OK) {
        fprintf(stderr, "hiltable: %s: %s (%s)\n", path, vsa_table_strerror(s), vsa_table_status_name(s));
        return 1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 3)
        return usage();
    if (!strcmp(argv[1], "build") && argc == 4) {
        vsa_path p;
        char err[256];
        vsa_writer_status s = vsa_path_csv_read(argv[2], &p, err, sizeof err);
        if (s != VSA_WRITER_OK) {
            fprintf(stderr, "hiltable: %s: %s\n", argv[2], err);
            return 1;
        }
        vsa_writer_params par;
        vsa_writer_params_default(&par);
        vsa_writer_report rep;
        s = vsa_table_build_file(p.t, p.phi, p.n, &par, argv[3], &rep);
        vsa_path_free(&p);
        if (s != VSA_WRITER_OK) {
            fprintf(stderr, "hiltable: %s: %s\n", vsa_writer_strerror(s), rep.message);
            return 1;
        }
        printf("hiltable: %s: %zu bytes, %u knots\n", argv[3], rep.size_bytes, rep.knot_count);
        return 0;
    }
    vsa_table t;
    if (!strcmp(argv[1], "validate") && argc == 3) {
        if (open_table(argv[2], &t))
            return 1;
        printf("hiltable: %s: ok, CRC 0x%08x\n", argv[2], (unsigned)t.crc);
        return 0;
    }
    if (!strcmp(argv[1], "dump") && (argc == 3 || argc == 4)) {
        long n = argc == 4 ? strtol(argv[3], NULL, 10) : 2000;
        if (n < 2 || n > 10000000)
            return usage();
        if (open_table(argv[2], &t))
            return 1;
        printf("u,phi1,phi2,phi3,phi4,phi5,phi6,dphi1,dphi2,dphi3,dphi4,dphi5,dphi6\n");
        for (long i = 0; i < n; ++i) {
            double u = (double)i / (double)n, pos[VSA_NUM_CHANNELS], d[VSA_NUM_CHANNELS];
            vsa_table_eval(&t, u, pos, d);
            printf("%.9f", u);
            for (int c = 0; c < VSA_NUM_CHANNELS; ++c)
                printf(",%.9f", pos[c]);
            for (int c = 0; c < VSA_NUM_CHANNELS; ++c)
                printf(",%.9f", d[c]);
            printf("\n");
        }
        return 0;
    }
    return usage();
}
