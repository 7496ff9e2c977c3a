/* can_transport.c -- transport selection by spec (see can_transport.h). */
#include "can_transport.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

int vsa_can_filter_pass(const vsa_can *c, const struct can_frame *f)
{
    if (f->can_id & CAN_ERR_FLAG) return c->want_err_frames;
    if (c->nfilters == 0) return 1;
    uint32_t id = f->can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG) ? 0xffffffffu : (f->can_id & CAN_SFF_MASK);
    for (size_t i = 0; i < c->nfilters; ++i)
        if ((id & c->filters[i].mask) == (c->filters[i].id & c->filters[i].mask)) return 1;
    return 0;
}

int vsa_can_open(vsa_can *c, const char *spec, const vsa_can_filter *filters, size_t nfilters,
                 int flags, char *err, size_t errlen)
{
    memset(c, 0, sizeof *c);
    c->fd = -1;
    c->slot = -1;
    if (!spec || strlen(spec) >= sizeof c->spec) {
        snprintf(err, errlen, "CAN spec missing or too long");
        return -EINVAL;
    }
    if (nfilters > VSA_CAN_MAX_FILTERS) {
        snprintf(err, errlen, "too many CAN filters (%zu > %d)", nfilters, VSA_CAN_MAX_FILTERS);
        return -EINVAL;
    }
    strcpy(c->spec, spec);
    if (nfilters) memcpy(c->filters, filters, nfilters * sizeof *filters);
    c->nfilters = nfilters;
    c->want_err_frames = (flags & VSA_CAN_ERR_FRAMES) != 0;
    c->own_echo = (flags & VSA_CAN_OWN_ECHO) != 0;
    const char *arg = spec;
    if (!strncmp(spec, "loop:", 5)) { c->ops = &vsa_can_loop_ops; arg = spec + 5; }
    else c->ops = &vsa_can_socketcan_ops;
    int rc = c->ops->open(c, arg, err, errlen);
    if (rc < 0) c->ops = NULL;
    return rc;
}

void vsa_can_close(vsa_can *c)
{
    if (c->ops) c->ops->close(c);
    c->ops = NULL;
    c->fd = -1;
}
