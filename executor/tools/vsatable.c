/*
 * vsatable -- validate, print, dump, compare, plot, build and deploy lookup tables.
 *
 * Spec: SYSTEM.md "Lookup table" (a tool that validates, prints and plots a
 * table, and compares two tables); format: executor/TABLE_FORMAT.md.
 *
 * Every sample the tool prints is what the executor commands: the cursor of
 * executor/core/vsa_interp.h (counts, binary32), converted to rad for people.
 *
 * Exit status: 0 success (validate: the table is valid; diff: within --tolerance
 * when given), 1 invalid table / tables differ / build failed, 2 usage error,
 * 3 I/O error.
 */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "cli_args.h"
#include "file_util.h"
#include "table_writer.h"
#include "vsa_exec.h"
#include "vsa_interp.h"
#include "vsa_ref.h"
#include "vsa_table.h"

#ifndef VSATABLE_PLOT_SCRIPT
#define VSATABLE_PLOT_SCRIPT "executor/tools/plot_table.py"
#endif
#ifndef VSATABLE_PYTHON
#define VSATABLE_PYTHON "python3"
#endif

enum { EXIT_INVALID = 1, EXIT_USAGE = 2, EXIT_IO = 3 };

static const char *prog = "vsatable";

static void usage(FILE *f)
{
    fprintf(f,
            "usage: vsatable COMMAND [OPTIONS] ...\n"
            "\n"
            "commands:\n"
            "  validate TABLE...            exit 0 only if every table is valid; prints the reason otherwise\n"
            "  info TABLE [--vmax V]        human summary: header, channels, knots; with --vmax (rad/s) the\n"
            "                               shortest cycle period the actuators allow\n"
            "  dump --csv [--samples N] TABLE\n"
            "                               CSV u,phi1..phi6,dphi1..dphi6 on a uniform grid of N phases in\n"
            "                               [0,1) (default 1000); dphi is dphi/du in rad per unit phase\n"
            "  dump --knots TABLE           the knots (phase, position and slope per channel, decoded)\n"
            "  diff A B [--tolerance T]     max |A - B| per channel (positions and slopes) on a dense grid;\n"
            "                               with --tolerance exit 1 when any position differs by more\n"
            "  plot TABLE [--out PNG] [--samples N]\n"
            "                               PNG of the six channels and speeds over one cycle (default TABLE.png)\n"
            "  build --csv PATH.csv --out TABLE [--tolerance RAD] [--cost C] [--task-file F]\n"
            "        [--limit phiN=MIN,MAX]...\n"
            "                               write a table from the planner's path.csv (adaptive knots, default\n"
            "                               tolerance 1e-4 rad); prints size and achieved error per channel\n"
            "  deploy TABLE DIR [--name NAME]\n"
            "                               validate TABLE (an invalid one is refused), then install it as\n"
            "                               DIR/NAME (default table.bin) atomically: temporary file, fsync,\n"
            "                               rename, fsync of DIR; a crash at any point leaves DIR/NAME the old\n"
            "                               table or the new one, complete\n"
            "\n"
            "examples:\n"
            "  vsatable build --csv out/path.csv --out out/table.bin --task-file tasks/crank.json\n"
            "  vsatable validate out/table.bin && vsatable info out/table.bin --vmax 3\n"
            "  vsatable dump --csv --samples 200 out/table.bin > samples.csv\n"
            "  vsatable diff old.bin new.bin --tolerance 1e-4\n"
            "  vsatable plot out/table.bin --out out/table.png\n"
            "  vsatable deploy out/table.bin /var/lib/vsa\n"
            "\n"
            "exit status: 0 ok, 1 invalid table / differ / build failed, 2 usage, 3 I/O error\n");
}

/* A table loaded from a file: the buffer stays alive with the view. */
typedef struct {
    uint8_t *buf;
    size_t len;
    vsa_table t;
} loaded;

/* Returns 0, EXIT_INVALID (message printed) or EXIT_IO. */
static int load(const char *path, loaded *L, int quiet)
{
    memset(L, 0, sizeof *L);
    if (vsa_file_read(path, &L->buf, &L->len, (size_t)VSA_TABLE_MAX_FILE_SIZE + 1) != 0) {
        if (errno == EFBIG) {
            fprintf(stderr, "%s: %s: larger than the largest valid table (%u bytes)\n", prog, path,
                    (unsigned)VSA_TABLE_MAX_FILE_SIZE);
            return EXIT_INVALID;
        }
        fprintf(stderr, "%s: %s: %s\n", prog, path, strerror(errno));
        return EXIT_IO;
    }
    vsa_table_diag d;
    vsa_table_status s = vsa_table_open(&L->t, L->buf, L->len, &d);
    if (s != VSA_TABLE_OK) {
        if (!quiet) {
            fprintf(stderr, "%s: %s: invalid table: %s [%s] at byte offset %u", prog, path, vsa_table_strerror(s),
                    vsa_table_status_name(s), (unsigned)d.offset);
            if (d.channel >= 0) fprintf(stderr, ", channel phi%d", d.channel + 1);
            if (d.knot >= 0) fprintf(stderr, ", knot %d", d.knot);
            fprintf(stderr, "\n");
        }
        free(L->buf);
        L->buf = NULL;
        return EXIT_INVALID;
    }
    return 0;
}


/* The executor's command at phase u, in rad and rad per unit phase: the
 * cursor follows u (constant time for increasing u). */
static void sample(vsa_interp_cursor *cur, double u, double p[VSA_NUM_CHANNELS], double d[VSA_NUM_CHANNELS])
{
    int32_t pos[VSA_NUM_CHANNELS];
    float slope[VSA_NUM_CHANNELS];
    vsa_interp_eval(cur, vsa_ref_phase_from_double(u), pos, slope);
    for (int c = 0; c < VSA_NUM_CHANNELS; c++) {
        p[c] = vsa_pos_to_rad(pos[c]);
        d[c] = (double)slope[c] * VSA_RAD_PER_COUNT;
    }
}

/* ---- validate ---------------------------------------------------------- */
static int cmd_validate(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "%s validate: no table given\n", prog);
        return EXIT_USAGE;
    }
    int worst = 0;
    for (int i = 1; i < argc; i++) {
        loaded L;
        int rc = load(argv[i], &L, 0);
        if (rc == 0) {
            printf("%s: valid (%u knots, %u bytes, CRC-32 0x%08x)\n", argv[i], L.t.knot_count, L.t.size, L.t.crc);
            free(L.buf);
        }
        if (rc > worst) worst = rc;
    }
    return worst;
}

/* ---- info -------------------------------------------------------------- */
static int cmd_info(int argc, char **argv)
{
    double vmax = 0.0;
    const char *path = NULL;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--vmax") && i + 1 < argc) {
            if (cli_double(argv[++i], &vmax) || !(vmax > 0)) {
                fprintf(stderr, "%s info: --vmax needs a positive number (rad/s)\n", prog);
                return EXIT_USAGE;
            }
        } else if (!path && argv[i][0] != '-') {
            path = argv[i];
        } else {
            fprintf(stderr, "%s info: unexpected argument '%s'\n", prog, argv[i]);
            return EXIT_USAGE;
        }
    }
    if (!path) {
        fprintf(stderr, "%s info: no table given\n", prog);
        return EXIT_USAGE;
    }
    loaded L;
    int rc = load(path, &L, 0);
    if (rc) return rc;
    const vsa_table *t = &L.t;
    uint32_t minsp = UINT32_MAX, maxsp = 0;
    for (uint32_t i = 0; i < t->knot_count; i++) {
        uint32_t d = vsa_table_segment_length(t, i);
        if (d < minsp) minsp = d;
        if (d > maxsp) maxsp = d;
    }
    printf("table %s\n", path);
    printf("  format version %u, %u bytes, CRC-32 0x%08x\n", t->version, t->size, t->crc);
    printf("  interpolation  periodic C1 cubic Hermite, %u knots (spacing %.3g .. %.3g of a cycle)\n", t->knot_count,
           minsp / 4294967296.0, maxsp / 4294967296.0);
    printf("  tolerance      %.3g rad, achieved max error %.3g rad (as the executor evaluates it)\n", t->tolerance,
           t->max_error);
    printf("  planner cost   %.17g\n", t->cost);
    printf("  task hash      0x%016llx (FNV-1a 64)\n", (unsigned long long)t->task_hash);
    printf("  %-5s %-16s %5s %7s %21s %10s %12s %10s\n", "chan", "meaning", "joint", "winding", "limits [rad]",
           "slope step", "max|dphi/du|", "max error");
    for (int c = 0; c < VSA_NUM_CHANNELS; c++) {
        const vsa_channel_info *ci = &t->ch[c];
        char lim[64];
        snprintf(lim, sizeof lim, "[%.4g, %.4g]", vsa_pos_to_rad(ci->lim_min), vsa_pos_to_rad(ci->lim_max));
        printf("  %-5s %-16s %5u %7d %21s %10.3g %12.5g %10.3g\n", vsa_table_channel_name((unsigned)c),
               ci->kind == VSA_CHANNEL_PRIMARY_ANGLE ? "primary angle" : "VSA actuator", ci->joint, ci->winding, lim,
               ldexp(1.0, ci->slope_shift) * VSA_RAD_PER_COUNT, ci->max_slope * VSA_RAD_PER_COUNT, ci->max_error);
    }
    printf("  units: positions in rad (stored as counts of 2^-20 turn); slopes dphi/du in rad per unit phase\n"
           "         (divide by the period for rad/s)\n");
    if (vmax > 0) {
        int32_t v[VSA_NUM_CHANNELS];
        for (int c = 0; c < VSA_NUM_CHANNELS; c++) v[c] = vsa_pos_from_rad(vmax);
        uint64_t p = vsa_exec_min_period_ns(t, v, 1000000u);
        printf("  shortest period at %.4g rad/s: %.6f s\n", vmax, p * 1e-9);
    }
    free(L.buf);
    return 0;
}

/* ---- dump -------------------------------------------------------------- */
static int cmd_dump(int argc, char **argv)
{
    int csv = 0, knots = 0;
    unsigned long samples = 1000;
    const char *path = NULL;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--csv")) csv = 1;
        else if (!strcmp(argv[i], "--knots")) knots = 1;
        else if (!strcmp(argv[i], "--samples") && i + 1 < argc) {
            if (cli_ulong(argv[++i], 1, 100000000ul, &samples)) {
                fprintf(stderr, "%s dump: --samples needs a count in [1, 1e8]\n", prog);
                return EXIT_USAGE;
            }
        } else if (!path && argv[i][0] != '-') path = argv[i];
        else {
            fprintf(stderr, "%s dump: unexpected argument '%s'\n", prog, argv[i]);
            return EXIT_USAGE;
        }
    }
    if (!path || csv == knots) {
        fprintf(stderr, "%s dump: give a table and one of --csv or --knots\n", prog);
        return EXIT_USAGE;
    }
    loaded L;
    int rc = load(path, &L, 0);
    if (rc) return rc;
    vsa_interp_cursor cur;
    vsa_interp_init(&cur, &L.t, 0u);
    if (csv) {
        printf("u,phi1,phi2,phi3,phi4,phi5,phi6,dphi1,dphi2,dphi3,dphi4,dphi5,dphi6\n");
        for (unsigned long i = 0; i < samples; i++) {
            double u = (double)i / (double)samples, p[6], d[6];
            sample(&cur, u, p, d);
            printf("%.9f", u);
            for (int c = 0; c < 6; c++) printf(",%.10g", p[c]);
            for (int c = 0; c < 6; c++) printf(",%.10g", d[c]);
            printf("\n");
        }
    } else {
        printf("knot,u,phi1,phi2,phi3,phi4,phi5,phi6,dphi1,dphi2,dphi3,dphi4,dphi5,dphi6\n");
        for (uint32_t i = 0; i < L.t.knot_count; i++) {
            printf("%u,%.10f", i, vsa_table_knot_phase(&L.t, i) / 4294967296.0);
            double p[6], m[6];
            for (int c = 0; c < 6; c++) vsa_ref_knot(&L.t, i, (uint32_t)c, &p[c], &m[c]);
            for (int c = 0; c < 6; c++) printf(",%.10g", p[c]);
            for (int c = 0; c < 6; c++) printf(",%.10g", m[c]);
            printf("\n");
        }
    }
    free(L.buf);
    if (fflush(stdout) != 0 || ferror(stdout)) {
        fprintf(stderr, "%s dump: write: %s\n", prog, strerror(errno));
        return EXIT_IO;
    }
    return 0;
}

/* ---- diff -------------------------------------------------------------- */
static int cmd_diff(int argc, char **argv)
{
    const char *pa = NULL, *pb = NULL;
    double tol = -1;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--tolerance") && i + 1 < argc) {
            if (cli_double(argv[++i], &tol) || tol < 0) {
                fprintf(stderr, "%s diff: --tolerance needs a non-negative number (rad)\n", prog);
                return EXIT_USAGE;
            }
        } else if (!pa && argv[i][0] != '-') pa = argv[i];
        else if (!pb && argv[i][0] != '-') pb = argv[i];
        else {
            fprintf(stderr, "%s diff: unexpected argument '%s'\n", prog, argv[i]);
            return EXIT_USAGE;
        }
    }
    if (!pa || !pb) {
        fprintf(stderr, "%s diff: give two tables\n", prog);
        return EXIT_USAGE;
    }
    loaded A, B;
    int rc = load(pa, &A, 0);
    if (rc) return rc;
    rc = load(pb, &B, 0);
    if (rc) {
        free(A.buf);
        return rc;
    }
    double dp[6] = {0}, dm[6] = {0}, at[6] = {0};
    const unsigned N = 100000;
    vsa_interp_cursor ca, cb;
    vsa_interp_init(&ca, &A.t, 0u);
    vsa_interp_init(&cb, &B.t, 0u);
    for (unsigned i = 0; i < N; i++) {
        double u = (double)i / N, a[6], b[6], ma[6], mb[6];
        sample(&ca, u, a, ma);
        sample(&cb, u, b, mb);
        for (int c = 0; c < 6; c++) {
            if (fabs(a[c] - b[c]) > dp[c]) {
                dp[c] = fabs(a[c] - b[c]);
                at[c] = u;
            }
            if (fabs(ma[c] - mb[c]) > dm[c]) dm[c] = fabs(ma[c] - mb[c]);
        }
    }
    printf("diff %s %s (%u phases)\n", pa, pb, N);
    printf("  knots %u vs %u, bytes %u vs %u, cost %.17g vs %.17g, task hash %s\n", A.t.knot_count, B.t.knot_count,
           A.t.size, B.t.size, A.t.cost, B.t.cost, A.t.task_hash == B.t.task_hash ? "equal" : "DIFFERENT");
    double worst = 0;
    for (int c = 0; c < 6; c++) {
        printf("  phi%d: max |dphi| %.3g rad at u = %.5f, max |d(dphi/du)| %.3g rad%s\n", c + 1, dp[c], at[c], dm[c],
               A.t.ch[c].winding != B.t.ch[c].winding ? ", WINDING DIFFERS" : "");
        if (dp[c] > worst) worst = dp[c];
        if (A.t.ch[c].winding != B.t.ch[c].winding) worst = INFINITY;
    }
    printf("  max over channels: %.3g rad\n", worst);
    free(A.buf);
    free(B.buf);
    if (tol >= 0 && !(worst <= tol)) return EXIT_INVALID;
    return 0;
}

/* ---- plot -------------------------------------------------------------- */
static int cmd_plot(int argc, char **argv)
{
    const char *path = NULL, *out = NULL;
    unsigned long samples = 1000;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--out") && i + 1 < argc) out = argv[++i];
        else if (!strcmp(argv[i], "--samples") && i + 1 < argc) {
            if (cli_ulong(argv[++i], 2, 1000000ul, &samples)) {
                fprintf(stderr, "%s plot: --samples needs a count in [2, 1e6]\n", prog);
                return EXIT_USAGE;
            }
        } else if (!path && argv[i][0] != '-') path = argv[i];
        else {
            fprintf(stderr, "%s plot: unexpected argument '%s'\n", prog, argv[i]);
            return EXIT_USAGE;
        }
    }
    if (!path) {
        fprintf(stderr, "%s plot: no table given\n", prog);
        return EXIT_USAGE;
    }
    char outbuf[4096];
    if (!out) {
        snprintf(outbuf, sizeof outbuf, "%s.png", path);
        out = outbuf;
    }
    loaded L;
    int rc = load(path, &L, 0);
    if (rc) return rc;
    char tmpl[] = "/tmp/vsatable-plot-XXXXXX";
    int fd = mkstemp(tmpl);
    if (fd < 0) {
        fprintf(stderr, "%s plot: mkstemp: %s\n", prog, strerror(errno));
        free(L.buf);
        return EXIT_IO;
    }
    FILE *f = fdopen(fd, "w");
    fprintf(f, "u,phi1,phi2,phi3,phi4,phi5,phi6,dphi1,dphi2,dphi3,dphi4,dphi5,dphi6\n");
    vsa_interp_cursor cur;
    vsa_interp_init(&cur, &L.t, 0u);
    for (unsigned long i = 0; i <= samples; i++) {
        double u = (double)i / (double)samples, p[6], d[6];
        sample(&cur, i == samples ? 0.0 : u, p, d);
        fprintf(f, "%.9f", u);
        for (int c = 0; c < 6; c++) fprintf(f, ",%.10g", p[c] + (i == samples ? VSA_TWO_PI * L.t.ch[c].winding : 0.0));
        for (int c = 0; c < 6; c++) fprintf(f, ",%.10g", d[c]);
        fprintf(f, "\n");
    }
    fclose(f);
    /* the knots, for the dots on the plot */
    char knots[] = "/tmp/vsatable-knots-XXXXXX";
    int kfd = mkstemp(knots);
    if (kfd >= 0) {
        FILE *kf = fdopen(kfd, "w");
        for (uint32_t i = 0; i < L.t.knot_count; i++) {
            double p[6];
            for (int c = 0; c < 6; c++) vsa_ref_knot(&L.t, i, (uint32_t)c, &p[c], NULL);
            fprintf(kf, "%.10f", vsa_table_knot_phase(&L.t, i) / 4294967296.0);
            for (int c = 0; c < 6; c++) fprintf(kf, ",%.10g", p[c]);
            fprintf(kf, "\n");
        }
        fclose(kf);
    }
    char title[512];
    snprintf(title, sizeof title, "%s: %u knots, %u bytes, max error %.2g rad", path, L.t.knot_count, L.t.size,
             L.t.max_error);
    free(L.buf);
    const char *py = getenv("VSATABLE_PYTHON");
    if (!py || !*py) py = VSATABLE_PYTHON;
    const char *script = getenv("VSATABLE_PLOT_SCRIPT");
    if (!script || !*script) script = VSATABLE_PLOT_SCRIPT;
    pid_t pid = fork();
    if (pid == 0) {
        execlp(py, py, script, tmpl, knots, out, title, (char *)NULL);
        fprintf(stderr, "%s plot: exec %s: %s\n", prog, py, strerror(errno));
        _exit(127);
    }
    int status = 0;
    if (pid < 0 || waitpid(pid, &status, 0) < 0) {
        fprintf(stderr, "%s plot: fork/wait: %s\n", prog, strerror(errno));
        unlink(tmpl);
        unlink(knots);
        return EXIT_IO;
    }
    unlink(tmpl);
    unlink(knots);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        fprintf(stderr, "%s plot: %s %s failed (status %d)\n", prog, py, script, status);
        return EXIT_IO;
    }
    printf("%s\n", out);
    return 0;
}

/* ---- build ------------------------------------------------------------- */
static int cmd_build(int argc, char **argv)
{
    static const struct option opts[] = {
        {"csv", required_argument, 0, 'c'},       {"out", required_argument, 0, 'o'},
        {"tolerance", required_argument, 0, 't'}, {"cost", required_argument, 0, 'k'},
        {"task-file", required_argument, 0, 'f'}, {"limit", required_argument, 0, 'l'},
        {"help", no_argument, 0, 'h'},            {0, 0, 0, 0},
    };
    const char *csv = NULL, *out = NULL, *task = NULL;
    vsa_writer_params par;
    vsa_writer_params_default(&par);
    optind = 1;
    int o;
    while ((o = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (o) {
        case 'c': csv = optarg; break;
        case 'o': out = optarg; break;
        case 'f': task = optarg; break;
        case 't':
            if (cli_double(optarg, &par.tolerance) || !(par.tolerance > 0) || par.tolerance > 1) {
                fprintf(stderr, "%s build: --tolerance must be in (0, 1] rad\n", prog);
                return EXIT_USAGE;
            }
            break;
        case 'k':
            if (cli_double(optarg, &par.cost)) {
                fprintf(stderr, "%s build: --cost must be a finite number\n", prog);
                return EXIT_USAGE;
            }
            break;
        case 'l': {
            int ch;
            double lo, hi;
            char extra;
            if (sscanf(optarg, "phi%d=%lf,%lf%c", &ch, &lo, &hi, &extra) != 3 || ch < 1 || ch > 6 || !(lo < hi)) {
                fprintf(stderr, "%s build: --limit wants phiN=MIN,MAX with N in 1..6 and MIN < MAX\n", prog);
                return EXIT_USAGE;
            }
            par.pos_min[ch - 1] = lo;
            par.pos_max[ch - 1] = hi;
            break;
        }
        case 'h': usage(stdout); return 0;
        default: return EXIT_USAGE;
        }
    }
    if (!csv || !out || optind != argc) {
        fprintf(stderr, "%s build: needs --csv PATH.csv and --out TABLE (see --help)\n", prog);
        return EXIT_USAGE;
    }
    if (task && vsa_hash_file(task, &par.task_hash) != 0) {
        fprintf(stderr, "%s build: %s: %s\n", prog, task, strerror(errno));
        return EXIT_IO;
    }
    vsa_path p;
    char err[512];
    vsa_writer_status s = vsa_path_csv_read(csv, &p, err, sizeof err);
    if (s != VSA_WRITER_OK) {
        fprintf(stderr, "%s build: %s\n", prog, err);
        return s == VSA_WRITER_ERR_IO ? EXIT_IO : EXIT_INVALID;
    }
    vsa_writer_report rep;
    s = vsa_table_build_file(p.t, p.phi, p.n, &par, out, &rep);
    vsa_path_free(&p);
    if (s != VSA_WRITER_OK) {
        fprintf(stderr, "%s build: %s: %s\n", prog, vsa_writer_strerror(s), rep.message);
        return s == VSA_WRITER_ERR_IO ? EXIT_IO : EXIT_INVALID;
    }
    printf("%s: from %s, tolerance %.3g rad, task hash 0x%016llx\n", out, csv, par.tolerance,
           (unsigned long long)par.task_hash);
    vsa_writer_report_print(&rep, stdout);
    return 0;
}

/* ---- deploy ------------------------------------------------------------ */
/* Installs a validated table under DIR/NAME with vsa_file_write_atomic()
 * (file_util.h): a crash, a kill or a power loss at any point leaves DIR/NAME
 * the old table or the new one, byte for byte. The executor's hot swap
 * (executor/linux/table_store.c, SWAP_TABLE with a path) opens the file by name
 * and reads it to the end through that descriptor; since the name only ever
 * changes by rename(2) from one complete inode to another, the executor reads
 * either the old complete file or the new complete one, never one being
 * written (the temporary file has another name, which it is never given).
 * executor/tools/test_deploy_kill.py kills deploys at every step and checks. */
static int cmd_deploy(int argc, char **argv)
{
    const char *src = NULL, *dir = NULL, *name = "table.bin";
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--name") && i + 1 < argc) name = argv[++i];
        else if (!src && argv[i][0] != '-') src = argv[i];
        else if (!dir && argv[i][0] != '-') dir = argv[i];
        else {
            fprintf(stderr, "%s deploy: unexpected argument '%s'\n", prog, argv[i]);
            return EXIT_USAGE;
        }
    }
    if (!src || !dir || !*name || strchr(name, '/') || !strcmp(name, ".") || !strcmp(name, "..")) {
        fprintf(stderr, "%s deploy: give TABLE DIR [--name NAME] (NAME a file name, without '/')\n", prog);
        return EXIT_USAGE;
    }
    struct stat st;
    if (stat(dir, &st) != 0) {
        fprintf(stderr, "%s deploy: directory %s: %s\n", prog, dir, strerror(errno));
        return EXIT_IO;
    }
    if (!S_ISDIR(st.st_mode)) {
        fprintf(stderr, "%s deploy: %s: not a directory\n", prog, dir);
        return EXIT_IO;
    }
    char dst[4096];
    if ((size_t)snprintf(dst, sizeof dst, "%s/%s", dir, name) >= sizeof dst) {
        fprintf(stderr, "%s deploy: %s/%s: %s\n", prog, dir, name, strerror(ENAMETOOLONG));
        return EXIT_USAGE;
    }
    loaded L;
    int rc = load(src, &L, 0);
    if (rc) {
        fprintf(stderr, "%s deploy: refusing to install %s; %s left as it was\n", prog, src, dst);
        return rc;
    }
    /* write the validated bytes (not a second read of src, which could have changed) */
    int w = vsa_file_write_atomic(dst, L.buf, L.len);
    if (w < 0) {
        fprintf(stderr, "%s deploy: cannot install %s: %s; %s left as it was\n", prog, dst, strerror(errno), dst);
        free(L.buf);
        return EXIT_IO;
    }
    if (w > 0) {
        fprintf(stderr,
                "%s deploy: %s installed, but the fsync of directory %s failed: %s; a power loss now could bring "
                "back the old table (never a partial one)\n",
                prog, dst, dir, strerror(errno));
        free(L.buf);
        return EXIT_IO;
    }
    printf("%s: installed (%u knots, %u bytes, CRC-32 0x%08x)\n", dst, L.t.knot_count, L.t.size, L.t.crc);
    free(L.buf);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        usage(stderr);
        return EXIT_USAGE;
    }
    const char *c = argv[1];
    if (!strcmp(c, "-h") || !strcmp(c, "--help") || !strcmp(c, "help")) {
        usage(stdout);
        return 0;
    }
    if (!strcmp(c, "validate")) return cmd_validate(argc - 1, argv + 1);
    if (!strcmp(c, "info")) return cmd_info(argc - 1, argv + 1);
    if (!strcmp(c, "dump")) return cmd_dump(argc - 1, argv + 1);
    if (!strcmp(c, "diff")) return cmd_diff(argc - 1, argv + 1);
    if (!strcmp(c, "plot")) return cmd_plot(argc - 1, argv + 1);
    if (!strcmp(c, "build")) return cmd_build(argc - 1, argv + 1);
    if (!strcmp(c, "deploy")) return cmd_deploy(argc - 1, argv + 1);
    fprintf(stderr, "%s: unknown command '%s'\n", prog, c);
    usage(stderr);
    return EXIT_USAGE;
}
