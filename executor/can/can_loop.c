/*
 * can_loop.c -- user-space loopback CAN bus "loop:NAME" for host tests and
 * benches where the kernel has no SocketCAN (never instead of the vcan tests).
 *
 * A bus is a set of up to VSA_CAN_LOOP_SLOTS unix datagram sockets in the
 * Linux abstract namespace, addresses "\0vsacan/NAME/SS" (SS = 00..15). A node
 * binds the first free slot (the kernel frees it when the process dies, so
 * nothing is left behind) and sends each frame as one datagram holding a Linux
 * `struct can_frame` (16 bytes, same layout as CAN_RAW) to every other slot.
 * Slots that refuse (no node there) are re-probed every 50 ms, so a node that
 * joins late receives frames within 50 ms. Filters and error-frame selection are
 * applied on receive, with CAN_RAW's semantics. Abstract sockets belong to the
 * network namespace: all nodes of a bus must run in the same one.
 * Error frames can be injected by any node (`vsacan send loop:NAME 20000004#...`).
 * With VSA_CAN_OWN_ECHO a sent frame that passes the sender's filters also goes
 * to the sender's own slot, first (so it precedes anything a peer sends in
 * reaction), and is told apart on receive by its source address; when the
 * sender's own queue is full the echo is lost and counted (tx_echo_lost).
 */
#include "can_transport.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#define PROBE_NS 50000000LL

static socklen_t slot_addr(const char *name, int slot, struct sockaddr_un *a)
{
    memset(a, 0, sizeof *a);
    a->sun_family = AF_UNIX;
    int n = snprintf(a->sun_path + 1, sizeof a->sun_path - 1, "vsacan/%s/%02d", name, slot);
    return (socklen_t)(offsetof(struct sockaddr_un, sun_path) + 1 + (size_t)n);
}

static int64_t now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static int loop_open(vsa_can *c, const char *name, char *err, size_t errlen)
{
    size_t len = strlen(name);
    if (len == 0 || len > VSA_CAN_LOOP_NAME_MAX) {
        snprintf(err, errlen, "loop bus name must have 1..%d characters", VSA_CAN_LOOP_NAME_MAX);
        return -EINVAL;
    }
    for (size_t i = 0; i < len; ++i) {
        char ch = name[i];
        if (!((ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') ||
              ch == '_' || ch == '-' || ch == '.')) {
            snprintf(err, errlen, "loop bus name '%s': only [A-Za-z0-9_.-]", name);
            return -EINVAL;
        }
    }
    int fd = socket(AF_UNIX, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (fd < 0) {
        int e = errno;
        snprintf(err, errlen, "socket(AF_UNIX, SOCK_DGRAM): %s", strerror(e));
        return -e;
    }
    int rcv = 1 << 20;
    (void)setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcv, sizeof rcv);
    for (int s = 0; s < VSA_CAN_LOOP_SLOTS; ++s) {
        struct sockaddr_un a;
        socklen_t al = slot_addr(name, s, &a);
        if (bind(fd, (struct sockaddr *)&a, al) == 0) {
            c->fd = fd;
            c->slot = s;
            strcpy(c->loop_name, name);
            c->peers_alive = ~0u;  /* try everyone on the first send */
            c->last_probe_ns = now_ns();
            return 0;
        }
        if (errno != EADDRINUSE) {
            int e = errno;
            snprintf(err, errlen, "bind(loop:%s slot %d): %s", name, s, strerror(e));
            close(fd);
            return -e;
        }
    }
    snprintf(err, errlen, "loop:%s is full (%d nodes)", name, VSA_CAN_LOOP_SLOTS);
    close(fd);
    return -EADDRINUSE;
}

static int loop_send(vsa_can *c, const struct can_frame *f)
{
    if (c->own_echo && vsa_can_filter_pass(c, f)) {
        struct sockaddr_un a;
        socklen_t al = slot_addr(c->loop_name, c->slot, &a);
        if (sendto(c->fd, f, sizeof *f, MSG_DONTWAIT | MSG_NOSIGNAL, (struct sockaddr *)&a, al) != (ssize_t)sizeof *f)
            c->tx_echo_lost++;
    }
    int64_t t = now_ns();
    uint32_t try_mask = c->peers_alive;
    if (t - c->last_probe_ns >= PROBE_NS) { try_mask = ~0u; c->last_probe_ns = t; }
    for (int s = 0; s < VSA_CAN_LOOP_SLOTS; ++s) {
        if (s == c->slot || !(try_mask & (1u << s))) continue;
        struct sockaddr_un a;
        socklen_t al = slot_addr(c->loop_name, s, &a);
        ssize_t n = sendto(c->fd, f, sizeof *f, MSG_DONTWAIT | MSG_NOSIGNAL, (struct sockaddr *)&a, al);
        if (n == (ssize_t)sizeof *f) { c->peers_alive |= 1u << s; continue; }
        if (errno == ECONNREFUSED || errno == ENOENT) c->peers_alive &= ~(1u << s);
        else if (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS) c->tx_peer_full[s]++;
        else return -errno;
    }
    return 0;
}

static int loop_recv(vsa_can *c, struct can_frame *f)
{
    for (;;) {
        struct sockaddr_un from;
        socklen_t fl = sizeof from;
        ssize_t n = recvfrom(c->fd, f, sizeof *f, MSG_DONTWAIT | MSG_TRUNC, (struct sockaddr *)&from, &fl);
        if (n < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK) return 0;
            if (errno == EINTR) continue;
            return -errno;
        }
        if (n != (ssize_t)sizeof *f || f->can_dlc > 8) { c->rx_bad++; continue; }
        if (!vsa_can_filter_pass(c, f)) { c->rx_filtered++; continue; }
        if (c->own_echo) {
            struct sockaddr_un me;
            socklen_t ml = slot_addr(c->loop_name, c->slot, &me);
            if (fl == ml && !memcmp(&from, &me, ml)) return 2;
        }
        return 1;
    }
}

static void loop_close(vsa_can *c)
{
    if (c->fd >= 0) close(c->fd);
}

const vsa_can_ops vsa_can_loop_ops = {"loop", loop_open, loop_send, loop_recv, loop_close};
