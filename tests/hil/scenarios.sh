#!/bin/sh
# The HIL scenarios of issue 6 (tests/hil/README.md), run by tests/hil/hil.py in
# the VM or directly on a vcan host; the host checks what lands in $HIL_OUT
# (tests/hil/test_scenarios.py). One run, several scenarios, one directory each:
#   $HIL_OUT/<scenario>/exec.log  fw.log  lcm.log  [candump.log]  steps.env  <step>.txt
# steps.env has one line per step, NAME_rc=N; <step>.txt the step's output.
# Usage: scenarios.sh [SCENARIO...]   (default: all)
set -u
IF=$HIL_IFACE
IN=$HIL_IN
OUT=$HIL_OUT
LCM='udpm://239.255.76.67:7667?ttl=0'
NAME=vsa
# Rates and margins. The emulated VM (TCG, on a shared 2-core host) cannot hold a
# 1 kHz loop with commands at 500 Hz (measured: half the ticks overran, 68 ms
# latencies, the joints' 20 ms SYNC timeout tripped), and on a loaded host it
# stalls whole processes for up to 150 ms. So the scenarios run the same protocol
# at 250 Hz / 125 Hz (2 loop ticks per command period, as by default), and widen
# what a stall trips: the executor's feedback watchdog is 100 ticks (400 ms;
# default 50), the joints' SYNC timeout 800 ms (vsafw is told a 12.5 Hz command
# rate, its timeout being 10 command periods) and their following-error limit
# 1 rad (default 0.3; a stalled loop skips ticks and its command jumps ahead).
# Each can be overridden from the environment.
RATE=${HIL_RATE:-250}
CMD_RATE=${HIL_CMD_RATE:-125}
WATCHDOG_TICKS=${HIL_WATCHDOG_TICKS:-100}
FW_FOLLOW=${HIL_FW_FOLLOW:-1.0}
WATCHDOG_MS=$((WATCHDOG_TICKS * 1000 / RATE))
EXEC_COMMON="--can $IF --lcm $LCM --name $NAME --rate $RATE --cmd-rate $CMD_RATE --watchdog-ms $WATCHDOG_MS"
FW_COMMON="--can $IF --cmd-rate ${HIL_FW_CMD_RATE:-12.5} --follow-limit $FW_FOLLOW"
PERIOD=1.0
echo "rates: loop $RATE Hz, commands $CMD_RATE Hz, watchdog $WATCHDOG_TICKS ticks ($WATCHDOG_MS ms), follow limit $FW_FOLLOW rad" > "$OUT/config.txt"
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
    echo "== $1"
    # logs go to RAM first (writes over 9p in the emulated VM are slow), copied at the end
    T=/tmp/hil-$1
    rm -rf "$T"
    mkdir -p "$T"
    bg "$D/lcm-logger.txt" lcm-logger -q -f "--lcm-url=$LCM" "$T/lcm.log"
}
dump() { bg "$T/candump.log" candump -d -L "$IF"; }
# with error frames too (all data frames: 0:0; every error class: #FFFFFFFF)
dump_err() { bg "$T/candump.log" candump -d -L "$IF,0:0,#FFFFFFFF"; }
finish() {  # stops the executor (SIGTERM), then everything else; records exit codes
    if [ -n "${EXEC:-}" ]; then
        kill -TERM "$EXEC" 2>/dev/null
        wait "$EXEC"
        echo "exec_exit=$?" >> "$D/steps.env"
    fi
    sleep 0.5
    for p in $PIDS; do kill -INT "$p" 2>/dev/null; done
    for p in $PIDS; do wait "$p" 2>/dev/null; done
    cp "$T"/* "$D"/
    EXEC=
}
fw() { bg "$D/fw.log" vsafw $FW_COMMON "$@"; FW=$LAST; }
exec_bg() { bg "$D/exec.log" vsaexec $EXEC_COMMON "$@"; EXEC=$LAST; }

# start_run NAME DUMP TABLE FW_OPTIONS...: a scenario directory, the bus recorded
# by DUMP (dump, dump_err or none), the joints (vsafw FW_OPTIONS) and the executor
# on $IN/TABLE at $PERIOD; the next steps talk to it over LCM.
start_run() {
    begin "$1"
    [ "$2" = none ] || "$2"
    table=$3
    shift 3
    sleep 0.5
    fw "$@"
    exec_bg --table "$IN/$table" --period "$PERIOD"
}
# held: wait for the HOLD a fault must lead to, record the state, end the scenario
held() {
    step hold ctl wait --mode HOLD --fault
    sleep 1
    step state ctl state
    finish
}

# ---------------------------------------------------------------- scenarios

# Nominal: several cycles, controlled stop at a cycle boundary; the bus recorded.
sc_nominal() {
    start_run nominal dump nominal.bin
    step run ctl wait --mode RUN --cycle-ge 5
    step state ctl state
    step stop ctl send stop
    step stopped ctl wait --mode STOPPED
    finish
}

# Start from an arbitrary position: the joints power up far from the path's start.
sc_arbitrary_start() {
    start_run arbitrary_start dump nominal.bin --init "-1.2,1.3,-0.9,0.1,1.4,0.2"
    step ramp ctl wait --mode RAMP_IN
    step run ctl wait --mode RUN --cycle-ge 3
    finish
}

# Period change mid-run: 1.0 s -> 0.7 s, then back to 1.3 s; then one too short.
sc_period_change() {
    start_run period_change dump nominal.bin
    step run ctl wait --mode RUN --cycle-ge 1
    step faster ctl send period 0.7
    step cycles_fast ctl wait --mode RUN --cycle-ge 4
    step slower ctl send period 1.3
    step cycles_slow ctl wait --mode RUN --cycle-ge 6
    step too_fast ctl send period 0.2
    step state ctl state
    finish
}

# Each injected fault ends in a safe hold, reported on LCM.
fault() {  # fault NAME FW_OPTIONS...
    name=$1
    shift
    start_run "fault_$name" dump nominal.bin "$@"
    step run ctl wait --mode RUN --cycle-ge 1
    held
}
sc_faults() {
    # vsafw's clock starts with it; the executor has finished its first cycle
    # after about 3.5 s in the VM (start-up, ramp, one 1 s cycle): faults at 6 s.
    fault silent  --silence-after 6@2
    # stuck: channel 1 swings 1.2 rad per cycle, so it leaves a 0.5 rad
    # following-error limit within a cycle wherever it sticks
    fault stuck   --stuck 1:6 --follow-limit 0.5
    fault flag    --fault-flag 3:6
    # joint 1's feedback 60 ms late (7.5 command periods; fresh means <= 2) from 6 s on,
    # once the executor runs: late from the very start it would never see fresh
    # feedback and wait in WAIT_FEEDBACK (it never moves) instead of holding.
    fault delayed --delay 60@1 --faults-after 6
    # VSA actuator 2 reports 1.5 rad off from 6 s on (its table limits: the path's
    # range +- 0.3 rad; limited.bin; the joints power up at the path's start)
    start_run fault_range dump limited.bin --init "$(cat "$IN/limited.init")" --fb-offset 5:6:1.5
    step run ctl wait --mode RUN --cycle-ge 1
    held
    # 20 % of joint 2's feedback lost: keeps running (watchdog 100 ticks), counted
    start_run fault_drop dump nominal.bin --drop 0.2@2
    step run ctl wait --mode RUN --cycle-ge 3
    step state ctl state
    finish
}

# A second controller configured as joint 2 joins the running bus (it follows
# the commands too: --follow-limit 100 keeps it from faulting on its own).
sc_duplicate() {
    start_run fault_duplicate dump nominal.bin
    step run ctl wait --mode RUN --cycle-ge 1
    bg "$D/fw2.log" vsafw $FW_COMMON --joints 2 --follow-limit 100
    held
}

# Error frames (linux/can/error.h): a controller problem (RX error warning) and a
# protocol violation are counted while the run goes on; bus-off holds.
sc_bus_errors() {
    start_run fault_bus_errors dump_err nominal.bin
    step run ctl wait --mode RUN --cycle-ge 1
    step warning cansend "$IF" 20000004#0004000000000000
    step protocol cansend "$IF" 20000088#0000020800000000
    step protocol2 cansend "$IF" 20000088#0000020800000000
    step running ctl wait --mode RUN --cycle-ge 3
    step errors ctl state
    step bus_off cansend "$IF" 20000040#0000000000000000
    held
}

# The bus takes no frames: a plug qdisc (sch_plug) queues 160 bytes (10 frames),
# then the kernel refuses every send with ENOBUFS, as a full TX queue does on a
# controller that cannot get frames out. Removed after 0.3 s (the queued frames
# are dropped), well before the joints' SYNC timeout.
sc_tx_full() {
    start_run fault_tx_full dump nominal.bin
    step run ctl wait --mode RUN --cycle-ge 1
    step plug "$TC" qdisc add dev "$IF" root plug limit 160
    sleep 0.3
    step unplug "$TC" qdisc del dev "$IF" root
    held
}

# A bad table is refused: nothing runs, nothing is sent.
sc_bad_table() {
    begin bad_table
    dump
    sleep 0.5
    fw
    step corrupt vsaexec $EXEC_COMMON --table "$IN/corrupt.bin" --period "$PERIOD"
    step truncated vsaexec $EXEC_COMMON --table "$IN/truncated.bin" --period "$PERIOD"
    step too_fast vsaexec $EXEC_COMMON --table "$IN/nominal.bin" --period 0.2
    sleep 0.5
    finish
}

# Hot swap: a continuous table accepted at the cycle boundary, a discontinuous one refused.
sc_hot_swap() {
    start_run hot_swap dump nominal.bin
    step run ctl wait --mode RUN --cycle-ge 1
    step before ctl state
    step swap_ok ctl send swap 0 "$IN/bump.bin"
    step after_ok ctl wait --mode RUN --cycle-ge 3
    step swap_bad ctl send swap 0 "$IN/offset.bin"
    step swap_corrupt ctl send swap 0 "$IN/corrupt.bin"
    step after_bad ctl wait --mode RUN --cycle-ge 5
    finish
}

# Operator control over LCM: hold and resume; messages with a stale run id or
# another executor's name are rejected and counted.
sc_control() {
    start_run control dump nominal.bin
    step run ctl wait --mode RUN --cycle-ge 1
    step stale_run_id ctl send hold --run-id 1
    step wrong_target ctl send hold --target vsa-other
    step hold ctl send hold
    step held ctl wait --mode HOLD
    sleep 0.5
    step resume ctl send resume
    step resumed ctl wait --mode RUN --cycle-ge 3
    finish
}

ALL="nominal arbitrary_start period_change faults duplicate bus_errors tx_full bad_table hot_swap control"
for s in ${*:-$ALL}; do
    "sc_$s"
done
echo "scenarios done"
