/*
 * co_sdo.h -- SDO client and server state machines (CiA 301 7.2.4): expedited
 * and segmented upload and download; block transfers are answered with an
 * abort (command specifier not valid), which every client falls back from.
 *
 * Both sides are driven by the caller: feed each received SDO frame of the
 * channel, call the poll function once per tick for timeouts, and send the
 * frames they queue. One transfer at a time per channel (CiA 301: an SDO
 * channel is a confirmed, sequential service). Time is the caller's
 * monotonic clock in microseconds. Every function is constant time (at most
 * one frame handled or produced per call), no allocation.
 */
#ifndef CO_SDO_H
#define CO_SDO_H

#include <stdint.h>

#include "co_config.h"
#include "co_frame.h"
#include "co_od.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- client ---------------------------------------------------------------- */
typedef enum {
    CO_SDOC_IDLE = 0,     /* no transfer; the last result (if any) is in done/abort */
    CO_SDOC_BUSY,         /* a transfer is under way */
    CO_SDOC_DONE,         /* the last transfer succeeded (upload: data/len hold the value) */
    CO_SDOC_ABORTED       /* the last transfer failed: abort_code says why (sent or received) */
} co_sdoc_state;

typedef struct {
    uint8_t  node;              /* server node id: requests on 0x600 + node, responses on 0x580 + node */
    uint8_t  state;             /* co_sdoc_state */
    uint8_t  upload;            /* 1 upload (read), 0 download (write) */
    uint8_t  toggle;
    uint16_t index;
    uint8_t  sub;
    uint8_t  len;               /* bytes of data (upload: received so far) */
    uint8_t  pos;               /* download: bytes sent so far */
    uint8_t  data[CO_SDO_BUF];
    uint32_t abort_code;        /* CO_SDOC_ABORTED: the code */
    uint8_t  abort_by_server;   /* 1: the server aborted; 0: we did (timeout, protocol) */
    uint64_t deadline_us;       /* response deadline of the outstanding request */
    uint32_t timeout_us;
    /* counters (only go up) */
    uint32_t transfers, aborts, timeouts, unexpected;
} co_sdo_client;

/* Initialise for server `node` with a response timeout (CiA 301 leaves it to
 * the application; 100 ms is ample for a drive, 5 ms measured in a VM). */
void co_sdoc_init(co_sdo_client *c, uint8_t node, uint32_t timeout_us);
/* Start reading (index, sub): queues the initiate request. Returns 0, or -1
 * when a transfer is under way (nothing queued). */
int co_sdoc_upload(co_sdo_client *c, uint16_t index, uint8_t sub, uint64_t now_us, co_txq *q);
/* Start writing len bytes (1..CO_SDO_BUF; expedited up to 4, else segmented).
 * Returns 0, or -1 when busy or len is out of range. */
int co_sdoc_download(co_sdo_client *c, uint16_t index, uint8_t sub, const uint8_t *data, uint8_t len,
                     uint64_t now_us, co_txq *q);
/* Feed a frame received on 0x580 + node. Advances the transfer (may queue the
 * next request, or an abort on a protocol error); frames when idle are
 * counted as unexpected and ignored. */
void co_sdoc_on_frame(co_sdo_client *c, const co_frame *f, uint64_t now_us, co_txq *q);
/* Check the response deadline: on expiry queues an abort (TIMEOUT) and ends the
 * transfer as ABORTED. */
void co_sdoc_poll(co_sdo_client *c, uint64_t now_us, co_txq *q);
/* The uploaded value as an unsigned number (little-endian, up to 4 bytes). */
uint32_t co_sdoc_value(const co_sdo_client *c);
/* Return to IDLE after a DONE/ABORTED result was taken. */
void co_sdoc_ack(co_sdo_client *c);

/* ---- server ---------------------------------------------------------------- */
/* A hook the device gives the server: called before a write is stored, returns
 * 0 to allow it or an abort code to refuse it (PDO rules, injected refusals). */
typedef uint32_t (*co_sdo_check_fn)(void *ctx, uint16_t index, uint8_t sub, const uint8_t *data, uint8_t len);

typedef struct {
    uint8_t  node;
    co_od   *od;
    co_sdo_check_fn check;      /* may be NULL */
    void    *check_ctx;
    uint8_t  state;             /* 0 idle, 1 segmented download, 2 segmented upload */
    uint8_t  toggle;
    uint16_t index;
    uint8_t  sub;
    uint8_t  len, pos;
    uint32_t size;              /* segmented download: size the client announced (0: none) */
    uint8_t  data[CO_SDO_BUF];
    uint64_t deadline_us;
    uint32_t timeout_us;
    /* counters (only go up) */
    uint32_t requests, aborts_sent, aborts_received, timeouts, bad_frames;
} co_sdo_server;

/* Initialise the server of `node` over dictionary `od`. */
void co_sdos_init(co_sdo_server *s, uint8_t node, co_od *od, co_sdo_check_fn check, void *ctx, uint32_t timeout_us);
/* Feed a frame received on 0x600 + node; queues the response. Returns 1 when a
 * write was stored in the dictionary (the caller may react to it: index and sub
 * name the entry), else 0. */
int co_sdos_on_frame(co_sdo_server *s, const co_frame *f, uint64_t now_us, co_txq *q, uint16_t *index, uint8_t *sub);
/* Segment timeout: abort a segmented transfer the client left hanging. */
void co_sdos_poll(co_sdo_server *s, uint64_t now_us, co_txq *q);

#ifdef __cplusplus
}
#endif
#endif /* CO_SDO_H */
