/*
 * can_transport.h -- CAN transports for the Linux runtime (vsaexec, vsafw, vsacan).
 *
 * Like LCM's providers, each transport sits behind a small table of function
 * pointers, one file each:
 *   can_socketcan.c  "IFACE"       SocketCAN PF_CAN/CAN_RAW on a real or vcan
 *                                  interface (`can0`, `vcan0`)
 *   can_loop.c       "loop:NAME"   user-space loopback bus for host tests and
 *                                  benches: unix datagram sockets in the abstract
 *                                  namespace, same frame format (struct can_frame)
 * Both deliver a frame to every other node on the bus and not to the sender
 * (CAN_RAW's default), apply the same ID/mask filters, and are non-blocking.
 * Opened with VSA_CAN_OWN_ECHO, the sender also receives its own frames that
 * pass its filters, flagged as its own (recv returns 2), in the order of the
 * bus: after every frame that reached it before, before anything another node
 * sends in reaction (CAN_RAW_RECV_OWN_MSGS; the loop bus delivers the echo to
 * the sender first). The CANopen master numbers its feedback by it
 * (executor/canopen/co_master.h).
 *
 * Thread safety: a vsa_can belongs to one thread at a time; send and recv may be
 * called from different threads only for socketcan (the loop transport's peer
 * table is updated by send). No allocation after vsa_can_open.
 */
#ifndef VSA_CAN_TRANSPORT_H
#define VSA_CAN_TRANSPORT_H

#include <linux/can.h>
#include <stddef.h>
#include <stdint.h>

#define VSA_CAN_MAX_FILTERS 16
#define VSA_CAN_LOOP_SLOTS 16
#define VSA_CAN_LOOP_NAME_MAX 40

typedef struct {
    uint32_t id;    /* 11-bit ID to accept ... */
    uint32_t mask;  /* ... where (frame.id & mask) == (id & mask); standard frames only */
} vsa_can_filter;

typedef struct vsa_can vsa_can;

typedef struct {
    const char *name;   /* "socketcan", "loop" */
    /* Open `arg` (the spec without the transport prefix). Returns 0 or -errno and
     * writes a message naming the failing call into err. */
    int (*open)(vsa_can *c, const char *arg, char *err, size_t errlen);
    /* Send one frame without blocking. 0 on success, -EAGAIN/-ENOBUFS when the TX
     * queue is full (frame dropped), other -errno on failure. */
    int (*send)(vsa_can *c, const struct can_frame *f);
    /* Receive one frame without blocking: 1 and *f filled (another node's frame),
     * 2 (our own frame echoed, VSA_CAN_OWN_ECHO only), 0 when none is waiting,
     * -errno on error. Error frames (can_id & CAN_ERR_FLAG) are delivered as frames. */
    int (*recv)(vsa_can *c, struct can_frame *f);
    void (*close)(vsa_can *c);
} vsa_can_ops;

struct vsa_can {
    const vsa_can_ops *ops;
    int fd;                         /* pollable for input */
    char spec[64];                  /* as given to vsa_can_open */
    vsa_can_filter filters[VSA_CAN_MAX_FILTERS];
    size_t nfilters;
    int want_err_frames;
    int own_echo;                   /* VSA_CAN_OWN_ECHO was given */
    /* loop transport */
    int slot;
    uint32_t peers_alive;           /* bit per slot */
    int64_t last_probe_ns;
    char loop_name[VSA_CAN_LOOP_NAME_MAX + 1];
    /* counters (only go up) */
    uint64_t rx_filtered;           /* frames received but dropped by the user-space filter */
    uint64_t rx_bad;                /* datagrams that are not one can_frame */
    uint64_t tx_peer_full[VSA_CAN_LOOP_SLOTS];  /* loop: per peer's slot, its queue was full, frame lost for it */
    uint64_t tx_echo_lost;          /* loop: our own queue was full, the echo of a sent frame lost */
};

/* vsa_can_open flags. */
#define VSA_CAN_ERR_FRAMES 1        /* deliver error frames (socketcan: CAN_RAW_ERR_FILTER = CAN_ERR_MASK) */
#define VSA_CAN_OWN_ECHO 2          /* deliver our own frames back, flagged (recv returns 2) */

/* Open a transport from a spec: "loop:NAME" or an interface name ("vcan0").
 * filters: accept only these IDs (nfilters == 0: accept all); flags:
 * VSA_CAN_ERR_FRAMES, VSA_CAN_OWN_ECHO.
 * Returns 0, or -errno with a message in err (e.g. EAFNOSUPPORT on a kernel
 * without CAN, ENODEV for an unknown interface). */
int vsa_can_open(vsa_can *c, const char *spec, const vsa_can_filter *filters, size_t nfilters,
                 int flags, char *err, size_t errlen);
static inline int vsa_can_send(vsa_can *c, const struct can_frame *f) { return c->ops->send(c, f); }
static inline int vsa_can_recv(vsa_can *c, struct can_frame *f) { return c->ops->recv(c, f); }
void vsa_can_close(vsa_can *c);

/* True if frame f passes c's filters (used by transports that filter in user space). */
int vsa_can_filter_pass(const vsa_can *c, const struct can_frame *f);

extern const vsa_can_ops vsa_can_socketcan_ops;
extern const vsa_can_ops vsa_can_loop_ops;

#endif
