/* options.c -- vsaexec's command line; see options.h. */
#include "options.h"

#include <getopt.h>
#include <string.h>

#include "cli_args.h"

void vx_options_usage(FILE *o)
{
    fprintf(o,
"usage: vsaexec --table FILE --can SPEC [options]\n"
"Plays a lookup table (executor/TABLE_FORMAT.md) over CANopen to the three joint\n"
"drives (CiA 402, cyclic synchronous position; executor/protocol/PROTOCOL.md) as\n"
"their NMT master and SYNC producer, monitored and controlled over LCM.\n"
"  --table FILE        the table to run (validated first; nothing runs if it is bad)\n"
"  --can SPEC          SocketCAN interface (can0, vcan0) or user-space loopback loop:NAME\n"
"  --nodes A,B,C       node ids of the drives of joints 1..3 (default 1,2,3; 1..126)\n"
"  --rate HZ           loop rate (default 1000)\n"
"  --cmd-rate HZ       SYNC and target rate, divides --rate (default 500)\n"
"  --drive-follow-window E  following error window each drive watches itself, rad\n"
"                      (0x6065; default 0.3); beyond it for --drive-follow-timeout\n"
"                      the drive faults (EMCY)\n"
"  --drive-follow-timeout MS  its time out, ms (0x6066; default 10)\n"
"  --drive-timeout-ms MS  a drive faults when our targets stop for MS ms (RPDO deadline\n"
"                      0x1400:05; default 50); heartbeats are watched both ways for\n"
"                      3 heartbeat periods (300 ms) or MS, whichever is longer\n"
"  --boot-timeout S    wait for each drive's boot-up at start, s (default 2)\n"
"  --period S          cycle period in seconds (default 2)\n"
"  --vmax V[,V..]      actuator speed limits, rad/s, one or six values (default 10)\n"
"  --amax A[,A..]      actuator acceleration limits of the ramps and the quick stop,\n"
"                      rad/s^2, one or six values (default 50)\n"
"  --watchdog-periods N  quick stop when a joint's feedback is N command periods old\n"
"                      (default 4)\n"
"  --watchdog-ms MS    the same in milliseconds, rounded up to command periods\n"
"  --following-window E  quick stop when a joint's position differs from the target in\n"
"                      force when it was sampled by more than E rad; 'auto' (default):\n"
"                      derived from the table's speeds (executor/core/vsa_exec.h); 'off'\n"
"  --overrun-periods N a loop stall longer than N command periods quick-stops (OVERRUN);\n"
"                      a shorter one slips the phase (default 4)\n"
"  --start-timeout S   give the start up when a joint has not reported ready after S s\n"
"                      (default 2)\n"
"  --meas-margin E     hold when a joint reports a position more than E rad beyond\n"
"                      the table's limits (default 0.05; winding channels exempt)\n"
"  --lcm URL           LCM URL (default udpm://239.255.76.67:7667?ttl=0; 'none': no LCM)\n"
"  --name NAME         executor name and LCM channel prefix (default vsa0)\n"
"  --state-rate HZ     LCM state publishing rate (default 50)\n"
"  --wait-start        do not start on launch; wait for an LCM start command\n"
"  --cycles N          bounded run: stop at the boundary after N cycles, then exit\n"
"  --duration S        bounded run: exit after S seconds\n"
"  --no-rt             run without real-time set-up (SCHED_FIFO, mlockall, CPU DMA\n"
"                      latency); without --no-rt a failure of any of them is fatal\n"
"  --prio N            SCHED_FIFO priority (default 80)\n"
"  --cpu N             pin the loop thread to CPU N (default: not pinned)\n"
"  --timing-log FILE   at exit, write every overrun (wake-up time, lateness, the\n"
"                      previous tick's work, ticks missed) to FILE as CSV\n"
"  --bus-load          print the PDO plan's worst-case bus load and exit\n"
"  --quiet             no event messages on stderr\n"
"examples:\n"
"  vsaexec --table table.bin --can vcan0 --period 1.5\n"
"  vsaexec --table table.bin --can loop:bus0 --lcm none --cycles 3\n"
"  vsaexec --table t.bin --can vcan0 --name left --lcm 'udpm://239.255.76.67:7667?ttl=0'\n"
"On exit prints one line 'vsaexec: summary key=value ...' on stdout (README.md).\n"
"exit status: 0 ok; 1 runtime error (CAN/LCM); 2 usage; 3 table refused;\n"
"             4 start refused (a drive did not boot, refused or read back its\n"
"               configuration; period too short; position outside limits);\n"
"             5 ended in HOLD/fault\n");
}

static void defaults(vx_options *o)
{
    memset(o, 0, sizeof *o);
    o->rate_hz = 1000;
    o->cmd_hz = 500;
    o->period_s = 2.0;
    o->state_rate = 50;
    o->lcm_url = "udpm://239.255.76.67:7667?ttl=0";
    o->name = "vsa0";
    o->watchdog_periods = 4;
    o->overrun_periods = 4;
    o->start_timeout_s = 2.0;
    o->duration_s = -1;
    o->cycles = -1;
    o->rt = 1;
    o->prio = 80;
    o->meas_margin = 0.05;
    o->cpu = -1;
    for (int c = 0; c < 6; ++c) {
        o->vmax[c] = 10.0;
        o->amax[c] = 50.0;
    }
    for (unsigned j = 0; j < 3; ++j) o->nodes[j] = j + 1;
    o->follow_window = 0.3;
    o->follow_timeout_ms = 10;
    o->drive_timeout_ms = 50;
    o->boot_timeout_s = 2;
}

/* One value for every channel, or six: each in (0, max]. */
static int per_channel(const char *s, double max, double out[6])
{
    double v[6];
    int n = cli_double_list(s, v, 6);
    if (n != 1 && n != 6) return -1;
    for (int c = 0; c < n; ++c)
        if (!(v[c] > 0) || v[c] > max) return -1;
    for (int c = 0; c < 6; ++c) out[c] = v[n == 1 ? 0 : c];
    return 0;
}

/* "A,B,C": three distinct node ids 1..126 (127 is the master's). */
static int parse_nodes(const char *s, unsigned nodes[3])
{
    double v[3];
    if (cli_double_list(s, v, 3) != 3) return -1;
    for (int j = 0; j < 3; ++j) {
        if (!(v[j] >= 1 && v[j] <= 126) || v[j] != (double)(unsigned)v[j]) return -1;
        nodes[j] = (unsigned)v[j];
    }
    return nodes[0] == nodes[1] || nodes[0] == nodes[2] || nodes[1] == nodes[2] ? -1 : 0;
}

int vx_options_parse(vx_options *o, int argc, char **argv)
{
    defaults(o);
    enum { O_TABLE = 1, O_CAN, O_RATE, O_CMDRATE, O_PERIOD, O_VMAX, O_AMAX, O_WD, O_WDP, O_FOLLOW, O_OVERRUN,
           O_STIMEOUT, O_LCM, O_NAME, O_SRATE, O_WAIT, O_CYCLES, O_DUR, O_NORT, O_PRIO, O_BUS, O_QUIET, O_MARGIN,
           O_CPU, O_TLOG, O_NODES, O_FWIN, O_FTMO, O_DTMO, O_BOOT, O_HELP };
    static const struct option lo[] = {
        {"table", 1, 0, O_TABLE}, {"can", 1, 0, O_CAN}, {"rate", 1, 0, O_RATE}, {"cmd-rate", 1, 0, O_CMDRATE},
        {"period", 1, 0, O_PERIOD}, {"vmax", 1, 0, O_VMAX}, {"amax", 1, 0, O_AMAX},
        {"watchdog-ms", 1, 0, O_WD}, {"watchdog-periods", 1, 0, O_WDP}, {"following-window", 1, 0, O_FOLLOW},
        {"overrun-periods", 1, 0, O_OVERRUN}, {"start-timeout", 1, 0, O_STIMEOUT},
        {"lcm", 1, 0, O_LCM}, {"name", 1, 0, O_NAME},
        {"state-rate", 1, 0, O_SRATE}, {"wait-start", 0, 0, O_WAIT}, {"cycles", 1, 0, O_CYCLES},
        {"duration", 1, 0, O_DUR}, {"no-rt", 0, 0, O_NORT}, {"prio", 1, 0, O_PRIO}, {"bus-load", 0, 0, O_BUS},
        {"quiet", 0, 0, O_QUIET}, {"meas-margin", 1, 0, O_MARGIN}, {"cpu", 1, 0, O_CPU}, {"timing-log", 1, 0, O_TLOG},
        {"nodes", 1, 0, O_NODES}, {"drive-follow-window", 1, 0, O_FWIN}, {"drive-follow-timeout", 1, 0, O_FTMO},
        {"drive-timeout-ms", 1, 0, O_DTMO}, {"boot-timeout", 1, 0, O_BOOT}, {"help", 0, 0, O_HELP}, {0, 0, 0, 0}};
    int opt;
    optind = 1;
    while ((opt = getopt_long(argc, argv, "h", lo, NULL)) != -1) {
        unsigned long u;
        switch (opt) {
        case O_TABLE: o->table = optarg; break;
        case O_CAN: o->can = optarg; break;
        case O_RATE: if (cli_ulong(optarg, 1, 1000000, &u)) goto bad; o->rate_hz = (unsigned)u; break;
        case O_CMDRATE: if (cli_ulong(optarg, 1, 1000000, &u)) goto bad; o->cmd_hz = (unsigned)u; break;
        case O_PERIOD: if (cli_double(optarg, &o->period_s) || !(o->period_s > 0) || o->period_s > 1e6) goto bad; break;
        case O_VMAX: if (per_channel(optarg, 1e3, o->vmax)) goto bad; break;
        case O_AMAX: if (per_channel(optarg, 1e4, o->amax)) goto bad; break; /* int32 counts/s^2 */
        case O_WD: if (cli_double(optarg, &o->watchdog_ms) || !(o->watchdog_ms > 0) || o->watchdog_ms > 1e5) goto bad; break;
        case O_WDP: if (cli_ulong(optarg, 1, 100000, &u)) goto bad; o->watchdog_periods = (unsigned)u; break;
        case O_FOLLOW:
            if (!strcmp(optarg, "auto")) o->following_window = 0;
            else if (!strcmp(optarg, "off")) o->following_window = -1;
            else if (cli_double(optarg, &o->following_window) || !(o->following_window > 0) ||
                     o->following_window > 1e3)
                goto bad;
            break;
        case O_OVERRUN: if (cli_ulong(optarg, 1, 100000, &u)) goto bad; o->overrun_periods = (unsigned)u; break;
        case O_STIMEOUT: if (cli_double(optarg, &o->start_timeout_s) || !(o->start_timeout_s > 0) || o->start_timeout_s > 3600) goto bad; break;
        case O_MARGIN: if (cli_double(optarg, &o->meas_margin) || o->meas_margin < 0) goto bad; break;
        case O_LCM: o->lcm_url = optarg; break;
        case O_NAME: o->name = optarg; break;
        case O_SRATE: if (cli_double(optarg, &o->state_rate) || !(o->state_rate > 0) || o->state_rate > 1000) goto bad; break;
        case O_WAIT: o->wait_start = 1; break;
        case O_CYCLES: if (cli_ulong(optarg, 1, 1000000, &u)) goto bad; o->cycles = (long)u; break;
        case O_DUR: if (cli_double(optarg, &o->duration_s) || o->duration_s < 0) goto bad; break;
        case O_NORT: o->rt = 0; break;
        case O_PRIO: if (cli_ulong(optarg, 1, 99, &u)) goto bad; o->prio = (int)u; break;
        case O_TLOG: o->timing_log = optarg; break;
        case O_CPU: if (cli_ulong(optarg, 0, 1023, &u)) goto bad; o->cpu = (int)u; break;
        case O_BUS: o->bus_load_only = 1; break;
        case O_NODES: if (parse_nodes(optarg, o->nodes)) goto bad; break;
        case O_FWIN: if (cli_double_in(optarg, 1e-5, 1000, &o->follow_window)) goto bad; break;
        case O_FTMO: if (cli_double_in(optarg, 0, 65535, &o->follow_timeout_ms) || o->follow_timeout_ms != (double)(unsigned)o->follow_timeout_ms) goto bad; break;
        case O_DTMO: if (cli_double_in(optarg, 1, 60000, &o->drive_timeout_ms)) goto bad; break;
        case O_BOOT: if (cli_double_in(optarg, 0.01, 60, &o->boot_timeout_s)) goto bad; break;
        case O_QUIET: o->quiet = 1; break;
        case O_HELP: case 'h': vx_options_usage(stdout); return VX_OPTIONS_EXIT_OK;
        default: goto bad;
        }
        continue;
    bad:
        fprintf(stderr, "vsaexec: bad option or value%s%s\n", optarg ? ": " : "", optarg ? optarg : "");
        vx_options_usage(stderr);
        return VX_OPTIONS_USAGE;
    }
    if (optind != argc) {
        fprintf(stderr, "vsaexec: unexpected argument '%s'\n", argv[optind]);
        return VX_OPTIONS_USAGE;
    }
    if (o->rate_hz % o->cmd_hz || o->cmd_hz > o->rate_hz) {
        fprintf(stderr, "vsaexec: --cmd-rate %u must divide --rate %u\n", o->cmd_hz, o->rate_hz);
        return VX_OPTIONS_USAGE;
    }
    return VX_OPTIONS_RUN;
}
