/*
 * fuzz_protocol -- libFuzzer target for the CAN frame decoders
 * (executor/core/protocol.c) as the runtime uses them (frame_conv.h): the input
 * is a sequence of Linux struct can_frame records as a bus would deliver them.
 * Properties: no crash or UB (ASan+UBSan); every decoded field within range;
 * for CMD and FB frames with the right DLC, encode(decode(frame)) reproduces the
 * frame bit for bit (the encoding is a bijection on valid frames).
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "../../executor/core/protocol.h"
#include "../../executor/can/frame_conv.h"

#define CHECK(c) do { if (!(c)) abort(); } while (0)

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    for (size_t off = 0; off + sizeof(struct can_frame) <= size; off += sizeof(struct can_frame)) {
        struct can_frame f;
        memcpy(&f, data + off, sizeof f);
        vsa_proto_frame p;
        if (vsa_from_can(&f, &p)) continue;   /* error/RTR/EFF frames: not decoded */
        unsigned j = 99;
        vsa_proto_frame q;
        switch (vsa_proto_classify(p.id, &j)) {
        case VSA_PROTO_KIND_CMD: {
            vsa_proto_cmd c;
            if (vsa_proto_decode_cmd(&p, &j, &c) != VSA_PROTO_OK) { CHECK(p.dlc != 8); break; }
            CHECK(j < 3);
            for (int k = 0; k < 2; ++k) {
                CHECK(c.pos[k] >= -VSA_PROTO_PI && c.pos[k] < VSA_PROTO_PI);
                CHECK(c.vel[k] >= VSA_PROTO_VEL_MIN && c.vel[k] <= VSA_PROTO_VEL_MAX);
            }
            CHECK(vsa_proto_encode_cmd(j, &c, &q) == VSA_PROTO_OK);
            CHECK(q.id == p.id && q.dlc == 8 && !memcmp(q.data, p.data, 8));
            break;
        }
        case VSA_PROTO_KIND_FB: {
            vsa_proto_fb b;
            int rc = vsa_proto_decode_fb(&p, &j, &b);
            if (rc == VSA_PROTO_E_DLC) { CHECK(p.dlc != 8); break; }
            CHECK(j < 3 && b.state <= 15);
            CHECK(rc == (b.state > VSA_PROTO_JS_FAULT ? VSA_PROTO_E_FIELD : VSA_PROTO_OK));
            for (int k = 0; k < 2; ++k) CHECK(b.pos[k] >= -VSA_PROTO_PI && b.pos[k] < VSA_PROTO_PI);
            CHECK(vsa_proto_encode_fb(j, &b, &q) == VSA_PROTO_OK);
            CHECK(q.id == p.id && !memcmp(q.data, p.data, 8));
            (void)vsa_proto_unwrap_near(b.pos[0], (double)(int8_t)data[off] * 1e3);
            break;
        }
        case VSA_PROTO_KIND_SYNC: {
            vsa_proto_sync y;
            if (vsa_proto_decode_sync(&p, &y) != VSA_PROTO_OK) { CHECK(p.dlc != 2); break; }
            for (int k = 0; k < 3; ++k) CHECK(y.req[k] <= 3);
            (void)vsa_proto_seq_age(y.seq, p.data[1]);
            break;
        }
        case VSA_PROTO_KIND_HB: {
            vsa_proto_hb h;
            int rc = vsa_proto_decode_hb(&p, &j, &h);
            CHECK(rc == VSA_PROTO_OK || rc == VSA_PROTO_E_DLC || rc == VSA_PROTO_E_FIELD);
            break;
        }
        default:
            CHECK(j == 0);
            break;
        }
    }
    return 0;
}
