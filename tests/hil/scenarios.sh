#!/bin/sh
# The HIL scenarios (tests/hil/README.md, "The scenarios"), run by tests/hil/hil.py
# in the VM or directly on a vcan host: vsaexec, the CANopen master, against
# vsafw's CiA 402 drives on vcan0. The host checks what lands in $HIL_OUT
# (tests/hil/test_scenarios.py). One run, several scenarios, one directory each:
#   $HIL_OUT/<scenario>/exec.log  fw.log  lcm.log  candump.log  steps.env  <step>.txt
# steps.env has one line per step, NAME_rc=N; <step>.txt the step's output.
# Usage: scenarios.sh [SCENARIO...]   (default: all)
set -u
IF=$HIL_IFACE
IN=$HIL_IN
OUT=$HIL_OUT
LCM='udpm://239.255.76.67:7667?ttl=0'
NAME=vsa
# Rates and margins (README "Rates and margins"). The emulated VM (TCG, on a
# shared 2-core host) cannot hold a 1 kHz loop with SYNC at 500 Hz: measured
# there, 444 of 594 ticks missed, stalls of up to 48 ms, so the default overrun
# bound (4 command periods, 8 ms) quick-stops every run. And on a loaded host it
# stalls whole processes for up to 150 ms. So the scenarios run the same protocol
# at 250 Hz with SYNC at 125 Hz (2 ticks per command period, as by default), and
# widen what a stall trips, each in command periods of 8 ms: the feedback
# watchdog and the overrun bound to 50 (400 ms; defaults 4), the drives' RPDO
# deadline and the heartbeat consumer time to 400 ms (--drive-timeout-ms;
# default 50 ms / 300 ms), the master's following window and the drives' own to
# 1 rad (a stalled simulator falls behind its targets). A scenario about one of
# them passes its own value (the last one given wins). The velocity offset
# (RPDO3) is on the bus at 125 Hz (PROTOCOL.md "Bus load").
RATE=${HIL_RATE:-250}
CMD_RATE=${HIL_CMD_RATE:-125}
WATCHDOG=${HIL_WATCHDOG_PERIODS:-50}
OVERRUN=${HIL_OVERRUN_PERIODS:-50}
FOLLOW=${HIL_FOLLOW:-1.0}
DRIVE_TMO=${HIL_DRIVE_TIMEOUT_MS:-400}
DRIVE_FOLLOW=${HIL_DRIVE_FOLLOW:-1.0}
VMAX=10
AMAX=50
EXEC_COMMON="--can $IF --lcm $LCM --name $NAME --rate $RATE --cmd-rate $CMD_RATE --watchdog-periods $WATCHDOG
 --overrun-periods $OVERRUN --following-window $FOLLOW --drive-timeout-ms $DRIVE_TMO
 --drive-follow-window $DRIVE_FOLLOW --vmax $VMAX --amax $AMAX --start-timeout 10"
FW_COMMON="--can $IF --eds $IN/vsa_drive.eds"
PERIOD=1.0
cat > "$OUT/config.txt" <<EOF
rate=$RATE
cmd_rate=$CMD_RATE
watchdog_periods=$WATCHDOG
overrun_periods=$OVERRUN
following_window=$FOLLOW
drive_timeout_ms=$DRIVE_TMO
drive_follow_window=$DRIVE_FOLLOW
vmax=$VMAX
amax=$AMAX
period=$PERIOD
EOF
W=60   # generous wall-clock limit for any one wait in the emulated VM, seconds
# iproute2's tc by its path: busybox's ash prefers its own (smaller) tc applet
TC=
for d in $(echo "$PATH" | tr : ' '); do
    if [ -x "$d/tc" ]; then TC=$d/tc; break; fi
done

D=
step() {  # step NAME CMD...: runs CMD, output to $D/NAME.txt, rc to steps.env
    s=$1
    shift
    "$@" > "$D/$s.txt" 2>&1
    rc=$?
    echo "${s}_rc=$rc" >> "$D/steps.env"
    echo "   $s rc=$rc: $(tail -n 1 "$D/$s.txt")"
    return $rc
}
ctl() { hilctl --lcm "$LCM" --name "$NAME" --timeout "$W" "$@"; }
mark() {  # mark NAME CODE: a marker frame 1FFFFFFE#CODE (hex byte) on the bus, where this step happens
    # (extended, 29-bit: not a CANopen identifier, and no node of this bus receives it)
    cansend "$IF" "1FFFFFFE#$2"
    echo "${1}_mark=$((0x$2))" >> "$D/steps.env"
}

PIDS=
bg() {  # bg LOG CMD...: starts CMD in the background, remembers its pid
    log=$1
    shift
    "$@" > "$log" 2>&1 &
    PIDS="$PIDS $!"
    LAST=$!
}
begin() {
    D=$OUT/$1
    mkdir -p "$D"
    : > "$D/steps.env"
    PIDS=
    EXEC=
    echo "== $1"
    # logs go to RAM first (writes over 9p in the emulated VM are slow), copied at the end
    T=/tmp/hil-$1
    rm -rf "$T"
    mkdir -p "$T"
    bg "$D/lcm-logger.txt" lcm-logger -q -f "--lcm-url=$LCM" "$T/lcm.log"
}
# candump with error frames too (all data frames: 0:0; every error class: #FFFFFFFF),
# with an 8 MiB receive buffer: the emulated candump falls behind for hundreds of
# ms on a loaded host, and with the default buffer it dropped up to 287 frames
dump() { bg "$T/candump.log" candump -d -r 8388608 -L "$IF,0:0,#FFFFFFFF"; }
finish() {  # stops the executor (SIGTERM), then everything else; records exit codes
    if [ -n "${EXEC:-}" ]; then
        kill -TERM "$EXEC" 2>/dev/null
        wait "$EXEC"
        echo "exec_exit=$?" >> "$D/steps.env"
    fi
    sleep 0.3
    # everything sent is in candump's log before it stops (hilmark)
    hilmark "$T/candump.log" > /dev/null || echo "   hilmark failed"
    for p in $PIDS; do kill -INT "$p" 2>/dev/null; done
    for p in $PIDS; do wait "$p" 2>/dev/null; done
    cp "$T"/* "$D"/
    EXEC=
}
fw() { bg "$D/fw.log" vsafw $FW_COMMON "$@"; FW=$LAST; }
exec_bg() { bg "$D/exec.log" vsaexec $EXEC_COMMON "$@"; EXEC=$LAST; }

# start_run NAME TABLE [FW_OPTIONS...] [-- EXEC_OPTIONS...]: a scenario directory,
# the bus recorded, the drives (vsafw FW_OPTIONS) and the executor on $IN/TABLE at
# $PERIOD with EXEC_OPTIONS; the next steps talk to it over LCM.
start_run() {
    begin "$1"
    dump
    table=$2
    shift 2
    fwo=
    while [ $# -gt 0 ] && [ "$1" != -- ]; do fwo="$fwo $1"; shift; done
    [ $# -gt 0 ] && shift
    sleep 0.3
    fw $fwo
    sleep 0.2
    exec_args "$@"
    exec_bg --table "$IN/$table" --period "$PERIOD" "$@"
}
exec_args() { echo "$EXEC_COMMON $*" > "$D/exec_args.txt"; }  # what the host derives its bounds from
# held: wait for the HOLD a fault leads to, record the state, end the scenario
held() {
    step hold ctl wait --mode HOLD --fault
    sleep 0.5
    step state ctl state
    finish
}

# ---------------------------------------------------------------- scenarios

# Nominal: several cycles, controlled stop at a cycle boundary.
sc_nominal() {
    start_run nominal nominal.bin
    # the host's checks want two whole cycles at the settled period (the start slew
    # is 1000 ticks, longer in wall time when ticks slip) and 100 RUN states after
    # the first cycle: on a loaded host the executor's LCM thread publishes fewer
    # than its 50 Hz, so the run goes on until it has them (at most $W s) and says so
    step settled ctl wait --mode RUN --cycle-ge 1 --settled --no-fault
    step run ctl wait --mode RUN --cycles-more 2 --run-states 100 --no-fault
    step state ctl state
    step stop ctl send stop
    step stopped ctl wait --mode STOPPED
    finish
}

# Start from an arbitrary position: the drives power up far from the path's start.
sc_arbitrary_start() {
    start_run arbitrary_start nominal.bin --init "-1.2,1.3,-0.9,0.1,1.4,0.2"
    step ramp ctl wait --mode RAMP_IN
    step run ctl wait --mode RUN --cycle-ge 2 --no-fault
    finish
}

# Period change mid-run: 1.0 s -> 0.7 s, then back to 1.3 s; then one too short.
sc_period_change() {
    start_run period_change nominal.bin
    step run ctl wait --mode RUN --cycle-ge 2 --no-fault
    step faster ctl send period 0.7
    # the slew to it takes 1000 calls (vsa_exec_config slew_ticks): about 5 cycles of
    # phase from 1.0 to 0.7 s; two more run at 0.7 s
    step cycles_fast ctl wait --mode RUN --cycle-ge 9 --no-fault
    step slower ctl send period 1.3
    step cycles_slow ctl wait --mode RUN --cycle-ge 11 --no-fault
    step too_fast ctl send period 0.2
    step state ctl state
    finish
}

# Absolute positions (vsa_exec.h "Absolute positions and winding channels"): the
# drives power up away from the table's start; the ramp takes each joint to the
# table's start by the legal route, the cycles run from there, and a bounded run
# ends standing at u = 0: where each joint ends is the table's start (+ whole
# turns of the winding joint). abs_limits.bin admits phi1 and phi3 in
# [-3.8, 3.8] rad (a joint with limits beyond +-pi); abs_crank.bin is the crank
# path (phi1 one turn per cycle, winding 1).
abs_run() {  # abs_run NAME TABLE INIT
    begin "$1"
    dump
    sleep 0.3
    fw --init "$3"
    sleep 0.2
    exec_args
    step run vsaexec $EXEC_COMMON --table "$IN/$2" --period "$PERIOD" --cycles 1
    finish
}
sc_absolute() {
    abs_run abs_beyond_plus_pi abs_limits.bin "3.5,0,0,0,0,0"
    abs_run abs_beyond_minus_pi abs_limits.bin "0,0,-3.5,0,0,0"
    abs_run abs_crank_turns abs_crank.bin "$(cat "$IN/abs_crank.init")"
    # beyond the limits: refused at the start (exit 4), nothing moves
    begin abs_outside_limits
    dump
    sleep 0.3
    fw --init "4.2,0,0,0,0,0"
    sleep 0.2
    exec_args
    step run vsaexec $EXEC_COMMON --table "$IN/abs_limits.bin" --period "$PERIOD" --cycles 1
    finish
}

# Each injected fault ends in a quick stop, then HOLD standing, enabled (or a
# freeze where the bus does not work), reported on LCM. Faults at 7 s of
# vsafw's clock: the executor runs by then (RUN measured at 1-3 s: start-up,
# ramp), mostly still in its start slew (1000 ticks, 4 s at 250 Hz).
FAULT_AT=7
fault() {  # fault NAME TABLE FW_OPTIONS... [-- EXEC_OPTIONS...]
    name=$1
    shift
    start_run "fault_$name" "$@"
    step run ctl wait --mode RUN --no-fault
    held
}
sc_faults() {
    # the watchdog rows: the heartbeat consumer widened to 1 s (--drive-timeout-ms),
    # so that the feedback watchdog (50 command periods, 400 ms) is what reacts
    fault silent nominal.bin --silence-after $FAULT_AT@2 -- --drive-timeout-ms 1000
    # joint 1's frames 600 ms late from 7 s on: a gap of 600 ms in its TPDO1s
    # when the delay begins (a TPDO1 delayed by whole periods cannot be told from
    # a timely one: PROTOCOL.md "Timing"), beyond the 400 ms watchdog
    fault delayed nominal.bin --delay 600@1 --faults-after $FAULT_AT -- --drive-timeout-ms 1000
    # channel 1 (drive 1, axis 1) stops moving; the drive's own following error
    # window 0.5 rad (0x6065, 10 ms) faults it (EMCY 0x8611)
    fault stuck nominal.bin --stuck 1:$FAULT_AT -- --drive-follow-window 0.5
    # an EMCY with an error code (0x4210 temperature), for good
    fault emcy nominal.bin --emcy 1:$FAULT_AT:0x4210
    # node 2 leaves OPERATIONAL by itself (to PRE-OPERATIONAL)
    fault nmt_loss nominal.bin --nmt-loss 2:$FAULT_AT
    # node 3's heartbeat stops, its PDOs go on; consumer time 400 ms (--drive-timeout-ms)
    fault hb_loss nominal.bin --hb-loss 3:$FAULT_AT
    # VSA actuator 2 (channel 5) reports 1.5 rad off (limited.bin: its path range +- 0.3 rad)
    fault range limited.bin --init "$(cat "$IN/limited.init")" --fb-offset 5:$FAULT_AT:1.5
    # 20 % of joint 2's TPDOs and heartbeats lost: runs on (watchdog 50 periods; the
    # heartbeat consumer widened to 1 s: 4 heartbeats lost in a row would trip 400 ms)
    start_run fault_drop nominal.bin --drop 0.2@2 -- --drive-timeout-ms 1000
    step run ctl wait --mode RUN --cycle-ge 4 --no-fault
    step state ctl state
    finish
}

# A drive's error for 5 s (EMCY 0x5000): quick stop, HOLD; RESUME refused while the
# fault is latched; FAULT_RESET refused while the drive's cause persists, accepted
# once it has gone (the drive's fault reset; nothing moves); then RESUME ramps back
# onto the path and runs. 5 s: the early FAULT_RESET must come while the cause
# persists, and in the loaded VM the four hilctl steps before it took 2.2 s after
# the EMCY (each starts a process with LCM); the later one 5 s after the early one.
FLAG_S=5
sc_flag() {
    start_run fault_flag nominal.bin --fault-flag 3:$FAULT_AT:$FLAG_S
    step run ctl wait --mode RUN --no-fault
    step hold ctl wait --mode HOLD --fault
    step held_state ctl state
    step resume_early ctl send resume
    step reset_early ctl send fault_reset
    sleep $FLAG_S
    step reset ctl send fault_reset
    step reset_state ctl state
    step resume ctl send resume
    step rerun ctl wait --mode RUN --cycles-more 1 --no-fault
    finish
}

# A second drive simulator as joint 2 joins the running bus: its boot-up message
# (node 2 booted while OPERATIONAL) names it.
sc_duplicate() {
    start_run fault_duplicate nominal.bin
    # after the start slew: the host measures the quick stop against a steady phase rate
    step run ctl wait --mode RUN --cycle-ge 1 --settled --no-fault
    bg "$D/fw2.log" vsafw $FW_COMMON --joints 2
    held
}

# Error frames (linux/can/error.h): a controller problem (RX error warning) and a
# protocol violation are counted while the run goes on; bus-off freezes.
sc_bus_errors() {
    start_run fault_bus_errors nominal.bin
    step run ctl wait --mode RUN --cycle-ge 2 --no-fault
    step warning cansend "$IF" 20000004#0004000000000000
    step protocol cansend "$IF" 20000088#0000020800000000
    step protocol2 cansend "$IF" 20000088#0000020800000000
    step running ctl wait --mode RUN --cycle-ge 3 --no-fault
    step errors ctl state
    step bus_off cansend "$IF" 20000040#0000000000000000
    held
}

# The bus takes no frames: a plug qdisc (sch_plug) queues 160 bytes (10 frames),
# then the kernel refuses every send with ENOBUFS, as a full TX queue does on a
# controller that cannot get frames out. Removed after 0.2 s (the queued frames
# are dropped, never echoed nor seen by anyone: vcan echo=1, as a controller's
# queue at bus-off; with tc's own time in the VM the bus took no frames for 400 ms):
# the drives' RPDO deadline and heartbeat consumer widened to 1 s, so that they
# keep running and what this measures is the executor's freeze.
# Adding or removing a root qdisc parks the device on noop_qdisc while it swaps,
# which drops what is sent meanwhile and reports it sent (NET_XMIT_CN, which
# can_send turns into success): frames truly lost, that the executor rightly
# counts dropped (in this VM 89 of 20,000 frames over 80 swaps, none without).
# plug_outage NAME [release]: the plug added and removed on the running
# executor; with `release` the plug is in place before the run, passing
# everything (release_indefinite, a wide limit), so the outage is only
# `change`s, which swap nothing: narrowed to 160 bytes and blocked, then after
# 0.2 s its queue let out in order, and removed once the executor has stopped.
# Every frame the transport took then reaches the bus, late, and none is dropped.
plug_outage() {
    rel=${2:-}
    if [ "$rel" = release ]; then
        "$TC" qdisc add dev "$IF" root plug limit 1000000
        "$TC" qdisc change dev "$IF" root plug release_indefinite
    fi
    start_run "$1" nominal.bin -- --drive-timeout-ms 1000
    step run ctl wait --mode RUN --cycle-ge 2 --no-fault
    mark plug 40
    if [ "$rel" = release ]; then
        "$TC" qdisc change dev "$IF" root plug limit 160
        step plug "$TC" qdisc change dev "$IF" root plug block
        sleep 0.2
        step release "$TC" qdisc change dev "$IF" root plug release_indefinite
    else
        step plug "$TC" qdisc add dev "$IF" root plug limit 160
        sleep 0.2
        step unplug "$TC" qdisc del dev "$IF" root
    fi
    mark unplug 41
    held
    if [ "$rel" = release ]; then step unplug "$TC" qdisc del dev "$IF" root; fi
}
sc_tx_full() { plug_outage fault_tx_full; }
sc_tx_release() { plug_outage fault_tx_release release; }

# A bad table or period is refused, and so is a drive refusing its configuration:
# nothing runs, nothing is enabled, no SYNC.
sc_bad_table() {
    begin bad_table
    dump
    sleep 0.3
    fw
    sleep 0.2
    step corrupt vsaexec $EXEC_COMMON --table "$IN/corrupt.bin" --period "$PERIOD"
    step truncated vsaexec $EXEC_COMMON --table "$IN/truncated.bin" --period "$PERIOD"
    step too_fast vsaexec $EXEC_COMMON --table "$IN/nominal.bin" --period 0.2
    sleep 0.3
    finish
    # node 2 aborts the write of its following error window (0x6065)
    begin sdo_refused
    dump
    sleep 0.3
    fw --sdo-refuse 2:0x6065:0:0x06090030
    sleep 0.2
    exec_args
    step run vsaexec $EXEC_COMMON --table "$IN/nominal.bin" --period "$PERIOD" --cycles 1
    sleep 0.3
    finish
}

# Hot swap: a continuous table accepted at the cycle boundary, a discontinuous one refused.
sc_hot_swap() {
    start_run hot_swap nominal.bin
    step run ctl wait --mode RUN --cycle-ge 2 --no-fault
    step before ctl state
    step swap_ok ctl send swap 0 "$IN/bump.bin"
    step after_ok ctl wait --mode RUN --cycle-ge 4 --no-fault
    step swap_bad ctl send swap 0 "$IN/offset.bin"
    step swap_corrupt ctl send swap 0 "$IN/corrupt.bin"
    step after_bad ctl wait --mode RUN --cycle-ge 5 --no-fault
    finish
}

# Operator control over LCM: hold (a quick stop) and resume; messages with a stale
# run id or another executor's name are rejected and counted.
sc_control() {
    start_run control nominal.bin
    step run ctl wait --mode RUN --cycle-ge 2 --no-fault
    step stale_run_id ctl send hold --run-id 1
    step wrong_target ctl send hold --target vsa-other
    step hold ctl send hold
    step held ctl wait --mode HOLD
    sleep 0.3
    step resume ctl send resume
    step resumed ctl wait --mode RUN --cycles-more 2
    finish
}

# Loop stalls (SIGSTOP/SIGCONT of vsaexec) of 20, 100 and 500 ms mid-cycle, at
# --vmax 4 (the path needs 3.77 rad/s at 1 s): the phase slips and no target
# steps beyond vmax x command period; 20 and 100 ms slip within --overrun-periods
# 25 (200 ms); 500 ms is beyond it and quick-stops with OVERRUN. The watchdog
# (100 periods, 800 ms) and the drives' timeouts (1 s) are wider, so that the
# overrun bound is what the long stall trips.
stall() {  # stall MS SECONDS CODE: marker frames 1FFFFFFE#CODE before the stop, #(CODE+1) after the continue
    step "pre_$1" ctl wait --mode RUN --no-fault
    sleep 0.4
    mark "stop_$1" "$3"
    kill -STOP "$EXEC"
    sleep "$2"
    kill -CONT "$EXEC"
    mark "cont_$1" "$(printf %02X $((0x$3 + 1)))"
}
sc_stalls() {
    start_run stalls nominal.bin -- --vmax 4 --overrun-periods 25 --watchdog-periods 100 --drive-timeout-ms 1000
    step run ctl wait --mode RUN --cycle-ge 2 --no-fault
    stall 20 0.02 10
    step after_20 ctl wait --mode RUN --cycles-more 1 --no-fault
    stall 100 0.1 20
    step after_100 ctl wait --mode RUN --cycles-more 1 --no-fault
    stall 500 0.5 30
    held
}

ALL="nominal arbitrary_start period_change absolute faults flag duplicate bus_errors tx_full tx_release
 bad_table hot_swap control stalls"
for s in ${*:-$ALL}; do
    "sc_$s"
done
echo "scenarios done"
