#!/bin/sh
# Harness self-test (tests/hil/README.md): frames between CAN_RAW sockets on
# $HIL_IFACE, recorded by candump; the host checks the artifacts
# (tests/hil/test_selftest.py). Runs the same in the VM and directly.
set -u
out=$HIL_OUT
tmp=${TMPDIR:-/tmp}
uname -r > "$out/uname.txt"
# The log stays in RAM until the end: a candump writing each line over 9p falls
# seconds behind the bus on a loaded host.
candump -d -L "$HIL_IFACE" > "$tmp/candump.log" &
dump=$!
sleep 1
for i in 0 1 2 3 4 5 6 7 8 9; do
    cansend "$HIL_IFACE" "12$i#DEADBEEF0$i" || echo "cansend $i failed"
done
canpingpong "$HIL_IFACE" 20000 7f0 > "$out/pingpong.txt"
echo "pingpong_rc=$?" >> "$out/pingpong.txt"
# the project's transport (executor/can): a peer's frame is not an own echo
canecho "$HIL_IFACE" 200 > "$out/canecho.txt" 2>&1
echo "canecho_rc=$?" >> "$out/canecho.txt"
# The end marker, once logged, makes the host's count exact (logged + dropped == sent).
hilmark "$tmp/candump.log" || echo "hilmark failed"
kill "$dump"
wait "$dump"
cp "$tmp/candump.log" "$out/candump.log"
# LCM on the loopback multicast route: a control message hilctl publishes
# (nobody answers it) must land in lcm-logger's log, decoded on the host.
lcm-logger -q -f "$out/lcm.log" &
logger=$!
sleep 1
hilctl --name hiltest --timeout 2 send period 1.25 /hil/in/none --run-id 4242 > "$out/hilctl.txt" 2>&1
echo "hilctl_rc=$?" >> "$out/hilctl.txt"
sleep 1
kill -INT "$logger"
wait "$logger"
cat "$out/pingpong.txt" "$out/canecho.txt" "$out/hilctl.txt"
echo "candump lines: $(wc -l < "$out/candump.log")"
