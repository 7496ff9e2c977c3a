"""The fault matrix: every fault the executor handles, how it is injected in the
HIL, how the executor detects it, the reaction, the bound on the time from fault
to reaction, and what LCM reports. ROWS below is the one definition. Each row
is checked by one HIL test in test_scenarios.py (real vsaexec, the CANopen
master, against vsafw's CiA 402 drives on vcan0), which measures the reaction,
records it here (record()) and fails when the reaction or its bound is missed.
After the run

    python3 tests/hil/fault_matrix.py --results build/hil/fault_matrix --out FILE

writes the Markdown table from the recorded results; `make hil-scenarios` writes
build/hil/FAULT_MATRIX.md and `make fault-matrix` copies the last run's table to
executor/FAULT_MATRIX.md (the copy in the docs). A row without a passing result
is printed as such and the script exits 1.

Reactions (executor/core/vsa_exec.h "Stops"): a quick stop (bounded
deceleration along the path, 1.5 v / amax long, then HOLD standing with the
drives enabled) where the bus works; a freeze (the set-point stops at once)
where it does not; a refused start where nothing may run. Times: command
periods are counted on the bus (SYNCs in candump's log), loop ticks from the
executor's own event log; wall-clock times are VM time and only meaningful as
upper bounds there: the emulated VM runs the protocol at 250 Hz / 125 Hz
(tests/hil/README.md).
"""
import argparse
import collections
import json
import os
import sys

Row = collections.namedtuple("Row", "key fault injected detection reaction bound lcm")

# the quick stop's own length and deceleration (executor/core/vsa_exec.h "Stops")
QS_STOP = ("standing within ceil(1.5 v / amax / T) + 1 command periods of its first decelerated SYNC (16 here: v "
           "3.77 rad/s, amax 50 rad/s^2, T 8 ms; + one per late SYNC meanwhile), deceleration at most amax + the "
           "path's own")
QS = ("quick stop within 2 command periods of the period whose frames the executor read the fault in (the next "
      "call reads it, its target in force at the SYNC after the next), and the fault's frame delivered to the "
      "executor within 3 periods of it on the bus (the VM's vcan hands frames to the executor's socket late on a "
      "loaded host; one period on an idle host); " + QS_STOP)
ROWS = [
    Row("silent", "Drive silent",
        "`vsafw --silence-after 7@2`: drive 2 stops sending and listening",
        "feedback watchdog: no TPDO1 of drive 2 for `--watchdog-periods` (50 here)",
        "quick stop of the other drives, HOLD; exit status 5",
        "quick stop within W + 4 command periods of its last TPDO1 (W = 50: the watchdog W + 1 ticks after the call "
        "that read it, the next period's target, one more for the VM's late delivery); " + QS_STOP,
        "mode QUICK_STOP, HOLD; `fault_bits` FEEDBACK_TIMEOUT; `stop_kind` QUICK"),
    Row("delayed", "Feedback delayed",
        "`vsafw --delay 600@1 --faults-after 7`: drive 1's TPDOs and heartbeats 600 ms late",
        "the gap the delay opens in drive 1's TPDO1s (a TPDO1 late by whole periods cannot be told from a timely "
        "one, PROTOCOL.md \"Timing\"): the feedback watchdog",
        "quick stop, HOLD; exit status 5",
        "as silent, from its last timely TPDO1",
        "mode HOLD, `fault_bits` FEEDBACK_TIMEOUT"),
    Row("drop", "Feedback frames dropped at a rate",
        "`vsafw --drop 0.2@2`: 20 % of drive 2's TPDOs and heartbeats lost",
        "fewer TPDO1s; the watchdog trips only on a gap of 50 command periods",
        "keep running, counted",
        "no fault while the longest gap stays below the watchdog",
        "mode RUN, `fault_bits` 0"),
    Row("stuck", "Stuck actuator",
        "`vsafw --stuck 1:7`, the drive's following error window 0.5 rad (`--drive-follow-window`): channel 1 "
        "stops moving",
        "the drive's own following error monitor (0x6065/0x6066): EMCY 0x8611, axis in Fault",
        "quick stop of the other drives, HOLD; exit status 5",
        QS,
        "mode HOLD, `fault_bits` JOINT_FAULT + EMCY, `emcy_code`/`emcy_name` FOLLOWING_ERROR, `axis_state` FAULT"),
    Row("flag", "Drive fault (then fault reset, resume)",
        "`vsafw --fault-flag 3:7:5`: drive 3 reports an error (EMCY 0x5000) for 5 s",
        "the EMCY, both axes in Fault (statusword)",
        "quick stop, HOLD; RESUME refused while latched, FAULT_RESET refused while the cause persists, accepted "
        "after (nothing moves), then RESUME ramps back and runs",
        QS,
        "mode HOLD, `fault_bits` JOINT_FAULT + EMCY, `emcy_name` DEVICE_HARDWARE, `control_reply` reasons"),
    Row("emcy", "EMCY received",
        "`vsafw --emcy 1:7:0x4210`: drive 1 sends EMCY 0x4210 (temperature), for good",
        "the EMCY frame (0x081): the drive's fault cause, its axes in Fault",
        "quick stop of the other drives, HOLD; exit status 5",
        QS,
        "mode HOLD, `fault_bits` JOINT_FAULT + EMCY, `emcy_code` 0x4210, `emcy_name` TEMPERATURE_DEVICE, "
        "`emcy_register`"),
    Row("nmt_loss", "NMT state lost",
        "`vsafw --nmt-loss 2:7`: node 2 leaves OPERATIONAL by itself (to PRE-OPERATIONAL; its PDOs stop)",
        "its heartbeat's NMT state, or its EMCY 0x8100 (the drive's reaction, 0x6007 = 1), whichever comes first",
        "quick stop of the other drives, HOLD; exit status 5",
        QS,
        "mode HOLD, `fault_bits` JOINT_FAULT + NMT_STATE, `nmt_state`"),
    Row("hb_loss", "Heartbeat lost",
        "`vsafw --hb-loss 3:7`: node 3's heartbeat stops, its PDOs go on",
        "heartbeat consumer: none for 3 heartbeat periods or `--drive-timeout-ms`, whichever is longer (400 ms here)",
        "quick stop, HOLD; exit status 5",
        "quick stop within ceil(400 ms / T) + 4 = 54 command periods of its last heartbeat (not before the "
        "consumer time); " + QS_STOP,
        "mode HOLD, `fault_bits` JOINT_FAULT + HEARTBEAT, `joint_faults`"),
    Row("duplicate", "Duplicated node",
        "a second `vsafw --joints 2` joins the running bus: a second node 2",
        "its boot-up message: node 2 booted while OPERATIONAL (NMT state); two TPDO1 per SYNC in 3 of 16 command "
        "periods and SYNCs of another master count as DUPLICATE_NODE (tests/runtime)",
        "quick stop, HOLD; exit status 5",
        "as a drive's own fault, from its boot-up (the new node's start-up loads the VM: its boot-up reached the "
        "executor a SYNC late even on an idle host); " + QS,
        "mode HOLD, `fault_bits` JOINT_FAULT + NMT_STATE, `last_event`"),
    Row("range", "Feedback out of range",
        "`vsafw --fb-offset 5:7:1.5`: VSA actuator 2 reports 1.5 rad off (the table limits it to its path range "
        "+- 0.3 rad)",
        "a measured position beyond the table's limits + `--meas-margin` (0.05 rad)",
        "quick stop, HOLD; exit status 5",
        QS,
        "mode HOLD, `fault_bits` FEEDBACK_RANGE, `last_event`"),
    Row("overrun", "Loop stall",
        "SIGSTOP/SIGCONT of vsaexec for 500 ms (and 20, 100 ms), `--overrun-periods 25`, `--vmax 4`",
        "one core call per wake-up: a call that lost more than `--overrun-periods` command periods latches OVERRUN; "
        "a shorter stall slips the phase (`slipped_ticks`)",
        "quick stop, HOLD (shorter stalls: run on, late); no target step beyond vmax x T ever",
        "quick stop within 3 command periods of the first SYNC after the stall; " + QS_STOP,
        "mode HOLD, `fault_bits` OVERRUN, `slipped_ticks`, `last_event`"),
    Row("bus_errors", "Bus errors (error frames)",
        "`cansend` of error frames: controller problem (RX warning), protocol violation",
        "CAN_RAW_ERR_FILTER: every error frame received, counted, the first of each class named",
        "keep running, counted",
        "no fault; every injected frame counted",
        "mode RUN, `can_err_frames`, `last_event`"),
    Row("bus_off", "Bus-off",
        "`cansend` of a bus-off error frame (class 0x040)",
        "error frame with CAN_ERR_BUSOFF",
        "freeze (the bus does not work: no controlled stop reaches the drives), HOLD, each drive sent the target "
        "it has; exit status 5",
        "standing within 3 command periods of the error frame (read by the next call, its target in force at the "
        "SYNC after the next, one more for the VM's late delivery), no deceleration",
        "mode HOLD, `stop_kind` FREEZE, `fault_bits` CAN_BUS, `can_err_frames`, `last_event`"),
    Row("tx_full", "TX queue full (ENOBUFS)",
        "`tc qdisc add dev vcan0 root plug limit 160`: the bus takes no frames, 10 queue, then every send fails "
        "with ENOBUFS; removed after 0.2 s, dropping the queued frames (vcan `echo=1`: echoed, and seen by anyone, "
        "only once out of the queue)",
        "a drive's next target beyond the step bound from the one it has (its frames lost), or 40 failed sends "
        "in a row, whichever first; each failure counted in `can_tx_fail`",
        "freeze, HOLD, each drive sent the target it has (the last RPDO1 whose own echo came back; nothing while "
        "its last one may still go out): the set-point the core reached meanwhile and the frames dropped with the "
        "queue never reach it; exit status 5",
        "ceil(40 / 7) command periods (SYNC, 3 RPDO1, 3 RPDO3 each) + 1 tick after the first failed send "
        "(executor ticks; plus the ticks a stall skipped, counted as overruns); when the bus takes frames again, "
        "each drive's first new target the last it had before the outage, exactly, no target step beyond vmax x T, "
        "then the drives' targets stand",
        "mode HOLD, `stop_kind` FREEZE, `fault_bits` CAN_BUS, `can_tx_fail`, `last_event`"),
    Row("sdo_refused", "SDO configuration refused",
        "`vsafw --sdo-refuse 2:0x6065:0:0x06090030`: node 2 aborts the write of its following error window",
        "the SDO abort answering the write (PROTOCOL.md \"Start-up\")",
        "start refused: exit status 4, the node, object, value and abort code named; nothing enabled",
        "no NMT start, no SYNC, no PDO after the abort; the drives PRE-OPERATIONAL, Switch on disabled",
        "none (the start ends before LCM runs); the message on stderr"),
    Row("start_outside_limits", "Start position outside the limits",
        "`vsafw --init 4.2,...` with abs_limits.bin (phi1 in [-3.8, 3.8] rad)",
        "the absolute measured position against the table's limits + `--meas-margin` at the ramp's start",
        "start refused: exit status 4; the drives held where they stand",
        "no target moves",
        "START refused; the message on stderr"),
    Row("period_too_fast", "Period too fast",
        "`--period 0.2` at start; `period 0.2` over LCM while running (the table needs 0.377 s at `--vmax` 10)",
        "max abs(dphi/du) / period > `--vmax` on some channel",
        "refused: at start nothing runs (exit status 4, not one frame of the master sent); running: the period is "
        "kept",
        "control reply within 0.5 s of the request (VM); the period target unchanged",
        "`control_reply` accepted=false with the reason, `ctrl_rejected`"),
    Row("swap_discontinuous", "Table swap not continuous",
        "`swap` over LCM to a table whose position at u = 0 differs",
        "the new table's position and slope at u = 0 against the running one (1e-4 rad, 1e-2 rad)",
        "refused, the running table kept",
        "control reply within 0.5 s of the request (VM); `table_crc` unchanged",
        "`control_reply` accepted=false with the channel, `table_swaps_refused`"),
    Row("lcm_hold", "Operator hold over LCM",
        "`hold` on `<name>.control` with the executor's run id",
        "control message accepted (name and run id match)",
        "quick stop, HOLD standing enabled; `resume` (no FAULT_RESET needed) ramps back",
        "quick stop within 0.25 s of the request's `utime` (VM: LCM delivery and scheduling); " + QS_STOP,
        "mode QUICK_STOP, HOLD; `fault_bits` HOLD_REQUEST; `stop_kind` QUICK; `control_reply`"),
]
KEYS = [r.key for r in ROWS]


def results_dir():
    return os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                        "build", "hil", "fault_matrix")


def clear(d=None):
    """Removes the results of an earlier run."""
    d = d or results_dir()
    os.makedirs(d, exist_ok=True)
    for f in os.listdir(d):
        if f.endswith(".json"):
            os.remove(os.path.join(d, f))


def record(key, measured, ok, bound_value=None, d=None):
    """Records one row's measurement: `measured` a short text with the figure(s),
    `ok` whether the reaction happened within its bound."""
    assert key in KEYS, key
    d = d or results_dir()
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, key + ".json"), "w") as f:
        json.dump({"key": key, "measured": measured, "ok": bool(ok), "bound_value": bound_value}, f)


def load(d):
    out = {}
    for k in KEYS:
        p = os.path.join(d, k + ".json")
        if os.path.exists(p):
            out[k] = json.load(open(p))
    return out


def table(results, source=""):
    """The Markdown document: one row per fault, measured figures from `results`."""
    lines = ["# Fault matrix", "",
             "Generated by `tests/hil/fault_matrix.py` from the results of the vcan HIL tests "
             "(`make hil-scenarios`, tests/hil/test_scenarios.py)%s. Each row is one test that fails "
             "when the reaction or its bound is missed. Command periods are counted on the bus "
             "(SYNCs in candump's log), ticks in the executor; the VM runs the loop at 250 Hz "
             "and SYNC at 125 Hz (8 ms per command period, T), and wall-clock figures are VM time, "
             "so they are upper bounds, not real-time evidence (tests/hil/README.md). Where the bus "
             "works a fault ends in a quick stop (bounded deceleration along the path, then HOLD "
             "standing, the drives enabled); where it does not, in a freeze; a start that may not "
             "run is refused." % source, "",
             "| fault | injected (HIL) | detection | reaction | bound | measured | reported on LCM | test |",
             "|---|---|---|---|---|---|---|---|"]
    for r in ROWS:
        res = results.get(r.key)
        measured = res["measured"] if res else "not measured"
        verdict = ("pass" if res["ok"] else "**FAIL**") if res else "**not run**"
        cells = [r.fault, r.injected, r.detection, r.reaction, r.bound, measured, r.lcm, verdict]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    lines += ["", "Fault bits are those of `vsa.exec_state_t` (lcmtypes/exec_state_t.lcm); `last_event` "
              "carries the executor's words for the latest event, the same line it logs on stderr."]
    return "\n".join(lines) + "\n"


def static_part(doc):
    """The table's rows without the measured and verdict columns: what must not
    drift between the definition here and the copy in the docs."""
    rows = []
    for line in doc.splitlines():
        if line.startswith("| ") and not line.startswith("| fault |"):
            cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
            rows.append(cells[:5] + cells[6:7])
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default=results_dir(), help="directory of the recorded rows")
    ap.add_argument("--out", required=True, help="Markdown file to write")
    ap.add_argument("--source", default="", help="text naming the run, put into the header")
    a = ap.parse_args()
    res = load(a.results)
    doc = table(res, a.source)
    tmp = a.out + ".tmp"
    with open(tmp, "w") as f:
        f.write(doc)
    os.replace(tmp, a.out)
    missing = [k for k in KEYS if k not in res or not res[k]["ok"]]
    print("fault matrix: %d of %d rows measured and within their bounds -> %s%s"
          % (len(KEYS) - len(missing), len(KEYS), a.out, ("; missing or failed: " + ", ".join(missing)) if missing else ""))
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
