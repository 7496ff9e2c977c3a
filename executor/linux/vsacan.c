/*
 * vsacan -- dump and send frames on a CAN transport (SocketCAN interface or the
 * user-space loopback "loop:NAME"), in candump's log format, so tests and users
 * can watch the loopback bus like a real one. See executor/linux/README.md.
 */
#include "can_transport.h"

#include <errno.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

static volatile sig_atomic_t stop;
static void on_sig(int s) { (void)s; stop = 1; }

static void usage(FILE *o)
{
    fprintf(o,
"usage: vsacan dump SPEC [--count N] [--duration S]\n"
"       vsacan send SPEC FRAME...\n"
"SPEC is a SocketCAN interface (vcan0) or the user-space loopback bus loop:NAME.\n"
"dump prints frames as candump -L does: (SEC.USEC) SPEC ID#DATA; on a loop bus\n"
"it first says its slot on stderr (a node's number in a sender's losses)\n"
"FRAME is ID#HEXDATA as in cansend: 3 hex digits for a standard ID, 8 for an\n"
"extended one or an error frame (flag 0x20000000).\n"
"examples:\n"
"  vsacan dump loop:bus0 --duration 2 > bus.log\n"
"  vsacan send loop:bus0 123#0011 20000004#0000000000000000\n"
"exit status: 0 ok, 1 runtime error, 2 usage error\n");
}

static int parse_frame(const char *s, struct can_frame *f)
{
    memset(f, 0, sizeof *f);
    const char *h = strchr(s, '#');
    if (!h) return -1;
    size_t idlen = (size_t)(h - s);
    char *end;
    unsigned long id = strtoul(s, &end, 16);
    if (end != h || (idlen != 3 && idlen != 8)) return -1;
    f->can_id = (canid_t)id;
    if (idlen == 8 && !(id & CAN_ERR_FLAG)) f->can_id |= CAN_EFF_FLAG;
    const char *d = h + 1;
    size_t n = strlen(d);
    if (n % 2 || n > 16) return -1;
    for (size_t i = 0; i < n / 2; ++i) {
        unsigned v;
        if (sscanf(d + 2 * i, "%2x", &v) != 1) return -1;
        f->data[i] = (unsigned char)v;
    }
    f->can_dlc = (unsigned char)(n / 2);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc >= 2 && (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h"))) { usage(stdout); return 0; }
    if (argc < 3) { usage(stderr); return 2; }
    const char *cmd = argv[1], *spec = argv[2];
    char err[256];
    vsa_can c;
    if (!strcmp(cmd, "send")) {
        if (argc < 4) { usage(stderr); return 2; }
        int rc = vsa_can_open(&c, spec, NULL, 0, 0, err, sizeof err);
        if (rc < 0) { fprintf(stderr, "vsacan: %s\n", err); return 1; }
        for (int i = 3; i < argc; ++i) {
            struct can_frame f;
            if (parse_frame(argv[i], &f)) { fprintf(stderr, "vsacan: bad frame '%s'\n", argv[i]); return 2; }
            if ((rc = vsa_can_send(&c, &f)) < 0) { fprintf(stderr, "vsacan: send: %s\n", strerror(-rc)); return 1; }
        }
        vsa_can_close(&c);
        return 0;
    }
    if (strcmp(cmd, "dump")) { usage(stderr); return 2; }
    long count = -1;
    double duration = -1;
    for (int i = 3; i < argc; ++i) {
        if (!strcmp(argv[i], "--count") && i + 1 < argc) count = strtol(argv[++i], NULL, 10);
        else if (!strcmp(argv[i], "--duration") && i + 1 < argc) duration = strtod(argv[++i], NULL);
        else { usage(stderr); return 2; }
    }
    int rc = vsa_can_open(&c, spec, NULL, 0, 1, err, sizeof err);
    if (rc < 0) { fprintf(stderr, "vsacan: %s\n", err); return 1; }
    /* the slot names this node in a sender's per-peer losses (vsaexec's peer_lost_slots) */
    if (!strncmp(spec, "loop:", 5)) fprintf(stderr, "vsacan: dump on %s, slot %d\n", spec, c.slot);
    signal(SIGINT, on_sig);
    signal(SIGTERM, on_sig);
    /* line by line on a terminal; into a file or pipe in blocks, so that writing never
     * holds the reading back (a loop-bus node's queue holds only 10 frames) */
    setvbuf(stdout, NULL, isatty(STDOUT_FILENO) ? _IOLBF : _IOFBF, 1 << 16);
    struct timespec t0;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    long n = 0;
    while (!stop && (count < 0 || n < count)) {
        struct timespec t;
        clock_gettime(CLOCK_MONOTONIC, &t);
        double el = (double)(t.tv_sec - t0.tv_sec) + 1e-9 * (double)(t.tv_nsec - t0.tv_nsec);
        if (duration >= 0 && el >= duration) break;
        struct pollfd p = {c.fd, POLLIN, 0};
        int pr = poll(&p, 1, 20);
        if (pr < 0 && errno != EINTR) { perror("vsacan: poll"); return 1; }
        struct can_frame f;
        while ((rc = vsa_can_recv(&c, &f)) == 1) {
            struct timespec rt;
            clock_gettime(CLOCK_REALTIME, &rt);
            if (f.can_id & (CAN_EFF_FLAG | CAN_ERR_FLAG))
                printf("(%lld.%06ld) %s %08X#", (long long)rt.tv_sec, rt.tv_nsec / 1000, spec,
                       f.can_id & (CAN_EFF_MASK | CAN_ERR_FLAG));
            else
                printf("(%lld.%06ld) %s %03X#", (long long)rt.tv_sec, rt.tv_nsec / 1000, spec, f.can_id & CAN_SFF_MASK);
            for (int i = 0; i < f.can_dlc && i < 8; ++i) printf("%02X", f.data[i]);
            printf("\n");
            if (count >= 0 && ++n >= count) break;
        }
        if (rc < 0) { fprintf(stderr, "vsacan: recv: %s\n", strerror(-rc)); return 1; }
    }
    vsa_can_close(&c);
    return 0;
}
