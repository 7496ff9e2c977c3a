#!/bin/sh
# LCM scenarios for test_runtime_lcm.py, run inside a private network namespace
# (ENVIRONMENT.md) with only loopback: vsaexec and vsafw on the user-space
# loopback bus, lcm-logger recording, rtctl sending control messages.
# usage: lcm_scenario.sh OUTDIR BIN RTCTL NOMINAL BUMP OFFSET CORRUPT
set -u
OUT=$1 BIN=$2 RTCTL=$3 NOMINAL=$4 BUMP=$5 OFFSET=$6 CORRUPT=$7
LCM='udpm://239.255.76.67:7667?ttl=0'
mkdir -p "$OUT"
: > "$OUT/steps.env"
step() {  # step NAME CMD...
    n=$1; shift
    "$@" > "$OUT/$n.txt" 2>&1
    echo "${n}_rc=$?" >> "$OUT/steps.env"
}
C="$RTCTL --lcm $LCM --name rt1 --timeout 15"
# the drives' margins against this shared machine's stalls, as in test_runtime_loop.py:
# RPDO deadline and heartbeat consumer times 400 ms, following error window 1 rad
# (default 0.3; a stalled loop catches up its ticks and the command jumps ahead: CI
# once saw joints 1 and 3 fault on it just before scenario B's fault flag); the
# executor's watchdog 400 ms. The master writes them into the drives at start.
MARGINS="--watchdog-ms 400 --overrun-periods 200 --following-window 1.0 --drive-timeout-ms 400 --drive-follow-window 1.0"
lcm-logger -q -f --lcm-url="$LCM" "$OUT/lcm.log" > "$OUT/logger.txt" 2>&1 &
LOGGER=$!
sleep 0.3

# A: control messages, accepted and rejected; hot swap; hold and resume. The recorder at
# SCHED_FIFO 60 where permitted (a loop-bus node's queue holds 10 frames; SYNC carries
# no counter that would show what a slow recorder lost)
RT=""
chrt -f 60 true 2>/dev/null && RT="chrt -f 60"
recorded_run() {  # recorded_run X: bus loop:lcmX recorded to busX.log, vsafw, vsaexec (DUMP, FW, EX)
    $RT "$BIN/vsacan" dump "loop:lcm$1" > "$OUT/bus$1.log" &
    DUMP=$!
    "$BIN/vsafw" --can "loop:lcm$1" --duration 60 > "$OUT/fw$1.txt" 2>&1 &
    FW=$!
    sleep 0.2
    "$BIN/vsaexec" --table "$NOMINAL" --can "loop:lcm$1" --lcm "$LCM" --name rt1 $MARGINS --period 0.5 \
        > "$OUT/exec$1.txt" 2> "$OUT/exec$1.err" &
    EX=$!
}
recorded_run A
step run $C wait --mode RUN --cycle-ge 1
step before $C state
step period_ok $C send period 0.7
step period_short $C send period 0.01
step stale_id $C send hold --run-id 5
step wrong_target $C send hold --target other
step unknown $C send 42
step garbage $C garbage
step swap_ok $C send swap 0 "$BUMP"
step swapped $C wait --swaps-ge 1
step swap_offset $C send swap 0 "$OFFSET"
step swap_corrupt $C send swap 0 "$CORRUPT"
step hold $C send hold
step held $C wait --mode HOLD
step resume $C send resume
step rerun $C wait --mode RUN
step stop $C send stop
step stopped $C wait --mode STOPPED
step final $C state
kill -TERM $EX; wait $EX; echo "execA_exit=$?" >> "$OUT/steps.env"
kill -TERM $FW; wait $FW
kill -TERM $DUMP; wait $DUMP

# B: a drive's error (EMCY 0x5000 for 1 s) -> quick stop, HOLD; RESUME is refused while the fault
# is latched; FAULT_RESET is refused while the drive's cause persists, accepted once it has gone
# (the drive's fault reset, the faults cleared, no motion); then RESUME runs again
"$BIN/vsafw" --can loop:lcmB --duration 60 --fault-flag 2:2.5:1 > "$OUT/fwB.txt" 2>&1 &
FW=$!
sleep 0.2
"$BIN/vsaexec" --table "$NOMINAL" --can loop:lcmB --lcm "$LCM" --name rt1 $MARGINS --period 0.5 > "$OUT/execB.txt" 2> "$OUT/execB.err" &
EX=$!
step b_hold $C wait --mode HOLD
step b_resume_early $C send resume
step b_reset_early $C send fault_reset
sleep 1.5
step b_reset $C send fault_reset
step b_reset_state $C state
step b_resume $C send resume
step b_rerun $C wait --mode RUN
kill -TERM $EX; wait $EX; echo "execB_exit=$?" >> "$OUT/steps.env"
kill -TERM $FW; wait $FW

# F: bus-off (an error frame; the loop bus itself goes on working) -> freeze, HOLD with CAN_BUS,
# each drive sent the target it has; one FAULT_RESET clears it, RESUME ramps from where the
# drives stand and runs again
recorded_run F
step f_run $C wait --mode RUN --cycle-ge 1
step f_busoff "$BIN/vsacan" send loop:lcmF 20000040#0000000000000000
step f_hold $C wait --mode HOLD --fault
sleep 0.3
step f_held $C state
step f_reset $C send fault_reset
step f_reset_state $C state
step f_resume $C send resume
step f_rerun $C wait --mode RUN
step f_cycle $C wait --mode RUN --cycle-ge 3
kill -TERM $EX; wait $EX; echo "execF_exit=$?" >> "$OUT/steps.env"
kill -TERM $FW; wait $FW
kill -TERM $DUMP; wait $DUMP

# D: --wait-start: READY until an LCM start arrives
"$BIN/vsafw" --can loop:lcmD --duration 60 > "$OUT/fwD.txt" 2>&1 &
FW=$!
sleep 0.2
"$BIN/vsaexec" --table "$NOMINAL" --can loop:lcmD --lcm "$LCM" --name rt1 $MARGINS --period 0.5 --wait-start \
    > "$OUT/execD.txt" 2> "$OUT/execD.err" &
EX=$!
step d_ready $C wait --mode READY
sleep 0.5
step d_still_ready $C state
step d_start $C send start
step d_run $C wait --mode RUN
step d_start_again $C send start
kill -TERM $EX; wait $EX; echo "execD_exit=$?" >> "$OUT/steps.env"
kill -TERM $FW; wait $FW

# E: --wait-start with joint 2's drive in fault from power-up: START is answered only when the
# start has an outcome, refused after --start-timeout with the joint named; the executor stays READY
"$BIN/vsafw" --can loop:lcmE --duration 60 --fault-flag 2:0 > "$OUT/fwE.txt" 2>&1 &
FW=$!
sleep 0.2
"$BIN/vsaexec" --table "$NOMINAL" --can loop:lcmE --lcm "$LCM" --name rt1 $MARGINS --period 0.5 --wait-start \
    --start-timeout 1 > "$OUT/execE.txt" 2> "$OUT/execE.err" &
EX=$!
step e_ready $C wait --mode READY
step e_start $C send start
step e_after $C state
kill -TERM $EX; wait $EX; echo "execE_exit=$?" >> "$OUT/steps.env"
kill -TERM $FW; wait $FW

# C: a URL that raises the TTL is warned about
"$BIN/vsaexec" --table "$NOMINAL" --can loop:lcmC --lcm 'udpm://239.255.76.67:7667?ttl=1' --name rtc \
    --duration 0.3 --boot-timeout 0.1 > "$OUT/execC.txt" 2>&1
sleep 0.5
kill -INT $LOGGER; wait $LOGGER
echo done >> "$OUT/steps.env"
