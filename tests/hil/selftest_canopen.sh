#!/bin/sh
# CANopen self-test (tests/hil/README.md, "The CANopen self-test"): python-canopen
# on $HIL_IFACE, a device (LocalNode) and a master (RemoteNode) in two host Python
# processes (hilpy; hil.py --python in the VM), candump recording the bus. The
# host checks the artifacts (tests/hil/test_selftest.py). Inputs: HIL_IN holds
# selftest_canopen.py and selftest_canopen.eds.
set -u
out=$HIL_OUT
node="$HIL_IN/selftest_canopen.py"
eds="$HIL_IN/selftest_canopen.eds"
tmp=${TMPDIR:-/tmp}     # the script's and hilpy's alike
rm -f "$tmp/canopen-master.ready" "$tmp/canopen.stop"
# The log stays in RAM until the end (no 9p writes while the bus runs).
candump -d -L "$HIL_IFACE" > "$tmp/candump.log" &
dump=$!
read -r t0 _ < /proc/uptime
HIL_T0=$t0 hilpy "$node" device "$eds" "$out/device.json" > "$out/device.txt" 2>&1 &
dev=$!
HIL_T0=$t0 hilpy "$node" master "$eds" "$out/master.json" > "$out/master.txt" 2>&1
echo "master_rc=$?" > "$out/rc.txt"
read -r t1 _ < /proc/uptime
touch "$tmp/canopen.stop"
wait "$dev"
echo "device_rc=$?" >> "$out/rc.txt"
echo "uptime_start=$t0 uptime_master_done=$t1" >> "$out/rc.txt"
hilmark "$tmp/candump.log" || echo "hilmark failed"
kill "$dump"
wait "$dump"
cp "$tmp/candump.log" "$out/candump.log"
cat "$out/rc.txt" "$out/master.txt" "$out/device.txt"
echo "candump lines: $(wc -l < "$out/candump.log")"
