/*
 * insn_count.c -- a QEMU TCG plugin that counts executed guest instructions
 * exactly between markers the firmware calls (executor/m4/README.md,
 * "Counting instructions").
 *
 * Debian's qemu-system-arm accepts -plugin but ships no plugin header: the few
 * declarations below are written from the documented plugin API (QEMU's
 * docs/devel/tcg-plugins, API version 1 as in QEMU 7.2); nothing of QEMU is
 * included or copied.
 *
 * Every instruction adds one to a counter (an inline operation, no call). The
 * firmware marks a region by calling two of its marker functions, which the
 * linker puts 4 bytes apart from `vsa_m4_marks` (executor/m4/marks.S): marker
 * 2r begins region r, marker 2r + 1 ends it. At the first instruction of each
 * marker the plugin reads the counter, so a region's count is the number of
 * instructions between the two markers plus a constant overhead (the calls and
 * returns), which the firmware measures with an empty region and subtracts;
 * a region of exactly 1000 instructions checks the whole chain.
 *
 * Arguments: base=ADDRESS (of vsa_m4_marks, hex or decimal), out=FILE (the
 * statistics, one line per region used: "region R n N min A max B sum S").
 * Optional, for finding where a region's instructions go: prof=FILE and
 * prof_region=R write, for every instruction address executed while region R
 * was open, "pc ADDRESS n N" (a callback per instruction: slower, so off
 * unless asked; m4_check.py profile maps the addresses to functions).
 */
#include <inttypes.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- the documented plugin API, the parts used here ---------------------- */
typedef uint64_t qemu_plugin_id_t;
struct qemu_plugin_tb;
struct qemu_plugin_insn;
struct qemu_info_t; /* passed to qemu_plugin_install; not read here */
enum qemu_plugin_cb_flags { QEMU_PLUGIN_CB_NO_REGS, QEMU_PLUGIN_CB_R_REGS, QEMU_PLUGIN_CB_RW_REGS };
enum qemu_plugin_op { QEMU_PLUGIN_INLINE_ADD_U64 };
typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t id, struct qemu_plugin_tb *tb);
typedef void (*qemu_plugin_vcpu_udata_cb_t)(unsigned int vcpu_index, void *userdata);
typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t id, void *userdata);
void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t id, qemu_plugin_vcpu_tb_trans_cb_t cb);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *tb);
struct qemu_plugin_insn *qemu_plugin_tb_get_insn(const struct qemu_plugin_tb *tb, size_t idx);
uint64_t qemu_plugin_insn_vaddr(const struct qemu_plugin_insn *insn);
void qemu_plugin_register_vcpu_insn_exec_inline(struct qemu_plugin_insn *insn, enum qemu_plugin_op op, void *ptr,
                                                uint64_t imm);
void qemu_plugin_register_vcpu_insn_exec_cb(struct qemu_plugin_insn *insn, qemu_plugin_vcpu_udata_cb_t cb,
                                            enum qemu_plugin_cb_flags flags, void *userdata);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t id, qemu_plugin_udata_cb_t cb, void *userdata);
#define QEMU_PLUGIN_EXPORT __attribute__((visibility("default")))
QEMU_PLUGIN_EXPORT int qemu_plugin_version = 1;
QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const struct qemu_info_t *info, int argc, char **argv);
/* -------------------------------------------------------------------------- */

#define MARKS 64 /* marker functions: 32 regions */

static uint64_t icount;     /* instructions executed (inline adds) */
static uint64_t base;       /* address of marker 0 */
static char out_path[4096];
static char prof_path[4096];
static unsigned prof_region;     /* the region profiled, when prof_path is set */
static int prof_open;            /* that region is open */
#define PROF_SPAN (1u << 20)     /* code addresses profiled: [0, 1 MiB), by halfword */
static uint64_t *prof_hits;
static struct {
    uint64_t start, n, min, max, sum;
    int open;
} region[MARKS / 2];

static void on_mark(unsigned int vcpu, void *userdata)
{
    (void)vcpu;
    const unsigned m = (unsigned)(uintptr_t)userdata, r = m / 2u;
    if (prof_hits != NULL && r == prof_region) prof_open = (m % 2u == 0u);
    if (m % 2u == 0u) {
        region[r].start = icount;
        region[r].open = 1;
        return;
    }
    if (!region[r].open) return;
    const uint64_t d = icount - region[r].start;
    region[r].open = 0;
    if (region[r].n == 0 || d < region[r].min) region[r].min = d;
    if (d > region[r].max) region[r].max = d;
    region[r].sum += d;
    region[r].n++;
}

static void on_insn(unsigned int vcpu, void *userdata)
{
    (void)vcpu;
    if (prof_open) (*(uint64_t *)userdata)++;
}

static void on_tb(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    (void)id;
    const size_t n = qemu_plugin_tb_n_insns(tb);
    for (size_t i = 0; i < n; i++) {
        struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64, &icount, 1);
        const uint64_t a = qemu_plugin_insn_vaddr(insn);
        if (prof_hits != NULL && a < PROF_SPAN)
            qemu_plugin_register_vcpu_insn_exec_cb(insn, on_insn, QEMU_PLUGIN_CB_NO_REGS, &prof_hits[a / 2u]);
        if (a >= base && a < base + 4u * MARKS && (a - base) % 4u == 0u)
            qemu_plugin_register_vcpu_insn_exec_cb(insn, on_mark, QEMU_PLUGIN_CB_NO_REGS,
                                                   (void *)(uintptr_t)((a - base) / 4u));
    }
}

static void on_exit_(qemu_plugin_id_t id, void *userdata)
{
    (void)id;
    (void)userdata;
    FILE *f = fopen(out_path, "w");
    if (f == NULL) {
        perror(out_path);
        return;
    }
    fprintf(f, "total %" PRIu64 "\n", icount);
    for (unsigned r = 0; r < MARKS / 2; r++)
        if (region[r].n > 0)
            fprintf(f, "region %u n %" PRIu64 " min %" PRIu64 " max %" PRIu64 " sum %" PRIu64 "\n", r, region[r].n,
                    region[r].min, region[r].max, region[r].sum);
    fclose(f);
    if (prof_hits == NULL) return;
    f = fopen(prof_path, "w");
    if (f == NULL) {
        perror(prof_path);
        return;
    }
    for (uint64_t i = 0; i < PROF_SPAN / 2u; i++)
        if (prof_hits[i] != 0u) fprintf(f, "pc 0x%" PRIx64 " n %" PRIu64 "\n", 2u * i, prof_hits[i]);
    fclose(f);
}

QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const struct qemu_info_t *info, int argc, char **argv)
{
    (void)info;
    int have_base = 0;
    for (int i = 0; i < argc; i++) {
        if (strncmp(argv[i], "base=", 5) == 0) {
            char *end;
            base = strtoull(argv[i] + 5, &end, 0);
            have_base = (*end == '\0');
        } else if (strncmp(argv[i], "out=", 4) == 0 && strlen(argv[i] + 4) < sizeof out_path) {
            strcpy(out_path, argv[i] + 4);
        } else if (strncmp(argv[i], "prof=", 5) == 0 && strlen(argv[i] + 5) < sizeof prof_path) {
            strcpy(prof_path, argv[i] + 5);
        } else if (strncmp(argv[i], "prof_region=", 12) == 0) {
            prof_region = (unsigned)strtoul(argv[i] + 12, NULL, 0) % (MARKS / 2u);
        } else {
            fprintf(stderr, "insn_count: unknown argument '%s' (base=ADDRESS out=FILE [prof=FILE prof_region=R])\n",
                    argv[i]);
            return -1;
        }
    }
    if (!have_base || out_path[0] == '\0') {
        fprintf(stderr, "insn_count: needs base=ADDRESS and out=FILE\n");
        return -1;
    }
    if (prof_path[0] != '\0') {
        prof_hits = calloc(PROF_SPAN / 2u, sizeof *prof_hits);
        if (prof_hits == NULL) {
            fprintf(stderr, "insn_count: no memory for the profile\n");
            return -1;
        }
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_tb);
    qemu_plugin_register_atexit_cb(id, on_exit_, NULL);
    return 0;
}
