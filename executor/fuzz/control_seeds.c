/*
 * control_seeds.c -- writes the seeds of control_fuzz.c into DIR: one encoded
 * vsa.control_t per command (START .. SWAP_TABLE), for CTL_FUZZ_NAME and
 * CTL_FUZZ_RUN_ID, all accepted by control_msg_check(), plus one of each
 * rejection after the fingerprint (target, run id, command, value, period, path).
 * usage: control_seeds DIR
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "vsa_control_t.h"

static int write_seed(const char *dir, const char *name, const char *target, int64_t run_id, int command,
                      double value, const char *arg)
{
    vsa_control_t m = {1700000000000000LL, (char *)target, run_id, (int8_t)command, value, (char *)arg};
    unsigned char buf[512];
    int n = vsa_control_t_encode(buf, 0, sizeof buf, &m);
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "wb");
    if (n < 0 || !f || fwrite(buf, 1, (size_t)n, f) != (size_t)n || fclose(f)) {
        perror(path);
        return 1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: control_seeds DIR\n");
        return 2;
    }
    const char *d = argv[1], *me = CTL_FUZZ_NAME;
    const int64_t id = CTL_FUZZ_RUN_ID;
    int bad = 0;
    bad |= write_seed(d, "start", me, id, VSA_CONTROL_T_CMD_START, 0, "");
    bad |= write_seed(d, "stop", me, id, VSA_CONTROL_T_CMD_STOP, 0, "");
    bad |= write_seed(d, "hold", me, id, VSA_CONTROL_T_CMD_HOLD, 0, "");
    bad |= write_seed(d, "resume", me, id, VSA_CONTROL_T_CMD_RESUME, 0, "");
    bad |= write_seed(d, "period", me, id, VSA_CONTROL_T_CMD_PERIOD, 1.5, "");
    bad |= write_seed(d, "stop_now", me, id, VSA_CONTROL_T_CMD_STOP_NOW, 0, "");
    bad |= write_seed(d, "swap", me, id, VSA_CONTROL_T_CMD_SWAP_TABLE, 0, "/srv/tables/next.bin");
    bad |= write_seed(d, "wrong_target", "other", id, VSA_CONTROL_T_CMD_HOLD, 0, "");
    bad |= write_seed(d, "stale_run_id", me, 5, VSA_CONTROL_T_CMD_HOLD, 0, "");
    bad |= write_seed(d, "unknown", me, id, 42, 0, "");
    bad |= write_seed(d, "not_finite", me, id, VSA_CONTROL_T_CMD_START, NAN, "");
    bad |= write_seed(d, "period_range", me, id, VSA_CONTROL_T_CMD_PERIOD, 90000, "");
    bad |= write_seed(d, "swap_no_path", me, id, VSA_CONTROL_T_CMD_SWAP_TABLE, 0, "");
    return bad;
}
