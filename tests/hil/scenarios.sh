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
# The executor's run options common to every scenario; --period 1 s cycles.
EXEC_COMMON="--can $IF --lcm $LCM --name $NAME --rate 1000"
PERIOD=1.0
W=60   # generous wall-clock limit for any one wait in the emulated VM, seconds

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
    bg "$D/lcm-logger.txt" lcm-logger -q -f -l "$LCM" "$D/lcm.log"
    LOGGER=$LAST
}
finish() {  # stops the executor (SIGTERM), then everything else; records exit codes
    if [ -n "${EXEC:-}" ]; then
        kill -TERM "$EXEC" 2>/dev/null
        wait "$EXEC"
        echo "exec_exit=$?" >> "$D/steps.env"
    fi
    sleep 0.5
    for p in $PIDS; do kill -INT "$p" 2>/dev/null; done
    for p in $PIDS; do wait "$p" 2>/dev/null; done
    EXEC=
}
fw() { bg "$D/fw.log" vsafw --can "$IF" "$@"; FW=$LAST; }
exec_bg() { bg "$D/exec.log" vsaexec $EXEC_COMMON "$@"; EXEC=$LAST; }

# ---------------------------------------------------------------- scenarios

# Nominal: several cycles, controlled stop at a cycle boundary; the bus recorded.
sc_nominal() {
    begin nominal
    bg "$D/candump.log" candump -d -L "$IF"
    sleep 0.5
    fw
    exec_bg --table "$IN/nominal.bin" --period "$PERIOD"
    step run ctl wait --mode RUN --cycle-ge 4
    step state ctl state
    step stop ctl send stop
    step stopped ctl wait --mode STOPPED
    finish
}

# Start from an arbitrary position: the joints power up far from the path's start.
sc_arbitrary_start() {
    begin arbitrary_start
    fw --init "-1.2,1.3,-0.9,0.1,1.4,0.2"
    exec_bg --table "$IN/nominal.bin" --period "$PERIOD"
    step ramp ctl wait --mode RAMP_IN
    step run ctl wait --mode RUN --cycle-ge 2
    finish
}

# Period change mid-run: 1.0 s -> 0.7 s, then back to 1.3 s.
sc_period_change() {
    begin period_change
    bg "$D/candump.log" candump -d -L "$IF"
    sleep 0.5
    fw
    exec_bg --table "$IN/nominal.bin" --period "$PERIOD"
    step run ctl wait --mode RUN --cycle-ge 1
    step faster ctl send period 0.7
    step cycles_fast ctl wait --mode RUN --cycle-ge 4
    step slower ctl send period 1.3
    step cycles_slow ctl wait --mode RUN --cycle-ge 6
    step too_fast ctl send period 0.01
    step state ctl state
    finish
}

# Each injected fault ends in a safe hold, reported on LCM.
fault() {  # fault NAME FW_OPTIONS...
    begin "fault_$1"
    shift
    bg "$D/candump.log" candump -d -L "$IF"
    sleep 0.5
    fw "$@"
    exec_bg --table "$IN/nominal.bin" --period "$PERIOD"
    step run ctl wait --mode RUN --cycle-ge 1
    step hold ctl wait --mode HOLD --fault
    sleep 1
    step state ctl state
    finish
}
sc_faults() {
    # vsafw's clock starts with it; the executor is in RUN after about 1.5 s.
    fault silent   --silence-after 3@2
    fault stuck    --stuck 1:3
    fault flag     --fault-flag 3:3
    fault delayed  --delay 60@1
}

# A bad table is refused: nothing runs, nothing is sent.
sc_bad_table() {
    begin bad_table
    bg "$D/candump.log" candump -d -L "$IF"
    sleep 0.5
    fw
    step corrupt vsaexec $EXEC_COMMON --table "$IN/corrupt.bin" --period "$PERIOD"
    step truncated vsaexec $EXEC_COMMON --table "$IN/truncated.bin" --period "$PERIOD"
    step too_fast vsaexec $EXEC_COMMON --table "$IN/nominal.bin" --period 0.01
    sleep 0.5
    finish
}

# Hot swap: a continuous table accepted at the cycle boundary, a discontinuous one refused.
sc_hot_swap() {
    begin hot_swap
    fw
    exec_bg --table "$IN/nominal.bin" --period "$PERIOD"
    step run ctl wait --mode RUN --cycle-ge 1
    step before ctl state
    step swap_ok ctl send swap 0 "$IN/bump.bin"
    step after_ok ctl wait --mode RUN --cycle-ge 3
    step swap_bad ctl send swap 0 "$IN/offset.bin"
    step swap_corrupt ctl send swap 0 "$IN/corrupt.bin"
    step after_bad ctl wait --mode RUN --cycle-ge 5
    finish
}

ALL="nominal arbitrary_start period_change faults bad_table hot_swap"
for s in ${*:-$ALL}; do
    "sc_$s"
done
echo "scenarios done"
