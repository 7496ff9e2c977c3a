/* frame_conv.h -- between the portable CANopen frame (executor/canopen/co_frame.h)
 * and Linux `struct can_frame`. */
#ifndef VSA_FRAME_CONV_H
#define VSA_FRAME_CONV_H

#include <linux/can.h>
#include <string.h>

#include "../canopen/co_frame.h"

static inline void co_to_can(const co_frame *p, struct can_frame *f)
{
    memset(f, 0, sizeof *f);
    f->can_id = p->id & CAN_SFF_MASK;
    f->can_dlc = p->dlc > 8 ? 8 : p->dlc;
    memcpy(f->data, p->data, 8);
}

/* Returns 0 for a standard data frame, -1 for error/RTR/extended frames. */
static inline int co_from_can(const struct can_frame *f, co_frame *p)
{
    if (f->can_id & (CAN_ERR_FLAG | CAN_RTR_FLAG | CAN_EFF_FLAG)) return -1;
    p->id = f->can_id & CAN_SFF_MASK;
    p->dlc = f->can_dlc > 8 ? 8 : f->can_dlc;
    memcpy(p->data, f->data, 8);
    return 0;
}

#endif
