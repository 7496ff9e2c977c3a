/* busload_tool -- prints the worst-case bus load of the PDO plan
 * (executor/canopen/co_busload.c) for tests/canopen/test_dbc.py:
 *   busload_tool NODES AXES HZ VELOCITY_OFFSET STATUS_EVERY_SYNC -> "LOAD MAX_RATE_AT_60%" */
#include <stdio.h>
#include <stdlib.h>

#include "../../executor/canopen/co_busload.h"

int main(int argc, char **argv)
{
    if (argc != 6) { fprintf(stderr, "usage: busload_tool NODES AXES HZ VO SW\n"); return 2; }
    co_bus_plan p;
    co_bus_plan_default(&p);
    p.nodes = (uint8_t)atoi(argv[1]);
    p.axes = (uint8_t)atoi(argv[2]);
    p.sync_hz = (uint32_t)atoi(argv[3]);
    p.velocity_offset = (uint8_t)atoi(argv[4]);
    p.status_every_sync = (uint8_t)atoi(argv[5]);
    printf("%.17g %u\n", co_bus_load(&p, 1000000u, NULL), co_bus_max_rate(&p, 1000000u, 0.6));
    return 0;
}
