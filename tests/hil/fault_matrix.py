"""The fault matrix of issue 7: every fault the executor handles, how it is
detected, the reaction, the bound on the time from fault to reaction, and what
LCM reports. ROWS below is the one definition. Each row is checked by one HIL
test in test_scenarios.py (real vsaexec against vsafw on vcan0), which measures
the reaction, records it here (record()) and fails when the reaction or its bound
is missed. After the run

    python3 tests/hil/fault_matrix.py --results build/hil/fault_matrix --out FILE

writes the Markdown table from the recorded results; `make hil-scenarios` writes
build/hil/FAULT_MATRIX.md and `make fault-matrix` copies the last run's table to
executor/FAULT_MATRIX.md (the copy in the docs). A row without a passing result
is printed as such and the script exits 1.

Times: command periods are counted on the bus (SYNC sequence numbers in candump's
log), loop ticks from the executor's own event log, wall-clock times are VM time
(CLOCK_REALTIME in the guest) and only meaningful as upper bounds there: the
emulated VM runs the protocol at 250 Hz / 125 Hz (tests/hil/README.md).
"""
import argparse
import collections
import json
import os
import sys

Row = collections.namedtuple("Row", "key fault injected detection reaction bound lcm")

ROWS = [
    Row("silent", "Joint controller silent",
        "`vsafw --silence-after 6@2`: joint 2 stops sending and listening",
        "feedback watchdog: no fresh FB_J2 for `--watchdog-ms` (100 ticks here)",
        "HOLD (set-point frozen, speed 0), exit status 5",
        "ceil((W + 1 + n) / n) + 1 command periods after its last fresh feedback (W watchdog ticks, n ticks per "
        "command period: 53 here)",
        "mode HOLD, `fault_bits` FEEDBACK_TIMEOUT, `last_event`"),
    Row("delayed", "Feedback delayed",
        "`vsafw --delay 60@1 --faults-after 6`: joint 1's frames 60 ms (7.5 command periods) late",
        "`seq_echo` older than 2 command periods: stale, counted, not fresh; the watchdog trips",
        "HOLD, exit status 5",
        "as silent, from the last fresh FB_J1",
        "mode HOLD, `fault_bits` FEEDBACK_TIMEOUT + STALE, `can_rx_stale`"),
    Row("drop", "Feedback frames dropped at a rate",
        "`vsafw --drop 0.2@2`: 20 % of joint 2's frames lost",
        "fewer fresh frames; the watchdog only trips on a gap of 100 ticks",
        "keep running, counted",
        "no hold while the longest gap stays below the watchdog",
        "mode RUN, `fault_bits` 0, `can_rx` lower"),
    Row("stuck", "Stuck actuator",
        "`vsafw --stuck 1:6 --follow-limit 0.5`: channel 1 stops moving",
        "the joint reports FAULT (following error) in FB_J1",
        "HOLD, exit status 5",
        "3 command periods after the FB reporting FAULT",
        "mode HOLD, `fault_bits` JOINT_FAULT, `joint_state`, `joint_faults`"),
    Row("flag", "Joint fault flag",
        "`vsafw --fault-flag 3:6`: joint 3 raises its fault flag",
        "FB_J3 `state` FAULT, fault bit 0",
        "HOLD, exit status 5",
        "3 command periods after the FB reporting FAULT",
        "mode HOLD, `fault_bits` JOINT_FAULT, `joint_faults`"),
    Row("duplicate", "Duplicated node",
        "a second `vsafw --joints 2` joins the running bus: two controllers answer as joint 2",
        "two FB_J2 for one SYNC in 3 of the last 16 command periods (one alone is CAN's double reception); "
        "SYNC/CMD of a second executor count the same way (tests/runtime)",
        "HOLD, exit status 5",
        "4 command periods after the first duplicated FB",
        "mode HOLD, `fault_bits` DUPLICATE_NODE, `last_event`"),
    Row("bus_errors", "Bus errors (error frames)",
        "`cansend` of error frames: controller problem (RX warning), protocol violation",
        "CAN_RAW_ERR_FILTER: every error frame received, counted, the first of each class named",
        "keep running, counted",
        "no hold; every injected frame counted",
        "mode RUN, `can_err_frames`, `last_event`"),
    Row("bus_off", "Bus-off",
        "`cansend` of a bus-off error frame (class 0x040)",
        "error frame with CAN_ERR_BUSOFF",
        "HOLD, exit status 5",
        "2 command periods after the error frame",
        "mode HOLD, `fault_bits` CAN_BUS, `can_err_frames`, `last_event`"),
    Row("tx_full", "TX queue full (ENOBUFS)",
        "`tc qdisc add dev vcan0 root plug limit 160`: the bus takes no frames, 10 queue, then every send "
        "fails with ENOBUFS; removed after 0.3 s",
        "40 failed sends in a row (10 command periods of 4 frames), each counted in `can_tx_fail`",
        "HOLD, exit status 5",
        "10 command periods + 1 tick after the first failed send (executor ticks; plus the ticks a stall "
        "skipped, counted as overruns)",
        "mode HOLD, `fault_bits` CAN_BUS, `can_tx_fail`, `last_event`"),
    Row("range", "Feedback out of range",
        "`vsafw --fb-offset 5:6:1.5`: VSA actuator 2 reports 1.5 rad off (the table limits it to its "
        "path range +- 0.3 rad)",
        "a measured position beyond the table's limits + `--meas-margin` (0.05 rad)",
        "HOLD, exit status 5",
        "3 command periods after the first FB out of range",
        "mode HOLD, `fault_bits` FEEDBACK_RANGE, `last_event`"),
    Row("period_too_fast", "Period too fast",
        "`--period 0.2` at start; `period 0.2` over LCM while running (the table needs 0.377 s at `--vmax` 10)",
        "max abs(dphi/du) / period > `--vmax` on some channel",
        "refused: at start nothing runs (exit status 4, not one frame sent); running: the period is kept",
        "control reply within 0.5 s of the request (VM); the period target unchanged",
        "`control_reply` accepted=false with the reason, `ctrl_rejected`"),
    Row("swap_discontinuous", "Table swap not continuous",
        "`swap` over LCM to a table whose position at u = 0 differs",
        "the new table's position and slope at u = 0 against the running one (1e-4 rad, 1e-2 rad)",
        "refused, the running table kept",
        "control reply within 0.5 s of the request (VM); `table_crc` unchanged",
        "`control_reply` accepted=false with the channel, `table_swaps_refused`"),
    Row("lcm_hold", "Emergency hold over LCM",
        "`hold` on `<name>.control` with the executor's run id",
        "control message accepted (name and run id match)",
        "HOLD at once (set-point frozen, speed 0); `resume` ramps back",
        "HOLD on the bus within 0.25 s of the request's `utime` (VM: LCM delivery and scheduling)",
        "mode HOLD, `fault_bits` HOLD_REQUEST, `control_reply`"),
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
             "(SYNC sequence numbers), ticks in the executor; the VM runs the loop at 250 Hz "
             "and commands at 125 Hz (8 ms per command period), and wall-clock figures are VM time, "
             "so they are upper bounds, not real-time evidence (tests/hil/README.md)." % source, "",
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
