#!/bin/sh
# Sanitizer run of the runtime (test_runtime_sanitizers.py), inside a private
# network namespace: a sanitized vsaexec (ASan+UBSan or TSan) against the ASan
# vsafw on the loopback bus, driven over LCM through every control path.
# Timing is not the point here: no real-time scheduling, generous watchdogs.
# usage: san_scenario.sh OUTDIR VSAEXEC VSAFW RTCTL NOMINAL BUMP OFFSET
set -u
OUT=$1 EXEC=$2 FW=$3 RTCTL=$4 NOMINAL=$5 BUMP=$6 OFFSET=$7
LCM='udpm://239.255.76.67:7667?ttl=0'
mkdir -p "$OUT"
: > "$OUT/steps.env"
step() { n=$1; shift; "$@" > "$OUT/$n.txt" 2>&1; echo "${n}_rc=$?" >> "$OUT/steps.env"; }
C="$RTCTL --lcm $LCM --name san --timeout 30"
"$FW" --no-rt --can loop:san --duration 120 > "$OUT/fw.txt" 2> "$OUT/fw.err" &
FWP=$!
sleep 0.3
"$EXEC" --no-rt --watchdog-ms 1000 --overrun-periods 500 --following-window 1.0 --drive-timeout-ms 1000 --drive-follow-window 1.0 --table "$NOMINAL" --can loop:san \
    --lcm "$LCM" --name san --period 1 \
    > "$OUT/exec.txt" 2> "$OUT/exec.err" &
EX=$!
step run $C wait --mode RUN --cycle-ge 1
step period $C send period 1.2
step swap $C send swap 0 "$BUMP"
step swap_bad $C send swap 0 "$OFFSET"
step garbage $C garbage
step stale $C send hold --run-id 7
step hold $C send hold
step resume $C send resume
step rerun $C wait --mode RUN
step stop $C send stop_now
step stopped $C wait --mode STOPPED
kill -TERM $EX; wait $EX; echo "exec_exit=$?" >> "$OUT/steps.env"
kill -TERM $FWP; wait $FWP; echo "fw_exit=$?" >> "$OUT/steps.env"
