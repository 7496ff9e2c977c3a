/*
 * can_socketcan.c -- SocketCAN transport: PF_CAN, SOCK_RAW, CAN_RAW on an
 * interface by name (spec SYSTEM.md "CAN"). Non-blocking; kernel-side ID filters
 * (CAN_RAW_FILTER); error frames enabled (CAN_RAW_ERR_FILTER = CAN_ERR_MASK) when
 * asked. Own frames are received only with VSA_CAN_OWN_ECHO
 * (CAN_RAW_RECV_OWN_MSGS = 1), told apart by recvmsg's MSG_CONFIRM flag: the
 * kernel sets MSG_CONFIRM on a frame this very socket sent, and MSG_DONTROUTE
 * on every frame any socket of this host sent (Linux
 * Documentation/networking/can.rst, "RAW socket option CAN_RAW_RECV_OWN_MSGS"),
 * so on vcan every peer's frame carries MSG_DONTROUTE too.
 */
#include "can_transport.h"

#include <errno.h>
#include <fcntl.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

static int sc_open(vsa_can *c, const char *ifname, char *err, size_t errlen)
{
    if (!*ifname || strlen(ifname) >= IFNAMSIZ) {
        snprintf(err, errlen, "bad CAN interface name '%s'", ifname);
        return -EINVAL;
    }
    int fd = socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (fd < 0) {
        int e = errno;
        snprintf(err, errlen, "socket(PF_CAN, SOCK_RAW, CAN_RAW): %s%s", strerror(e),
                 e == EAFNOSUPPORT ? " (this kernel has no SocketCAN; use a vcan-capable kernel "
                                     "or the user-space loopback 'loop:NAME')" : "");
        return -e;
    }
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    strcpy(ifr.ifr_name, ifname);
    if (ioctl(fd, SIOCGIFINDEX, &ifr) < 0) {
        int e = errno;
        snprintf(err, errlen, "ioctl(SIOCGIFINDEX, %s): %s", ifname, strerror(e));
        close(fd);
        return -e;
    }
    struct can_filter kf[VSA_CAN_MAX_FILTERS];
    for (size_t i = 0; i < c->nfilters; ++i) {
        /* standard frames only: include EFF and RTR in the mask, expect them clear */
        kf[i].can_id = c->filters[i].id & CAN_SFF_MASK;
        kf[i].can_mask = (c->filters[i].mask & CAN_SFF_MASK) | CAN_EFF_FLAG | CAN_RTR_FLAG;
    }
    if (c->nfilters &&
        setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, kf, (socklen_t)(c->nfilters * sizeof kf[0])) < 0) {
        int e = errno;
        snprintf(err, errlen, "setsockopt(CAN_RAW_FILTER): %s", strerror(e));
        close(fd);
        return -e;
    }
    can_err_mask_t em = c->want_err_frames ? CAN_ERR_MASK : 0;
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &em, sizeof em) < 0) {
        int e = errno;
        snprintf(err, errlen, "setsockopt(CAN_RAW_ERR_FILTER): %s", strerror(e));
        close(fd);
        return -e;
    }
    int own = c->own_echo;
    if (own && setsockopt(fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &own, sizeof own) < 0) {
        int e = errno;
        snprintf(err, errlen, "setsockopt(CAN_RAW_RECV_OWN_MSGS): %s", strerror(e));
        close(fd);
        return -e;
    }
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(fd, (struct sockaddr *)&addr, sizeof addr) < 0) {
        int e = errno;
        snprintf(err, errlen, "bind(%s): %s", ifname, strerror(e));
        close(fd);
        return -e;
    }
    c->fd = fd;
    return 0;
}

static int sc_send(vsa_can *c, const struct can_frame *f)
{
    ssize_t n = write(c->fd, f, sizeof *f);
    if (n == (ssize_t)sizeof *f) return 0;
    if (n < 0) return -errno;
    return -EIO;
}

static int sc_recv(vsa_can *c, struct can_frame *f)
{
    for (;;) {
        struct iovec iov = {f, sizeof *f};
        struct msghdr mh;
        memset(&mh, 0, sizeof mh);
        mh.msg_iov = &iov;
        mh.msg_iovlen = 1;
        ssize_t n = recvmsg(c->fd, &mh, MSG_DONTWAIT);
        if (n == (ssize_t)sizeof *f) return (mh.msg_flags & MSG_CONFIRM) ? 2 : 1;
        if (n < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK) return 0;
            if (errno == EINTR) continue;
            return -errno;
        }
        c->rx_bad++;  /* CAN FD frame or short read: not ours */
    }
}

static void sc_close(vsa_can *c)
{
    if (c->fd >= 0) close(c->fd);
}

const vsa_can_ops vsa_can_socketcan_ops = {"socketcan", sc_open, sc_send, sc_recv, sc_close};
