/* mktable -- test helper: path CSV -> table with the project's writer
 * (executor/host/table_writer.h), so the runtime tests do not depend on the
 * vsatable CLI. usage: mktable IN.csv OUT.bin */
#include "table_writer.h"

#include <stdio.h>

int main(int argc, char **argv)
{
    if (argc != 3) { fprintf(stderr, "usage: mktable IN.csv OUT.bin\n"); return 2; }
    vsa_path p;
    char err[256];
    vsa_writer_status s = vsa_path_csv_read(argv[1], &p, err, sizeof err);
    if (s != VSA_WRITER_OK) { fprintf(stderr, "mktable: %s: %s\n", argv[1], err); return 1; }
    vsa_writer_params par;
    vsa_writer_params_default(&par);
    vsa_writer_report rep;
    s = vsa_table_build_file(p.t, p.phi, p.n, &par, argv[2], &rep);
    vsa_path_free(&p);
    if (s != VSA_WRITER_OK) { fprintf(stderr, "mktable: %s: %s\n", vsa_writer_strerror(s), rep.message); return 1; }
    printf("%zu bytes %u knots\n", rep.size_bytes, rep.knot_count);
    return 0;
}
