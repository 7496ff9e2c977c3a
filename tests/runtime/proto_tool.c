/*
 * proto_tool -- line-oriented front end to executor/core/protocol.c for the
 * pytest checks against the DBC (test_protocol_dbc.py). Reads commands on stdin,
 * one per line, answers one line each:
 *   enc_cmd J P0 P1 V0 V1        -> "ID DLC HEX RC"
 *   enc_fb J P0 P1 SEQ STATE F   -> "ID DLC HEX RC"
 *   enc_sync SEQ R1 R2 R3        -> "ID DLC HEX RC"
 *   enc_hb J STATE COUNTER       -> "ID DLC HEX RC"
 *   dec ID DLC HEX               -> "KIND RC J fields..."
 *   busload CMD_HZ HB_HZ BITRATE -> "LOAD"
 */
#include "../../executor/core/protocol.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void print_frame(const vsa_proto_frame *f, int rc)
{
    printf("%03x %u ", (unsigned)f->id, f->dlc);
    for (unsigned i = 0; i < f->dlc; ++i) printf("%02x", f->data[i]);
    if (f->dlc == 0) printf("-");
    printf(" %d\n", rc);
}

static int parse_hex(const char *s, uint8_t *d, unsigned n)
{
    if (strlen(s) != 2u * n) return -1;
    for (unsigned i = 0; i < n; ++i) {
        unsigned v;
        if (sscanf(s + 2 * i, "%2x", &v) != 1) return -1;
        d[i] = (uint8_t)v;
    }
    return 0;
}

int main(void)
{
    char line[512], op[32];
    while (fgets(line, sizeof line, stdin)) {
        if (sscanf(line, "%31s", op) != 1) continue;
        const char *rest = line + strlen(op);
        vsa_proto_frame f;
        if (!strcmp(op, "enc_cmd")) {
            unsigned j; vsa_proto_cmd c;
            if (sscanf(rest, "%u %lf %lf %lf %lf", &j, &c.pos[0], &c.pos[1], &c.vel[0], &c.vel[1]) != 5) goto bad;
            memset(&f, 0, sizeof f);
            int rc = vsa_proto_encode_cmd(j, &c, &f);
            print_frame(&f, rc);
        } else if (!strcmp(op, "enc_fb")) {
            unsigned j, seq, st, fl; vsa_proto_fb b;
            if (sscanf(rest, "%u %lf %lf %u %u %u", &j, &b.pos[0], &b.pos[1], &seq, &st, &fl) != 6) goto bad;
            b.seq_echo = (uint8_t)seq; b.state = (uint8_t)st; b.faults = (uint8_t)fl;
            memset(&f, 0, sizeof f);
            int rc = vsa_proto_encode_fb(j, &b, &f);
            print_frame(&f, rc);
        } else if (!strcmp(op, "enc_sync")) {
            unsigned s, r1, r2, r3; vsa_proto_sync y;
            if (sscanf(rest, "%u %u %u %u", &s, &r1, &r2, &r3) != 4) goto bad;
            y.seq = (uint8_t)s; y.req[0] = (uint8_t)r1; y.req[1] = (uint8_t)r2; y.req[2] = (uint8_t)r3;
            int rc = vsa_proto_encode_sync(&y, &f);
            print_frame(&f, rc);
        } else if (!strcmp(op, "enc_hb")) {
            unsigned j, st, c; vsa_proto_hb h;
            if (sscanf(rest, "%u %u %u", &j, &st, &c) != 3) goto bad;
            h.state = (uint8_t)st; h.counter = (uint8_t)c;
            memset(&f, 0, sizeof f);
            int rc = vsa_proto_encode_hb(j, &h, &f);
            print_frame(&f, rc);
        } else if (!strcmp(op, "dec")) {
            unsigned id, dlc; char hex[64];
            if (sscanf(rest, "%x %u %63s", &id, &dlc, hex) != 3 || dlc > 8) goto bad;
            memset(&f, 0, sizeof f);
            f.id = id; f.dlc = (uint8_t)dlc;
            if (strcmp(hex, "-") && parse_hex(hex, f.data, dlc)) goto bad;
            unsigned j = 99;
            switch (vsa_proto_classify(id, NULL)) {
            case VSA_PROTO_KIND_SYNC: { vsa_proto_sync y; int rc = vsa_proto_decode_sync(&f, &y);
                printf("sync %d %u %u %u %u\n", rc, y.seq, y.req[0], y.req[1], y.req[2]); break; }
            case VSA_PROTO_KIND_CMD: { vsa_proto_cmd c = {{0, 0}, {0, 0}}; int rc = vsa_proto_decode_cmd(&f, &j, &c);
                printf("cmd %d %u %.17g %.17g %.17g %.17g\n", rc, j, c.pos[0], c.pos[1], c.vel[0], c.vel[1]); break; }
            case VSA_PROTO_KIND_FB: { vsa_proto_fb b = {{0, 0}, 0, 0, 0}; int rc = vsa_proto_decode_fb(&f, &j, &b);
                printf("fb %d %u %.17g %.17g %u %u %u\n", rc, j, b.pos[0], b.pos[1], b.seq_echo, b.state, b.faults); break; }
            case VSA_PROTO_KIND_HB: { vsa_proto_hb h = {0, 0}; int rc = vsa_proto_decode_hb(&f, &j, &h);
                printf("hb %d %u %u %u\n", rc, j, h.state, h.counter); break; }
            default: printf("unknown\n");
            }
        } else if (!strcmp(op, "busload")) {
            unsigned c, h, b;
            if (sscanf(rest, "%u %u %u", &c, &h, &b) != 3) goto bad;
            printf("%.17g\n", vsa_proto_bus_load(c, h, b));
        } else if (!strcmp(op, "wrap")) {
            double x, r;
            if (sscanf(rest, "%lf %lf", &x, &r) != 2) goto bad;
            printf("%.17g %.17g\n", vsa_proto_wrap(x), vsa_proto_unwrap_near(x, r));
        } else {
            goto bad;
        }
        fflush(stdout);
        continue;
    bad:
        printf("error\n");
        fflush(stdout);
    }
    return 0;
}
