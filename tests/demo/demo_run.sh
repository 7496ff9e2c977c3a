#!/bin/sh
# make demo, on vcan0 (tests/hil/hil.py runs this directly or in the VM):
# the firmware simulator and the executor play the planned table for a few
# cycles; candump records the bus. Inputs: $HIL_IN/table.bin. Outputs in $HIL_OUT.
# The emulated VM cannot hold 1 kHz (tests/hil/README.md, "Rates and margins"),
# so the demo runs the same protocol at 250 Hz with SYNC at 125 Hz and the
# margins of the HIL scenarios (tests/hil/scenarios.sh): feedback watchdog and
# overrun bound 50 command periods (400 ms), the drives' RPDO deadline and
# heartbeat consumer 400 ms, following windows 1 rad. Inputs: also
# $HIL_IN/vsa_drive.eds, the drives' object dictionary.
set -u
IF=${HIL_IFACE:-vcan0}
RATE=${DEMO_RATE:-250}
CMD=${DEMO_CMD_RATE:-125}
CYCLES=${DEMO_CYCLES:-3}
PERIOD=${DEMO_PERIOD:-2}
candump -d -L "$IF" > "$HIL_OUT/candump.log" 2> "$HIL_OUT/candump.err" &
DUMP=$!
vsafw --can "$IF" --eds "$HIL_IN/vsa_drive.eds" --duration $((CYCLES * PERIOD + 20)) \
  > "$HIL_OUT/vsafw.out" 2> "$HIL_OUT/vsafw.err" &
FW=$!
sleep 0.5
vsaexec --table "$HIL_IN/table.bin" --can "$IF" --lcm none --rate "$RATE" --cmd-rate "$CMD" \
  --watchdog-periods 50 --overrun-periods 50 --drive-timeout-ms 400 --following-window 1.0 \
  --drive-follow-window 1.0 --start-timeout 10 --period "$PERIOD" --cycles "$CYCLES" > "$HIL_OUT/vsaexec.out" 2> "$HIL_OUT/vsaexec.err"
RC=$?
kill "$FW" 2>/dev/null
wait "$FW" 2>/dev/null
sleep 0.3
kill "$DUMP" 2>/dev/null
wait "$DUMP" 2>/dev/null
echo "vsaexec exit $RC"
cat "$HIL_OUT/vsaexec.out"
exit $RC
