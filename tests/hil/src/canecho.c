/*
 * canecho: the project's SocketCAN transport (executor/can/can_transport.h) on a
 * real interface, for the harness self-test (tests/hil/README.md).
 *
 * Two endpoints of vsa_can_open() on one interface, as vsaexec and vsafw use
 * them: M (the master's: filters 0x080 and 0x180..0x1FF, VSA_CAN_OWN_ECHO) and
 * D (a drive's: no filters, no echo). COUNT rounds of: M sends SYNC 0x080 and
 * 0x301 (outside M's filters), D answers with 0x181. Each endpoint must get
 * exactly this, in this order:
 *   D: 0x080 and 0x301 from the peer (recv 1), never a frame flagged own (2);
 *   M: its own 0x080 flagged own (2), then 0x181 from the peer (1); no 0x301.
 * A frame another socket of the same host sent is a peer's, not an own echo:
 * the transport must tell them apart (MSG_CONFIRM, not MSG_DONTROUTE, which
 * the kernel sets on every locally sent frame).
 *
 * Usage:   canecho IFACE COUNT
 * Prints one line:
 *   canecho: iface=vcan0 rounds=N d_peer=N d_own=N m_own=N m_peer=N extra=N wrong=N
 * and exits 0 when every round was as above, 1 when not (the first wrong frame
 * on stderr), 2 on a usage error or a transport error. Statically linked.
 */
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../../../executor/can/can_transport.h"

typedef struct { int rc; canid_t id; } got;

/* Waits up to 1 s for one frame on c: its recv code (1 peer, 2 own) and id; rc 0 on timeout, < 0 on error. */
static got next(vsa_can *c)
{
    struct can_frame f;
    got g = {0, 0};
    for (int k = 0; k < 200; ++k) {
        int rc = vsa_can_recv(c, &f);
        if (rc != 0) {
            g.rc = rc;
            g.id = f.can_id;
            return g;
        }
        struct pollfd p = {c->fd, POLLIN, 0};
        (void)poll(&p, 1, 5);
    }
    return g;
}

static int wrong_n;
static void expect(const char *who, int round, got g, int rc, canid_t id)
{
    if (g.rc == rc && g.id == id) return;
    if (!wrong_n++)
        fprintf(stderr, "canecho: round %d, %s: got recv %d id 0x%03X, expected recv %d id 0x%03X\n", round, who,
                g.rc, (unsigned)g.id, rc, (unsigned)id);
}

int main(int argc, char **argv)
{
    if (argc != 3 || atoi(argv[2]) <= 0) {
        fprintf(stderr, "usage: canecho IFACE COUNT\n");
        return 2;
    }
    int n = atoi(argv[2]);
    char err[256];
    vsa_can m, d;
    vsa_can_filter filt[] = {{0x080, 0x7FF}, {0x180, 0x780}};
    if (vsa_can_open(&m, argv[1], filt, 2, VSA_CAN_OWN_ECHO, err, sizeof err) < 0 ||
        vsa_can_open(&d, argv[1], NULL, 0, 0, err, sizeof err) < 0) {
        fprintf(stderr, "canecho: %s\n", err);
        return 2;
    }
    struct can_frame sync = {.can_id = 0x080}, other = {.can_id = 0x301, .can_dlc = 4}, tpdo = {.can_id = 0x181, .can_dlc = 8};
    long d_peer = 0, d_own = 0, m_own = 0, m_peer = 0, extra = 0;
    for (int i = 0; i < n; ++i) {
        if (vsa_can_send(&m, &sync) || vsa_can_send(&m, &other)) {
            fprintf(stderr, "canecho: send failed\n");
            return 2;
        }
        got a = next(&d), b = next(&d);
        d_peer += (a.rc == 1) + (b.rc == 1);
        d_own += (a.rc == 2) + (b.rc == 2);
        expect("drive endpoint", i, a, 1, 0x080);
        expect("drive endpoint", i, b, 1, 0x301);
        if (vsa_can_send(&d, &tpdo)) {
            fprintf(stderr, "canecho: send failed\n");
            return 2;
        }
        got e = next(&m), p = next(&m);
        m_own += (e.rc == 2) + (p.rc == 2);
        m_peer += (e.rc == 1) + (p.rc == 1);
        expect("master endpoint", i, e, 2, 0x080);
        expect("master endpoint", i, p, 1, 0x181);
        struct can_frame f;
        int rc = vsa_can_recv(&m, &f);   /* the 0x301 echo must not come: outside M's filters */
        if (rc > 0) {
            extra++;
            expect("master endpoint (nothing more)", i, (got){rc, f.can_id}, 0, 0);
        }
        rc = vsa_can_recv(&d, &f);       /* D has no echo of its own 0x181 */
        if (rc > 0) {
            extra++;
            expect("drive endpoint (nothing more)", i, (got){rc, f.can_id}, 0, 0);
        }
    }
    printf("canecho: iface=%s rounds=%d d_peer=%ld d_own=%ld m_own=%ld m_peer=%ld extra=%ld wrong=%d\n",
           argv[1], n, d_peer, d_own, m_own, m_peer, extra, wrong_n);
    vsa_can_close(&m);
    vsa_can_close(&d);
    return wrong_n ? 1 : 0;
}
