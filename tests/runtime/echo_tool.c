/*
 * echo_tool -- the transports' own echo (executor/can/can_transport.h,
 * VSA_CAN_OWN_ECHO) on the command line, for tests/runtime/test_transport.py:
 *   echo_tool SPEC order N   send N SYNCs (0x080) and one frame outside the
 *                            filters (0x301) each; after each, print what
 *                            arrives within 100 ms in order, "own ID" / "peer ID"
 *   echo_tool SPEC flood N   send N SYNCs without reading, then print
 *                            "echo_lost=K own=M" (the own queue's overflow)
 * Filters: 0x080 and 0x180..0x1FF. Exit 0, or 1 on a transport error.
 */
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../../executor/can/can_transport.h"

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char **argv)
{
    if (argc != 4) { fprintf(stderr, "usage: echo_tool SPEC order|flood N\n"); return 2; }
    vsa_can c;
    char err[256];
    vsa_can_filter filt[] = {{0x080, 0x7FF}, {0x180, 0x780}};
    if (vsa_can_open(&c, argv[1], filt, 2, VSA_CAN_OWN_ECHO, err, sizeof err) < 0) {
        fprintf(stderr, "echo_tool: %s\n", err);
        return 1;
    }
    int n = atoi(argv[3]);
    struct can_frame sync, other, f;
    memset(&sync, 0, sizeof sync);
    sync.can_id = 0x080;
    memset(&other, 0, sizeof other);
    other.can_id = 0x301;
    other.can_dlc = 4;
    if (!strcmp(argv[2], "order")) {
        for (int i = 0; i < n; ++i) {
            if (vsa_can_send(&c, &sync) || vsa_can_send(&c, &other)) return 1;
            int got = 0;
            double end = now_s() + 0.1;
            while (got < 2 && now_s() < end) {
                struct pollfd p = {c.fd, POLLIN, 0};
                (void)poll(&p, 1, 5);
                int rc;
                while ((rc = vsa_can_recv(&c, &f)) > 0) {
                    printf("%s %03X\n", rc == 2 ? "own" : "peer", f.can_id);
                    got++;
                }
                if (rc < 0) return 1;
            }
            printf("--\n");
        }
    } else {
        for (int i = 0; i < n; ++i)
            if (vsa_can_send(&c, &sync)) return 1;
        int own = 0, rc;
        while ((rc = vsa_can_recv(&c, &f)) > 0) own += rc == 2;
        printf("echo_lost=%llu own=%d\n", (unsigned long long)c.tx_echo_lost, own);
    }
    vsa_can_close(&c);
    return 0;
}
