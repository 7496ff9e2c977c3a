/*
 * canpingpong: the harness self-test's frame mover (tests/hil/README.md).
 *
 * Opens two CAN_RAW sockets on one interface (normally vcan0), sends COUNT
 * classic frames from the first, each carrying its sequence number, and reads
 * every one back on the second, checking identifier, length and payload. It
 * proves that the kernel the tests run on has working SocketCAN and vcan.
 *
 * Usage:   canpingpong IFACE COUNT [CAN_ID_HEX]
 * Example: canpingpong vcan0 10000 7f0
 *
 * Prints one line:
 *   canpingpong: iface=vcan0 sent=N received=N mismatched=M lost=L own_echo=E
 * and exits 0 when all frames came back intact, 1 when any did not, 2 on a
 * usage error or a failed system call (named on stderr, as perror does).
 * Statically linked (gcc -static) so it runs in the harness's initramfs.
 */
#include <errno.h>
#include <net/if.h>
#include <poll.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/raw.h>

static int open_bound(const char *iface)
{
    int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s < 0) {
        perror("canpingpong: socket(PF_CAN, SOCK_RAW, CAN_RAW)");
        return -1;
    }
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    strncpy(ifr.ifr_name, iface, IFNAMSIZ - 1);
    if (ioctl(s, SIOCGIFINDEX, &ifr) < 0) {
        perror("canpingpong: ioctl(SIOCGIFINDEX)");
        close(s);
        return -1;
    }
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(s, (struct sockaddr *)&addr, sizeof addr) < 0) {
        perror("canpingpong: bind");
        close(s);
        return -1;
    }
    return s;
}

/* Waits up to timeout_ms for a frame on s; returns 1 with *f filled, 0 on timeout, -1 on error. */
static int recv_frame(int s, struct can_frame *f, int timeout_ms)
{
    struct pollfd p = { .fd = s, .events = POLLIN, .revents = 0 };
    int r = poll(&p, 1, timeout_ms);
    if (r < 0) {
        perror("canpingpong: poll");
        return -1;
    }
    if (r == 0)
        return 0;
    ssize_t n = read(s, f, sizeof *f);
    if (n != (ssize_t)sizeof *f) {
        perror("canpingpong: read");
        return -1;
    }
    return 1;
}

int main(int argc, char **argv)
{
    if (argc < 3 || argc > 4) {
        fprintf(stderr, "usage: canpingpong IFACE COUNT [CAN_ID_HEX]\n"
                        "example: canpingpong vcan0 10000 7f0\n");
        return 2;
    }
    const char *iface = argv[1];
    long count = strtol(argv[2], NULL, 10);
    unsigned long id = argc == 4 ? strtoul(argv[3], NULL, 16) : 0x7f0UL;
    if (count <= 0 || id > CAN_SFF_MASK) {
        fprintf(stderr, "canpingpong: COUNT must be > 0 and CAN_ID an 11-bit hex id\n");
        return 2;
    }

    int tx = open_bound(iface);
    int rx = open_bound(iface);
    if (tx < 0 || rx < 0)
        return 2;
    struct can_filter flt = { .can_id = (canid_t)id, .can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG };
    if (setsockopt(rx, SOL_CAN_RAW, CAN_RAW_FILTER, &flt, sizeof flt) < 0 ||
        setsockopt(tx, SOL_CAN_RAW, CAN_RAW_FILTER, &flt, sizeof flt) < 0) {
        perror("canpingpong: setsockopt(CAN_RAW_FILTER)");
        return 2;
    }

    long received = 0, mismatched = 0, lost = 0, own_echo = 0;
    for (long i = 0; i < count; ++i) {
        struct can_frame f;
        memset(&f, 0, sizeof f);
        f.can_id = (canid_t)id;
        f.can_dlc = 8;
        uint32_t seq = (uint32_t)i;
        memcpy(f.data, &seq, sizeof seq);
        f.data[4] = 0xa5;
        f.data[5] = (uint8_t)(seq * 7u);
        f.data[6] = 0x5a;
        f.data[7] = (uint8_t)~seq;
        for (;;) {
            if (write(tx, &f, sizeof f) == (ssize_t)sizeof f)
                break;
            if (errno != ENOBUFS) {
                perror("canpingpong: write");
                return 2;
            }
            usleep(100);
        }
        struct can_frame g;
        int r = recv_frame(rx, &g, 1000);
        if (r < 0)
            return 2;
        if (r == 0) {
            ++lost;
            continue;
        }
        ++received;
        if (g.can_id != f.can_id || g.can_dlc != f.can_dlc || memcmp(g.data, f.data, 8) != 0)
            ++mismatched;
        /* The sender must not see its own frame (CAN_RAW_RECV_OWN_MSGS is off by default). */
        struct can_frame h;
        if (recv_frame(tx, &h, 0) == 1)
            ++own_echo;
    }
    printf("canpingpong: iface=%s sent=%ld received=%ld mismatched=%ld lost=%ld own_echo=%ld\n",
           iface, count, received, mismatched, lost, own_echo);
    close(tx);
    close(rx);
    return (received == count && mismatched == 0 && lost == 0 && own_echo == 0) ? 0 : 1;
}
