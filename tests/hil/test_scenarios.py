"""The HIL scenarios, checked from the host (tests/hil/README.md, "The scenarios").

One harness run (one VM boot here) runs tests/hil/scenarios.sh: the real
build/bin/vsaexec, the CANopen master, against build/bin/vsafw's CiA 402 drives
on vcan0, with candump and lcm-logger recording. The tests below check what
came back: the bus decoded with cantools against executor/protocol/vsa.dbc,
the targets against `vsatable dump`, the executor's state on LCM. Bounds are
in command periods counted by SYNC on the bus, derived from the options the
scenarios ran with (config.txt) and the core's documented formulas
(executor/core/vsa_exec.h); wall-clock bounds only as generous limits inside the
emulated VM.
"""
import collections
import functools
import json
import math
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

import cia301
import fault_matrix
import hil
import hilcheck
import lcmlog

REPO = hil.REPO
BIN = os.path.join(REPO, "build", "bin")
VSAEXEC, VSAFW = (os.path.join(BIN, n) for n in ("vsaexec", "vsafw"))
HILCTL = os.path.join(REPO, "build", "hil", "hilctl")
VSATABLE = os.path.join(BIN, "vsatable")      # builds, validates and samples the tables
EDS = os.path.join(REPO, "executor", "protocol", "vsa_drive.eds")
OUT = os.path.join(REPO, "build", "hil", "scenarios")
INP = os.path.join(REPO, "build", "hil", "scenarios-in")
NAME = "vsa"

RANGE_MARGIN = 0.3      # limited.bin: phi5's limits around its path range, rad
ABS_LIMIT = 3.8         # abs_limits.bin: phi1 and phi3 in [-3.8, 3.8] rad
CRANK_TURNS, CRANK_OFFSET = 3, 2.5   # abs_crank.init: phi1 3 turns and 2.5 rad from the table's start


def _run(cmd, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, **kw)
    assert r.returncode == 0, "%s failed (%d): %s%s" % (" ".join(cmd), r.returncode, r.stdout, r.stderr)
    return r.stdout


def path_rows(variant="nominal"):
    """[(t, phi1..phi6)] of a path CSV (make_path.py)."""
    import csv
    with open(os.path.join(INP, variant + ".csv")) as f:
        return [(float(r["t"]), *(float(r["phi%d" % k]) for k in range(1, 7))) for r in csv.DictReader(f)]


def phi5_limits():
    """limited.bin's limits of phi5: its range on the nominal path +- RANGE_MARGIN."""
    phi5 = [r[5] for r in path_rows()]
    return min(phi5) - RANGE_MARGIN, max(phi5) + RANGE_MARGIN


def make_inputs():
    """Tables for the scenarios, built from synthetic CSVs with vsatable, and the drives' EDS."""
    shutil.rmtree(INP, ignore_errors=True)
    os.makedirs(INP)
    for v in ("nominal", "bump", "offset", "crank"):
        csv = os.path.join(INP, v + ".csv")
        _run(["python3", os.path.join(hil.HERE, "make_path.py"), "--variant", v, csv])
        if v != "crank":
            _run([VSATABLE, "build", "--csv", csv, "--out", os.path.join(INP, v + ".bin")])
            _run([VSATABLE, "validate", os.path.join(INP, v + ".bin")])
    good = open(os.path.join(INP, "nominal.bin"), "rb").read()
    bad = bytearray(good)
    bad[len(bad) // 2] ^= 0x40           # one flipped bit in the knot data: checksum fails
    open(os.path.join(INP, "corrupt.bin"), "wb").write(bad)
    open(os.path.join(INP, "truncated.bin"), "wb").write(good[: len(good) // 2])
    for f in ("corrupt.bin", "truncated.bin"):
        r = subprocess.run([VSATABLE, "validate", os.path.join(INP, f)], capture_output=True)
        assert r.returncode != 0, "the table reader accepted %s" % f
    # limited.bin: nominal with VSA actuator 2 (phi5) limited to its path range +- 0.3 rad;
    # the drives power up at the path's start (0 would be outside phi5's limits: start refused)
    lo, hi = phi5_limits()
    with open(os.path.join(INP, "limited.init"), "w") as f:
        f.write(",".join("%.6f" % x for x in path_rows()[0][1:]))
    _run([VSATABLE, "build", "--csv", os.path.join(INP, "nominal.csv"), "--out", os.path.join(INP, "limited.bin"),
          "--limit", "phi5=%.6f,%.6f" % (lo, hi)])
    # abs_limits.bin: nominal with phi1 and phi3 limited to +-ABS_LIMIT (joints that may stand beyond +-pi)
    _run([VSATABLE, "build", "--csv", os.path.join(INP, "nominal.csv"), "--out", os.path.join(INP, "abs_limits.bin"),
          "--limit", "phi1=%g,%g" % (-ABS_LIMIT, ABS_LIMIT), "--limit", "phi3=%g,%g" % (-ABS_LIMIT, ABS_LIMIT)])
    # abs_crank.bin: the crank path (phi1 winding 1); its drive powers up CRANK_TURNS turns and
    # CRANK_OFFSET rad (less than half a turn) from the table's start
    _run([VSATABLE, "build", "--csv", os.path.join(INP, "crank.csv"), "--out", os.path.join(INP, "abs_crank.bin")])
    with open(os.path.join(INP, "abs_crank.init"), "w") as f:
        f.write("%.6f,0,0,0,0,0" % (path_rows("crank")[0][1] + 2 * math.pi * CRANK_TURNS + CRANK_OFFSET))
    for t in ("nominal", "limited", "abs_limits", "abs_crank"):
        with open(os.path.join(INP, t + ".dump.csv"), "w") as f:
            f.write(_run([VSATABLE, "dump", "--csv", "--samples", "4000", os.path.join(INP, t + ".bin")]))
    shutil.copyfile(EDS, os.path.join(INP, "vsa_drive.eds"))
    return [os.path.join(INP, f) for f in ("nominal.bin", "bump.bin", "offset.bin", "corrupt.bin", "truncated.bin",
                                           "limited.bin", "limited.init", "abs_limits.bin", "abs_crank.bin",
                                           "abs_crank.init", "vsa_drive.eds")]


@pytest.fixture(scope="module")
def run():
    for b in (VSAEXEC, VSAFW, VSATABLE, HILCTL):
        assert os.path.isfile(b), "%s missing: make %s" % (b, os.path.relpath(b, REPO))
    inputs = make_inputs()
    fault_matrix.clear()
    if os.environ.get("HIL_REUSE") == "1":   # developers: check the artifacts of the last run again
        return json.load(open(os.path.join(OUT, "hil-summary.json")))
    s = hil.run(os.path.join(hil.HERE, "scenarios.sh"), OUT,
                bins=[VSAEXEC, VSAFW, HILCTL, shutil.which("lcm-logger")], inputs=inputs, timeout=900)
    print("harness summary:", json.dumps(s))
    assert s["rc"] == 0, open(os.path.join(OUT, "console.log")).read()[-4000:]
    return s


# ---------------------------------------------------------------- artifacts

MODE = {n: i for i, n in enumerate(["INIT", "WAIT_FEEDBACK", "READY", "RAMP_IN", "RUN", "STOPPING", "STOPPED",
                                    "HOLD", "FAULT", "QUICK_STOP"])}
STOP_NONE, STOP_NORMAL, STOP_QUICK, STOP_FREEZE = range(4)          # exec_state_t STOP_*
AXIS_OPERATION_ENABLED, AXIS_FAULT = 4, 7                          # exec_state_t AXIS_*
# lcmtypes/exec_state_t.lcm FAULT_*
FAULT_FEEDBACK_TIMEOUT, FAULT_JOINT_FAULT, FAULT_CAN_BUS = 1, 2, 16
FAULT_OVERRUN, FAULT_HOLD_REQUEST, FAULT_FEEDBACK_RANGE = 128, 512, 2048
FAULT_NMT_STATE, FAULT_HEARTBEAT, FAULT_EMCY = 8192, 16384, 32768
LCM_TYPES = {".state": "exec_state_t", ".control_reply": "control_reply_t", ".control": "control_t"}
FW_LAG_S = 0.005        # vsafw --lag default: first-order lag of every actuator
# Scheduling allowance: the emulated VM stalls processes for tens of ms on a loaded
# host; 20 ms of path motion is allowed on top of the physics in the tracking bounds.
STALL_S = 0.020
# A fault a drive reports (EMCY, statusword, heartbeat state, an out-of-range
# position) in command period n reaches the core in the next call, at the
# latest the first of period n + 1 (SYNC first, then receive); the target that
# call computes is in force at SYNC n + 2. Counted from the command period
# whose frames the call read (vsaexec logs it with the mode change, "(period
# m)"), the executor's own reaction: the first decelerated target within this
# many command periods, on any host.
REACT_PERIODS = 2
# In the VM the frame's way to the executor adds to that: vcan hands every frame
# to its receivers through CPU 0's backlog (README "One order of frames"),
# asynchronously to the sender, and beside two CPU hogs a frame logged before
# SYNC n + 1 reached the executor's socket only after the call that sent SYNC
# n + 1 (or n + 2) had read it (the VM's CPU 0 preempted by the host). Measured
# 0-1 command periods on an idle host, up to 2 beside two hogs; this bound
# tells a late frame from a lost one. On real SocketCAN hardware the driver
# delivers within the period. Both figures go into the fault matrix.
DELIVERY_PERIODS = 3
# Rows whose cause is in the executor itself (a stall) have no delivery: the
# first decelerated target within this many periods of the cause on the bus.
DETECT_PERIODS = 3
# The watchdog counts wall-clock ticks from the call that read a drive's last
# TPDO1 (after SYNC n: at the latest the first call of period n + 1) and trips
# when they exceed W command periods (vsa_exec.h: W x ticks + 1 ticks), the
# target of the next period-ending call in force at the SYNC after: W + 3; plus
# the VM's late delivery of that last TPDO1 (one period, DELIVERY_PERIODS): W + 4.
WATCHDOG_EXTRA_PERIODS = 4
# TX queue full: a freeze after this many failed sends in a row (executor/linux/loop.c
# TX_FAIL_HOLD_PERIODS x 4), counted in loop ticks by the executor.
TX_FAIL_FRAMES = 40
# Requests over LCM, in the VM: delivery (UDP multicast on loopback) and
# scheduling of three processes; a reply, and the quick stop's onset, within these.
LCM_REPLY_BOUND_S = 0.5
LCM_HOLD_BOUND_S = 0.25


@functools.lru_cache(maxsize=None)
def config():
    """What scenarios.sh ran with (its config.txt), as numbers, with the derived
    command period (s), loop tick (s) and loop ticks per command period."""
    c = {}
    for line in open(os.path.join(OUT, "config.txt")):
        k, _, v = line.strip().partition("=")
        if k:
            c[k] = float(v)
    c["T"] = 1.0 / c["cmd_rate"]
    c["tick"] = 1.0 / c["rate"]
    c["ticks"] = int(round(c["rate"] / c["cmd_rate"]))
    return c


def exec_option(name, opt):
    """The value of vsaexec option opt in a scenario (the last one given wins, as
    vsaexec takes them; exec_args.txt records them), as a float."""
    toks = text(name, "exec_args.txt").split()
    i = max(k for k, t in enumerate(toks) if t == opt)
    return float(toks[i + 1])


def sc(name):
    return os.path.join(OUT, name)


def steps(name):
    return hilcheck.read_steps(sc(name))


def text(name, f):
    return open(os.path.join(sc(name), f)).read()


def summary(name, f="exec.log"):
    s = hilcheck.parse_summary(text(name, f), "vsaexec")
    assert s, "no summary line in %s/%s" % (name, f)
    return s


def fw_summary(name, f="fw.log"):
    s = hilcheck.parse_summary(text(name, f), "vsafw")
    assert s, "no vsafw summary in %s/%s" % (name, f)
    return s


@functools.lru_cache(maxsize=None)
def lcm(name):
    d = lcmlog.decode(os.path.join(sc(name), "lcm.log"), LCM_TYPES)
    assert d["undecodable"] == 0
    return d


def states(name):
    return [m for _t, m in lcm(name)[".state"]]


@functools.lru_cache(maxsize=None)
def bus(name):
    """The scenario's bus (hilcheck.Bus) and candump's drop count."""
    frames, dropped = hilcheck.read_candump(os.path.join(sc(name), "candump.log"))
    return hilcheck.Bus(frames, dbc()), dropped


@functools.lru_cache(maxsize=None)
def dbc():
    return hilcheck.load_dbc()


@functools.lru_cache(maxsize=None)
def table_info(table):
    """Per channel of a table: max |dphi/du| (rad per unit phase), winding, limits (`vsatable info`)."""
    out = _run([VSATABLE, "info", os.path.join(INP, table + ".bin")])
    rows = re.findall(r"^\s+phi(\d)\s+.*?\s(-?\d+)\s+\[(\S+), (\S+)\]\s+\S+\s+(\S+)\s+\S+$", out, re.M)
    assert len(rows) == 6, out
    return {"slope": [float(r[4]) for r in rows], "winding": [int(r[1]) for r in rows],
            "limits": [(float(r[2]), float(r[3])) for r in rows]}


@functools.lru_cache(maxsize=None)
def path(table="nominal"):
    return hilcheck.PathSampler.from_dump(os.path.join(INP, table + ".dump.csv"), table_info(table)["winding"])


def path_accel_peak(table="nominal"):
    """max |d2phi/du2| per channel, rad per unit phase squared, from the table's dense dump."""
    u, _phi, dphi = hilcheck.read_path_csv(os.path.join(INP, table + ".dump.csv"))
    d = np.asarray(dphi)
    return np.abs(np.diff(np.vstack([d, d[:1]]), axis=0)).max(axis=0) / (u[1] - u[0])


def marks(b):
    """{code: (n, t)} of the scenario's marker frames (scenarios.sh mark, hilcheck.ID_MARK)."""
    return b.marks


# ---------------------------------------------------------------- bounds from the core's formulas

def step_bound(vmax):
    """Largest change of a channel's target between two SYNCs (executor/core/vsa_exec.h
    "The step bound"): cmd_period_ticks x (floor(vmax x tick) + 1) counts, in rad."""
    c = config()
    vcounts = vmax / hilcheck.RAD_PER_COUNT
    return c["ticks"] * (math.floor(vcounts * c["tick"]) + 1) * hilcheck.RAD_PER_COUNT


def smoothstep(x):
    """The slews' and stops' s(x) = 3x^2 - 2x^3 (vsa_phase.c): a stop's call i of S
    advances r0 (1 - s(i / S))."""
    return 3 * x * x - 2 * x ** 3


def quick_stop_ticks(table, rate_per_s, amax):
    """The quick stop's length S in ticks from the phase rate r (cycles/s) it starts at
    (vsa_exec.h "Stops": S = ceil(1.5 max_c slope_c r / (amax_c tick^2)), i.e. 1.5 v / amax)."""
    c = config()
    v = max(table_info(table)["slope"]) * rate_per_s
    return math.ceil(1.5 * v / amax / c["tick"])


# ---------------------------------------------------------------- the bus, checked in every scenario

def following_channels(joints_out=()):
    """Channels of the drives that still follow targets (not of the joints in joints_out)."""
    return [c for c in range(6) if c % 3 not in joints_out]


def phase_track(b, table, chans, n0=None, n1=None):
    """[(n, u, dist)] per period of SYNCs n0..n1 with a new target for the drives of
    the given channels: the path phase nearest the targets on those channels."""
    p = path(table)
    drives = {c % 3 for c in chans}
    out = []
    for per in b.periods:
        if (n0 is not None and per.n < n0) or (n1 is not None and per.n > n1) or not drives <= per.new:
            continue
        u, d = p.nearest_phase(per.pos, chans)
        out.append((per.n, u, d))
    return out


def steps_between(b):
    """[(n, step[6], valid[6])]: the change of every target from SYNC n-1 to n; valid
    where the axis was Operation enabled at both and its drive's targets are whole
    (a new one at n, or none at n-1 either: the master stopped sending to it)."""
    out = []
    for a, p in zip(b.periods, b.periods[1:]):
        if p.n - a.n == 1:
            ok = [a.enabled[c] and p.enabled[c] and (c % 3 in p.new or c % 3 not in a.new) for c in range(6)]
            out.append((p.n, np.abs(p.pos - a.pos), ok))
    return out


MOVING = ["nominal", "arbitrary_start", "period_change", "abs_beyond_plus_pi", "abs_beyond_minus_pi",
          "abs_crank_turns", "fault_silent", "fault_delayed", "fault_stuck", "fault_emcy", "fault_nmt_loss",
          "fault_hb_loss", "fault_range", "fault_drop", "fault_flag", "fault_duplicate", "fault_bus_errors",
          "fault_tx_full", "fault_tx_release", "hot_swap", "control", "stalls"]


@pytest.mark.parametrize("name", MOVING)
def test_bus_decodes_and_no_target_steps_beyond_vmax(run, name):
    """Every scenario's bus, decoded with cantools against the DBC: only the
    profile's identifiers (PROTOCOL.md "PDO plan"; SDO, the harness's markers),
    every frame decodes, candump lost at most 1 %; and between two SYNCs no
    target of an enabled axis moves by more than the step bound (vsa_exec.h: its
    vmax x command period, plus one count per tick for rounding), the velocity
    offsets (RPDO3, mapped at 125 Hz) never beyond vmax: whatever the loop's
    timing, stalls, faults and stops included. (An axis not Operation enabled is
    exempt: its target mirrors its own position, which a disabled drive ignores.)"""
    b, dropped = bus(name)
    assert not b.other, ["0x%03X" % o[2] for o in b.other][:10]
    assert dropped <= 0.01 * len(b.frames), "candump lost %d of %d frames" % (dropped, len(b.frames))
    vmax = exec_option(name, "--vmax")
    bound = step_bound(vmax)
    st = steps_between(b)
    # fault_tx_full included: the first SYNC after the outage follows the last one
    # before it, and the drives see the step between their targets at the two
    assert len(st) > 100
    worst = max((s[c], n, c) for n, s, en in st for c in range(6) if en[c])
    vel = [np.abs(p.vel).max() for p in b.periods if p.vel is not None]
    print("%s: %d SYNCs, %d frames (candump lost %d); largest target step between SYNCs %.5f rad (phi%d at SYNC %d; "
          "bound %.5f = vmax %.3g x %.0f ms + rounding); largest velocity offset %.3f rad/s"
          % (name, len(b.sync_t), len(b.frames), dropped, worst[0], worst[2] + 1, worst[1], bound, vmax,
             config()["T"] * 1e3, max(vel) if vel else float("nan")))
    assert worst[0] <= bound + 1e-12
    assert vel and max(vel) <= vmax + 2 * hilcheck.RAD_PER_COUNT


# ---------------------------------------------------------------- nominal

def mode_sequence(name, f="exec.log"):
    return re.findall(r"^vsaexec: mode \w+ -> (\w+)", text(name, f), re.M)


def test_nominal_runs_cycles_and_stops_at_boundary(run):
    st = steps("nominal")
    assert st["settled_rc"] == 0 and st["run_rc"] == 0 and st["stop_rc"] == 0 and st["stopped_rc"] == 0, st
    assert st["exec_exit"] == 0
    s = states("nominal")
    assert max(m.cycle for m in s) >= 3
    assert all(m.fault_bits == 0 for m in s), [m.last_event for m in s if m.fault_bits]
    # in order, each once (the event log names every transition; the 50 Hz state may
    # miss a short mode): wait for feedback, ramp, run, stop, stopped
    seq = mode_sequence("nominal")
    assert seq[:5] == ["WAIT_FEEDBACK", "RAMP", "RUN", "STOPPING", "STOPPED"], seq
    modes = [m.mode for m in s]
    assert modes.index(MODE["RAMP_IN"]) < modes.index(MODE["RUN"]) < modes.index(MODE["STOPPED"])
    stopped = [m for m in s if m.mode == MODE["STOPPED"]]
    assert all(min(m.phase, 1 - m.phase) < 1e-6 for m in stopped), stopped[0].phase
    sm = summary("nominal")
    print("nominal: %s cycles, %s of %s ticks missed (emulated VM; slipped_ticks %s, the phase slips), "
          "modes %s" % (sm["cycles"], sm["overruns"], sm["ticks"], sm["slipped_ticks"], seq))
    assert sm["overruns"] == sm["slipped_ticks"] and sm["faults"] == "0x0"


def test_nominal_canopen_start_and_stop_on_the_bus(run):
    """PROTOCOL.md "Start-up" on the bus: per drive NMT reset communication, its
    boot-up, the SDO configuration (every request answered, no abort; 74 steps at
    125 Hz with RPDO3: 71 writes and 3 checked reads, each write read back: 145
    requests), NMT start, then the CiA 402 walk by controlword (Shutdown, Switch
    on, Enable operation, each confirmed by the statusword) before the first
    target moves; at exit Disable voltage and NMT pre-operational. SYNC only once
    every drive is started."""
    b, _d = bus("nominal")
    t_sync0 = b.sync_t[0]
    for j in range(3):
        node = j + 1
        resets = [t for _n, t, cs, nd in b.nmt if cs == 0x82 and nd == node]
        boots = [t for _n, t, s in b.hb[j] if s == cia301.BOOTUP]
        assert resets and boots and boots[-1] > resets[0], (node, resets, boots)
        req = [(t, d) for _n, t, jj, d in b.sdo_req if jj == j]
        resp = [(t, d) for _n, t, jj, d in b.sdo_resp if jj == j]
        aborts = [d.hex() for _t, d in resp if d[0] == 0x80]
        assert len(req) == len(resp) == 145 and not aborts, (node, len(req), len(resp), aborts)
        writes = sum(1 for _t, d in req if d[0] & 0xE0 == 0x20)
        assert writes == 71, (node, writes)
        start = [t for _n, t, cs, nd in b.nmt if cs == 0x01 and nd in (0, node)]
        assert start and start[0] > req[-1][0] and start[0] < t_sync0 + 0.5, (node, start)
        for a in (0, 1):
            c = hilcheck.channel(j, a)
            cws = [w for _n, t, w in b.cw[c] if t > start[0]]
            walk = [w for k, w in enumerate(cws) if k == 0 or cws[k - 1] != w]
            assert walk[:3] == [0x06, 0x07, 0x0F], (node, a, [hex(w) for w in walk])
            assert walk[-1] == 0x00, "Disable voltage at exit: %r" % [hex(w) for w in walk]
            seen = [w for _n, t, w in b.sw[c]]
            for what in (hilcheck.SW_SWITCH_ON_DISABLED, hilcheck.SW_OPERATION_ENABLED):
                assert any(hilcheck.sw_is(w, what) for w in seen), (node, a, [hex(w) for w in seen])
    pre = [t for _n, t, cs, nd in b.nmt if cs == 0x80]
    assert pre and pre[-1] > b.sync_t[-1], "NMT pre-operational at exit"
    # the targets stand until every axis is Operation enabled
    first_move = next(p for a, p in zip(b.periods, b.periods[1:]) if np.abs(p.pos - a.pos).max() > 0)
    assert all(first_move.enabled), first_move
    print("nominal start: 3 x 145 SDO requests answered, no abort; NMT start %.0f ms before the first SYNC; "
          "the CiA 402 walk 0x06, 0x07, 0x0F on every axis; first target moves at SYNC %d, all axes enabled"
          % ((t_sync0 - start[0]) * 1e3, first_move.n))


def test_nominal_message_counts_and_rates(run):
    """Per SYNC: one RPDO1 and one RPDO3 per drive, one TPDO1 per drive in return;
    heartbeats of the drives and the master at 10 Hz; statuswords at least every
    100 ms (TPDO2 event timer)."""
    c = config()
    b, _d = bus("nominal")
    n_sync = len(b.sync_t)
    assert n_sync > 3 * c["cmd_rate"] * c["period"]
    complete = sum(1 for p in b.periods if p.complete)
    assert complete >= 0.99 * len(b.periods) - 2
    vel = sum(1 for p in b.periods if p.vel is not None)
    assert vel >= len(b.periods) - 2, "RPDO3 (velocity offsets) every SYNC at 125 Hz"
    span = b.sync_t[-1] - b.sync_t[0]
    for j in range(3):
        fb = [n for n, t, _p in b.tpdo1[j] if b.sync_t[0] < t <= b.sync_t[-1]]
        assert abs(len(fb) - n_sync) <= 0.02 * n_sync + 10, (j, len(fb), n_sync)
        hb = [t for _n, t, s in b.hb[j] if s == cia301.OPERATIONAL]
        assert 8 < len(hb) / span < 12, "heartbeat of drive %d at %.1f Hz" % (j + 1, len(hb) / span)
        sw = [t for _n, t, _w in b.sw[j] if b.sync_t[0] < t <= b.sync_t[-1]]
        assert max(b2 - a for a, b2 in zip(sw, sw[1:])) < 0.15 + STALL_S * 5
    hbm = [t for _n, t, s in b.hb_master if s == cia301.OPERATIONAL and b.sync_t[0] < t <= b.sync_t[-1]]
    assert 8 < len(hbm) / span < 12
    print("nominal: %d SYNCs in %.1f s (%.1f Hz), %d of %d periods with all three RPDO1, RPDO3 in %d"
          % (n_sync, span, n_sync / span, complete, len(b.periods), vel))


def run_window_n(name, b, settled=True):
    """SYNC numbers from the first RUN state with cycle >= 1 (and the period slew
    finished) to the last RUN state (LCM times mapped onto the bus's)."""
    s = states(name)
    run_ = [m for m in s if m.mode == MODE["RUN"]]
    t0 = next(m.utime for m in run_ if m.cycle >= 1 and
              (not settled or abs(m.period_s - m.period_target_s) < 1e-5)) / 1e6
    return b.sync_n_at(t0) + 2, b.sync_n_at(run_[-1].utime / 1e6) - 2


def test_nominal_targets_on_the_table_and_phase_in_whole_ticks(run):
    """Every command period in steady RUN is on the table's path (vsatable dump,
    absolute positions, < 2e-4 rad: table tolerance 1e-4, quantisation, dump
    sampling); the phase advances by the loop's ticks per SYNC: 2 ticks of
    1 / (rate x period), or 1 in the command period after a late wake-up (one
    core call per wake-up, vsa_exec.h "What one call does"), never more: no
    step after a stall. The velocity offsets are the path's speed there."""
    c = config()
    b, _d = bus("nominal")
    n0, n1 = run_window_n("nominal", b)
    tr = phase_track(b, "nominal", range(6), n0, n1)
    dev = max(d for _n, _u, d in tr)
    tick_du = 1.0 / (c["rate"] * c["period"])
    k = [((u1 - u0) % 1.0) / tick_du for (a, u0, _), (b2, u1, _) in zip(tr, tr[1:]) if b2 - a == 1]
    whole = sum(1 for x in k if abs(x - round(x)) < 0.02)
    by = collections.Counter(round(x) for x in k)
    late = int(summary("nominal")["overrun_events"])
    # velocity offsets: the table's slope at the phase, at the running rate
    u_, _phi, dphi = hilcheck.read_path_csv(os.path.join(INP, "nominal.dump.csv"))
    dphi = np.asarray(dphi)
    verr = []
    for n, u, _d in tr:
        per = b.period(n)
        if per.vel is not None:
            slope = np.array([np.interp(u, u_, dphi[:, ch], period=1.0) for ch in range(6)])
            verr.append(np.abs(per.vel - slope / c["period"]).max())
    print("nominal: %d command periods in steady RUN, max distance from the table %.2e rad; phase steps in ticks %s "
          "(%d late wake-ups in the run); velocity offsets within %.2e rad/s of the table's speed"
          % (len(tr), dev, dict(sorted(by.items())), late, max(verr)))
    assert len(tr) > 1.5 * c["cmd_rate"] * c["period"] and dev < 2e-4
    assert whole >= 0.99 * len(k) and set(by) <= {1, 2}
    assert by.get(1, 0) <= late
    assert max(verr) < 0.01


def test_nominal_tracking_error_within_bound(run):
    """Bounds: v = the path's peak speed at the period (3.8 rad/s).
    - On the bus, the position each drive samples at SYNC n (its TPDO1 after SYNC n)
      against the target in force at SYNC n: the actuators' 5 ms lag (fed forward
      by the velocity offset), so 99 % within v (lag + STALL_S), all within the
      following window.
    - The executor's own following error (LCM track_err: the measurement against
      the target in force when it was sampled, vsa_exec.h "Following window"), in
      every RUN state after the first cycle: 95 % within v (lag + STALL_S), all
      within the window. Loop stalls are in: one core call per wake-up, so a
      stall makes the run late, not the targets jump (the earlier executor
      stepped the core once per missed tick and its tracking error had to be
      judged on states clear of overruns, which a loaded host left too few of).
      The run collects at least 100 such states (scenarios.sh: hilctl
      --run-states extends the run on a loaded host, bounded, and says so)."""
    c = config()
    v = max(table_info("nominal")["slope"]) / c["period"]
    b, _d = bus("nominal")
    errs = []
    for j in range(3):
        for n, _t, pos in b.tpdo1[j]:
            per = b.period(n)
            if per is not None and all(per.enabled):
                errs.append(max(abs(pos[a] - per.pos[hilcheck.channel(j, a)]) for a in (0, 1)))
    errs.sort()
    p99, mx = errs[int(0.99 * len(errs))], errs[-1]
    b_bus = v * (FW_LAG_S + STALL_S)
    print("nominal: bus tracking error over %d TPDO1: median %.4f, p99 %.4f, max %.4f rad (bound p99 %.4f, max %.2f)"
          % (len(errs), errs[len(errs) // 2], p99, mx, b_bus, c["following_window"]))
    assert len(errs) > 3 * c["cmd_rate"] * c["period"] * 3
    assert p99 < b_bus and mx < c["following_window"]
    run_ = [m for m in states("nominal") if m.mode == MODE["RUN"] and m.cycle >= 1]
    e = sorted(max(abs(x) for x in m.track_err) for m in run_)
    e95 = e[int(0.95 * len(e))]
    ext = text("nominal", "run.txt").splitlines()[0]
    print("nominal: executor's following error (LCM) in %d RUN states: median %.4f, p95 %.4f, max %.4f rad "
          "(bound p95 %.4f); %s" % (len(e), e[len(e) // 2], e95, e[-1], b_bus, ext))
    assert len(e) >= 100, ext
    assert e95 < b_bus and e[-1] < c["following_window"]


# ---------------------------------------------------------------- start, period

def ramp_periods(b, table, start=None):
    """(first, last, all) Periods of the start-up ramp on the bus: from the last
    period before the targets move to the first on the table's start u = 0 (or
    the given start, e.g. with whole turns added; < 2e-4 rad)."""
    chans = range(6)
    i0 = next(i for i, (a, p) in enumerate(zip(b.periods, b.periods[1:])) if np.abs(p.pos - a.pos).max() > 0)
    start = path(table)(0.0) if start is None else start
    i1 = next(i for i in range(i0 + 1, len(b.periods)) if np.abs(b.periods[i].pos - start)[chans].max() < 2e-4)
    return b.periods[i0], b.periods[i1], b.periods[i0:i1 + 1]


def test_start_from_arbitrary_position(run):
    """The drives power up at (-1.2, 1.3, -0.9, 0.1, 1.4, 0.2): their first TPDO1
    says so; the targets are their positions until the ramp starts there; the ramp
    (C2, speed- and acceleration-limited to --vmax/2 and --amax/2) ends on the
    table's start, its speed 0 at both ends; then RUN with bounded tracking."""
    c = config()
    st = steps("arbitrary_start")
    assert st["ramp_rc"] == 0 and st["run_rc"] == 0, st
    init = [-1.2, 1.3, -0.9, 0.1, 1.4, 0.2]
    b, _d = bus("arbitrary_start")
    got = [b.tpdo1[c_ % 3][0][2][c_ // 3] for c_ in range(6)]
    assert np.allclose(got, init, atol=1e-5), got
    first, last, ramp = ramp_periods(b, "nominal")
    assert np.allclose(first.pos, init, atol=1e-5), first.pos
    assert all(first.enabled), "the ramp starts once every axis is enabled"
    vel = np.array([p.vel for p in ramp])
    acc = np.abs(np.diff(vel, axis=0)).max() / c["T"]
    vpk = np.abs(vel).max()
    dur = (last.n - first.n) * c["T"]
    print("arbitrary start: drives at %s; ramp of %d command periods (%.2f s) to the table's start %s, peak speed "
          "%.3f rad/s (bound %.1f), peak acceleration %.1f rad/s^2 (bound %.1f), speed at its ends %.2g / %.2g rad/s"
          % (np.round(got, 4), last.n - first.n, dur, np.round(last.pos, 4), vpk, c["vmax"] / 2, acc, c["amax"] / 2,
             np.abs(vel[0]).max(), np.abs(vel[-1]).max()))
    assert vpk <= c["vmax"] / 2 * 1.001
    # per command period the acceleration is over two core calls: no more than amax/2 on each
    assert acc <= c["amax"] / 2 * 1.01 + 2 * hilcheck.RAD_PER_COUNT / c["T"]
    assert np.abs(vel[0]).max() < 0.05 * vpk and np.abs(vel[-1]).max() < 0.05 * vpk
    s = states("arbitrary_start")
    assert all(m.fault_bits == 0 for m in s)
    e = sorted(max(abs(x) for x in m.track_err) for m in s if m.mode == MODE["RUN"] and m.cycle >= 1)
    v = max(table_info("nominal")["slope"]) / c["period"]
    assert e[int(0.95 * len(e))] < v * (FW_LAG_S + STALL_S) and e[-1] < c["following_window"]


def test_period_change_mid_run(run):
    """1.0 s -> 0.7 s -> 1.3 s over LCM: the targets reached, every command on the
    table's path, and the phase rate (1/period, to which the speed is
    proportional) changes by < 0.02 /s per command period (a switch without
    slew would be 0.43). In the command period after a late wake-up the phase
    advances one tick instead of two (one core call per wake-up) and back after
    it: such pairs are counted against the late wake-ups, not against the slew.
    The scenario runs at 0.7 s until the slew (1000 calls) is over, so the rate on
    the bus reaches 1 / 0.7 (before, the change to 1.3 s came at 60 % of the slew,
    near the 1 / 0.8 this asserted then; beside two CPU hogs it once fell short)."""
    c = config()
    st = steps("period_change")
    assert st["faster_rc"] == 0 and st["slower_rc"] == 0, st
    assert st["cycles_fast_rc"] == 0 and st["cycles_slow_rc"] == 0, st
    assert st["too_fast_rc"] == 1, "a period too short for the actuators must be refused"
    s = [m for m in states("period_change") if m.mode == MODE["RUN"]]
    targets = sorted({round(m.period_target_s, 6) for m in s})
    assert {0.7, 1.3, c["period"]} <= set(targets), targets
    assert all(m.fault_bits == 0 for m in s)
    b, _d = bus("period_change")
    n0, n1 = run_window_n("period_change", b, settled=False)
    tr = phase_track(b, "nominal", range(6), n0, n1)
    dev = max(d for _n, _u, d in tr)
    r = [((u1 - u0) % 1.0) / c["T"] if b2 - a == 1 else None for (a, u0, _), (b2, u1, _) in zip(tr, tr[1:])]
    d = [abs(y - x) for x, y in zip(r, r[1:]) if x is not None and y is not None]
    smooth = [x for x in d if x < 0.2]
    late = int(summary("period_change")["overrun_events"])
    print("period change: targets %s; %d command periods in RUN, max distance from the table %.2e rad; phase rate "
          "%.3f..%.3f /s, largest change %.4f /s per command period (bound 0.02); %d changes around a late wake-up "
          "(%d late wake-ups)" % (targets, len(tr), dev, min(x for x in r if x), max(x for x in r if x),
                                  max(smooth), len(d) - len(smooth), late))
    assert dev < 2e-4
    assert max(x for x in r if x) > 1 / 0.7 - 0.005, "the rate did not reach 1 / 0.7 s"
    assert len(smooth) >= 100 and max(smooth) < 0.02
    assert len(d) - len(smooth) <= 2 * late


# ---------------------------------------------------------------- absolute positions

ABS = {  # scenario: (table, channel, power-up position, whole turns m to the representative)
    "abs_beyond_plus_pi": ("abs_limits", 0, 3.5, 0),
    "abs_beyond_minus_pi": ("abs_limits", 2, -3.5, 0),
    "abs_crank_turns": ("abs_crank", 0, None, CRANK_TURNS),
}


@pytest.mark.parametrize("name", sorted(ABS))
def test_absolute_positions_end_at_the_table_start(run, name):
    """vsa_exec.h "Absolute positions and winding channels": the first feedback is
    the absolute position (not wrapped: 3.5 rad is not -2.78); the ramp takes the
    joint straight to the table's start, inside its limits (a joint with limits:
    3.5 -> 0.3 moves -3.2 rad, not +3.08 through pi), or for the crank (winding 1)
    to the representative start + m turns nearest to it (at most half a turn:
    2.5 rad back, not 3.78 on); the bounded run (--cycles 1) ends standing at
    u = 0: the drive ends at the table's start (+ 2 pi (m + cycles) for the
    crank). Before, the executor wrapped the first feedback and ended 2 pi away."""
    table, ch, init, m = ABS[name]
    st = steps(name)
    s = summary(name, "run.txt")
    assert st["run_rc"] == 0 and s["end"] == "cycles_done" and s["faults"] == "0x0", s
    b, _d = bus(name)
    j, a = ch % 3, ch // 3
    if init is None:
        init = float(open(os.path.join(INP, "abs_crank.init")).read().split(",")[0])
    fb0 = b.tpdo1[j][0][2][a]
    start = path(table)(0.0)
    rep = start[ch] + 2 * math.pi * m
    want_start = start.copy()
    want_start[ch] = rep
    first, last, ramp = ramp_periods(b, table, want_start)
    tgt = np.array([p.pos[ch] for p in ramp])
    cycles = int(s["cycles"])
    want_end = start[ch] + 2 * math.pi * (m + cycles * table_info(table)["winding"][ch])
    end_target = b.periods[-1].pos
    fw = [float(x) for x in fw_summary(name)["pos"].split(",")]
    lo, hi = table_info(table)["limits"][ch]
    print("%s: phi%d powered up at %.4f (first TPDO1 %.4f), ramp %d periods %.4f -> %.4f (%+.4f rad, table start "
          "%.4f + %d turns), %d cycles; ends at %.4f on the bus, %.4f in the drive (table start + 2 pi x %d: %.4f); "
          "other joints end at %s" % (name, ch + 1, init, fb0, last.n - first.n, tgt[0], tgt[-1], tgt[-1] - tgt[0],
                                      start[ch], m, cycles, end_target[ch], fw[ch],
                                      m + cycles * table_info(table)["winding"][ch], want_end,
                                      np.round([fw[k] for k in range(6) if k != ch], 4)))
    assert fb0 == pytest.approx(init, abs=1e-5), "the first feedback is the absolute position"
    assert tgt[0] == pytest.approx(init, abs=1e-5) and tgt[-1] == pytest.approx(rep, abs=2e-4)
    assert abs(tgt[-1] - tgt[0]) <= math.pi or table_info(table)["winding"][ch] == 0
    # the straight route: monotone, and inside the limits all the way
    dt = np.diff(tgt)
    assert np.all(dt * np.sign(tgt[-1] - tgt[0]) >= -1e-12)
    assert tgt.min() >= lo - 1e-9 and tgt.max() <= hi + 1e-9
    assert end_target[ch] == pytest.approx(want_end, abs=2e-4)
    assert fw[ch] == pytest.approx(want_end, abs=1e-3)
    others = [k for k in range(6) if k != ch]
    assert np.allclose([fw[k] for k in others], start[others], atol=1e-3)


def test_start_outside_the_limits_is_refused(run):
    """A joint powered up at 4.2 rad with abs_limits.bin's [-3.8, 3.8] (+ the 0.05 rad
    measurement margin): the start is refused (exit 4) with the reason; the drives
    were enabled holding where they stand (their targets their positions), nothing
    moved."""
    name = "abs_outside_limits"
    st = steps(name)
    out = text(name, "run.txt")
    ok = st["run_rc"] == 4 and "refusing to start: measured position outside the table's limits" in out
    b, _d = bus(name)
    moved = max((np.abs(p.pos - b.periods[0].pos).max() for p in b.periods), default=0.0)
    fw = [float(x) for x in fw_summary(name)["pos"].split(",")]
    print("outside limits: exit %d, %r; %d SYNCs, targets moved %.2g rad; the drive stands at %.4f"
          % (st["run_rc"], out.strip().splitlines()[-2][:120], len(b.sync_t), moved, fw[0]))
    fault_matrix.record("start_outside_limits", "exit status %d, \"measured position outside the table's limits\"; "
                        "targets moved %.1g rad, the drive stands at %.3f rad" % (st["run_rc"], moved, fw[0]),
                        ok and moved == 0 and fw[0] == pytest.approx(4.2, abs=1e-6), moved)
    assert ok, out[-1000:]
    assert moved == 0 and fw[0] == pytest.approx(4.2, abs=1e-6)
    assert all(p.pos[0] == pytest.approx(4.2, abs=1e-5) for p in b.periods)


# ---------------------------------------------------------------- faults: quick stop, freeze

class Stop:
    """A stop on the bus after a fault seen in command period n_fault (SYNC n),
    on the channels of the drives that still follow. The core moves the phase by
    one tick's worth per call (r0 at the running rate), and a command period
    holds one call or two (one after a late wake-up, vsa_exec.h "What one call
    does"), so in RUN the phase advances r0 or 2 r0 per SYNC, exactly: the
    targets lie on the table's own samples.
      onset    the first SYNC whose advance is short of a whole number of calls
               by more than half the first decelerated call's deficit (the
               smoothstep's s(1/S) = 3/S^2 - 2/S^3: 0.35 % of a call at S = 29), after
               period `after` when given (the executor's latch_period: on a
               loaded VM a slipped call in the start slew looked like an onset
               before the fault). A fixed 0.15 % of the period's advance left a
               period of a full call and the first decelerated one (0.35 % of one
               call, 0.17 % of the two) 0.025 % from the threshold: beside two CPU
               hogs the rate's trend missed by that once, the onset came a period
               late and the stop measured 27.0 calls against 28-30
      stand    the first SYNC from which the targets stand still (10 periods at least)
      length   the decelerated command periods, stand + 1 - onset (0: a freeze)
      s_meas   the stop's length in calls from the phase it covered: a smoothstep
               from r0 to 0 over S calls covers r0 (S - 1) / 2 (the onset period
               may begin with a last full call: its deficit then is the first
               decelerated call's alone, under 0.8 %)
      s_pred   S from the core's formula at the rate r0 (quick_stop_ticks); s_lo..s_hi
               the same over r0 +- 0.1 % (r0 is measured, the formula rounds up: at
               0.990 /s in the slew 1.5 v / amax came to 28.004 ticks, S 28 or 29)
      decel    the largest change of the velocity offsets per command period / T
      on_path  the standing targets' distance from the table's path"""

    def __init__(self, name, n_fault, joints_out=(), table="nominal", after=None):
        c = config()
        b, _dropped = bus(name)
        self.name, self.n_fault, self.table = name, n_fault, table
        chans = following_channels(joints_out)
        st = [x for x in steps_between(b) if x[0] >= n_fault - 12]
        self.stand = next(n for i, (n, x, _e) in enumerate(st) if n >= n_fault and len(st[i:i + 10]) == 10 and
                          all(x2[chans].max() == 0 for _n2, x2, _e2 in st[i:i + 10]) and
                          all(st[k][0] == n + k - i for k in range(i, i + 10))) - 1
        tr = {n: u for n, u, _d in phase_track(b, table, chans, n_fault - 12, self.stand + 2)}
        du = {n: (tr[n] - tr[n - 1]) % 1.0 for n in tr if n - 1 in tr}
        # the phase per call, from the bus: each command period's advance in whole
        # calls (one or two, first counted against the executor's period on LCM),
        # and the trend of the last 8 full-speed periods before each one, extrapolated
        # by one period: the start slew (1000 ticks, seconds in a loaded VM) and a
        # period change move the rate by up to 0.04 % per command period, as much as
        # the first decelerated call takes off (the smoothstep's 0.35 %); a trend
        # from before the fault alone, extrapolated over the 50 periods a watchdog
        # takes, saw false onsets at the slew's end; and the LCM state alone can be
        # hundreds of ms old on a loaded VM (0.4 s in the slew: 11 % slow).
        t_f = b.sync_t[n_fault]
        m = [x for x in states(name) if x.utime / 1e6 <= t_f and x.mode == MODE["RUN"]][-1]
        r_lcm = c["tick"] / m.period_s
        ref = [(n, du[n] / min(max(round(du[n] / r_lcm), 1), 2)) for n in sorted(du) if n < n_fault]
        assert ref, "%s: no command period with new targets before SYNC %d" % (name, n_fault)

        def predict(n):
            last = ref[-8:]
            if len(last) < 4:
                return last[-1][1]
            slope, icpt = np.polyfit([p_[0] for p_ in last], [p_[1] for p_ in last], 1)
            return icpt + slope * n
        # the deficits of the stop's first two calls, in calls, for S at the rate before
        # the fault (S within one tick of it: the deficits within 7 % of these)
        s_est = quick_stop_ticks(table, predict(n_fault) / c["tick"], c["amax"])
        d1, d2 = smoothstep(1 / s_est), smoothstep(2 / s_est)
        self.onset = None
        for n in range(n_fault, self.stand + 2):
            r_pred = predict(n)
            x = du.get(n, 0.0) / r_pred
            k = min(max(round(x), 1), 2)
            if x < k - d1 / 2 and (after is None or n > after):
                self.onset = n
                break
            ref.append((n, du[n] / k))
        assert self.onset is not None, "%s: no decelerated command period after SYNC %d" % (name, n_fault)
        self.r0 = r_pred
        self.rate = self.r0 / c["tick"]
        self.length = self.stand + 1 - self.onset
        covered = (tr[self.stand] - tr[self.onset - 1]) % 1.0
        x = du[self.onset] / self.r0
        if x > 1.5 and 2 - x < d1 + d2 / 2:
            covered -= self.r0      # the onset period's first call was still a full one (2 - d1, not 2 - d1 - d2)
        self.s_meas = 2 * covered / self.r0 + 1
        self.s_pred = quick_stop_ticks(table, self.rate, c["amax"])
        self.s_lo = quick_stop_ticks(table, self.rate * (1 - 1e-3), c["amax"])
        self.s_hi = quick_stop_ticks(table, self.rate * (1 + 1e-3), c["amax"])
        self.s_bound = quick_stop_ticks(table, 1.0 / c["period"], c["amax"])
        # in command periods: at most one call each, at least half as many as calls
        self.len_low, self.len_bound = math.ceil(self.s_lo / c["ticks"]) - 1, self.s_hi + 1
        vel = [(p.n, p.vel) for p in b.periods if p.vel is not None and self.onset - 2 <= p.n <= self.stand + 1]
        self.decel = max(np.abs(v1 - v0)[chans].max() for (n0, v0), (n1, v1) in zip(vel, vel[1:]) if n1 - n0 == 1) \
            / c["T"]
        self.on_path = path(table).nearest_phase(b.period(self.stand).pos, chans)[1]
        acc = path_accel_peak(table)
        # a command period is at most two calls, each within amax plus the path's own at the rate
        self.decel_bound = c["amax"] + max(acc[ch] for ch in chans) * self.rate ** 2 + \
            2 * hilcheck.RAD_PER_COUNT / c["T"]
        self.t_onset = b.sync_t[self.onset]

    def quick_ok(self):
        return (self.len_low <= self.length <= self.len_bound and self.s_ok() and
                self.decel <= self.decel_bound and self.on_path < 2e-4)

    def s_ok(self):
        """The stop's length in calls within one of the formula's (over the rate's uncertainty)."""
        return self.s_lo - 1 <= self.s_meas <= self.s_hi + 1

    def describe(self, what, detect, bound):
        c = config()
        return ("quick stop from %d command period%s after %s (bound %d); %.1f calls long by the phase it covered "
                "(the core's 1.5 v / amax: %s calls = %.0f ms at the rate %.3f /s), standing after %d command periods "
                "on the bus (%d..%d: one or two calls each); peak deceleration %.0f rad/s^2 (bound %.0f: amax + "
                "the path's own)" % (detect, "" if detect == 1 else "s", what, bound, self.s_meas,
                                     "%d" % self.s_pred if self.s_lo == self.s_hi else "%d-%d" % (self.s_lo, self.s_hi),
                                     self.s_pred * c["tick"] * 1e3, self.rate, self.length, self.len_low,
                                     self.len_bound, self.decel, self.decel_bound))


def check_held(name, bit, kind, joints_out=()):
    """The common part of a fault's end: HOLD reached with the fault bit, the stop
    kind (QUICK: after QUICK_STOP; FREEZE: at once), standing (speed 0, the
    targets of the following drives constant), those drives Operation enabled,
    exit status 5. Returns the HOLD states."""
    st = steps(name)
    assert st["hold_rc"] == 0, "no HOLD with a fault reported on LCM: " + text(name, "hold.txt")
    assert st["exec_exit"] == 5, "vsaexec's exit status after a fault: 5"
    s = states(name)
    held = [m for m in s if m.mode == MODE["HOLD"]]
    assert held and all(m.fault_bits & bit for m in held), [hex(m.fault_bits) for m in held]
    assert all(m.stop_kind == kind for m in held), [m.stop_kind for m in held]
    quick = [m for m in s if m.mode == MODE["QUICK_STOP"]]
    if kind == STOP_FREEZE:
        assert not quick, "a freeze has no quick stop"
    i = s.index(held[0])
    assert all(m.mode in (MODE["HOLD"], MODE["READY"]) for m in s[i:])   # READY: after SIGTERM
    chans = following_channels(joints_out)
    if kind == STOP_FREEZE:
        # the bus failed: the core holds its set-point at the measured positions
        # (vsa_exec.h, disabled_mask) while the runtime sends every drive the target
        # it has; what the drives get is checked on the bus
        off = max((abs(m.cmd_pos[c] - m.meas_pos[c]), c) for m in held for c in chans)
        assert off[0] <= 1.5 * hilcheck.RAD_PER_COUNT, \
            "the held set-point mirrors the measurement while the bus fails: phi%d %.3g rad off" % (off[1] + 1, off[0])
    else:
        moved = max((abs(m.cmd_pos[c] - held[0].cmd_pos[c]), c, list(m.axis_state), list(m.emcy_code))
                    for m in held for c in chans)
        assert moved[0] < 1e-9, "the held target of phi%d moved %.4g rad (axis states %r, EMCY %r)" % (
            moved[1] + 1, moved[0], moved[2], ["0x%04x" % e for e in moved[3]])
    assert all(max(abs(v) for v in m.cmd_vel) == 0 for m in held)
    if kind == STOP_QUICK:
        assert all(m.axis_state[c] == AXIS_OPERATION_ENABLED for m in held for c in chans), \
            "the drives that still work stand enabled: %r" % [list(m.axis_state) for m in held][-1]
    print("%s: fault_bits 0x%x, stop %s, last_event %r" % (name, held[0].fault_bits,
                                                            ["NONE", "NORMAL", "QUICK", "FREEZE"][kind],
                                                            held[0].last_event))
    return held


def first_after_run(name, b, records, pred):
    """The first record (n, t, ...) after the executor entered RUN that satisfies pred, or None."""
    t_run = next(m.utime for m in states(name) if m.mode == MODE["RUN"]) / 1e6
    return next((r for r in records if r[1] > t_run and pred(r)), None)


def drive_fault_seen(name, b, j, code):
    """The command period of joint j's drive's first frame after RUN began that shows
    its fault: the EMCY with the code, or a statusword of either axis with the Fault
    bit (Fault reaction active, Fault), whichever came first."""
    seen = [first_after_run(name, b, b.emcy, lambda r: r[2] == j and r[3] == code)]
    seen += [first_after_run(name, b, b.sw[hilcheck.channel(j, a)], lambda r: r[2] & 0x08) for a in (0, 1)]
    return min(r[0] for r in seen if r)


def latch_period(name):
    """The command period (SYNCs on the bus numbered from 0) whose frames the call
    that began the first quick stop had read: vsaexec's "mode ... -> QUICK_STOP
    ... (period m)" line. Checked against the bus: the executor's SYNC count in
    its summary equals candump's, so both number the same SYNCs."""
    log = text(name, "exec.log")
    m = re.search(r"^vsaexec: mode \w+ -> QUICK_STOP.*\(period (-?\d+)\)$", log, re.M)
    assert m, "no mode change to QUICK_STOP with its period in %s/exec.log" % name
    b, _d = bus(name)
    assert int(summary(name)["syncs"]) == len(b.sync_t), \
        "vsaexec sent %s SYNCs, candump logged %d: the period numbers differ" % (summary(name)["syncs"], len(b.sync_t))
    return int(m.group(1))


def quick_stop_row(name, key, n_f, what, detect_bound, joints_out, extra="", ok_extra=True, frame=False):
    """Measures and records a quick-stop row of the fault matrix; asserts its bounds.
    With frame (the cause is a drive's frame on the bus, period n_f): the
    executor's reaction within REACT_PERIODS of the period it read the frame in,
    and the frame's delivery to it (that period - n_f) within DELIVERY_PERIODS;
    otherwise the first decelerated target within detect_bound of n_f."""
    m = latch_period(name)
    q = Stop(name, n_f, joints_out, after=m)
    detect = q.onset - n_f
    react, delivery = q.onset - m, m - n_f
    measured = q.describe(what, detect, detect_bound if not frame else REACT_PERIODS + DELIVERY_PERIODS)
    measured += "; the executor's reaction %d command period%s after it read the cause (bound %d)%s" % (
        react, "" if react == 1 else "s", REACT_PERIODS,
        ", which reached it %d period%s after it was on the bus (bound %d)" % (
            delivery, "" if delivery == 1 else "s", DELIVERY_PERIODS) if frame else "")
    measured += extra
    print("%s: %s" % (name, measured))
    timely = react <= REACT_PERIODS and (0 <= delivery <= DELIVERY_PERIODS if frame
                                              else 0 <= detect <= detect_bound)
    ok = timely and q.quick_ok() and ok_extra
    fault_matrix.record(key, measured, ok, detect)
    assert react <= REACT_PERIODS, measured
    if frame:
        assert 0 <= delivery <= DELIVERY_PERIODS, measured
    else:
        assert 0 <= detect <= detect_bound, measured
    assert q.len_low <= q.length <= q.len_bound, measured
    assert q.s_ok(), measured
    assert q.decel <= q.decel_bound, measured
    assert q.on_path < 2e-4, "the quick stop stays on the task path: %.2e rad" % q.on_path
    return q


QUICK_FAULTS = {  # scenario: (fault bit, the joint that failed)
    "silent": (FAULT_FEEDBACK_TIMEOUT, 2),
    "delayed": (FAULT_FEEDBACK_TIMEOUT, 1),
    "stuck": (FAULT_JOINT_FAULT | FAULT_EMCY, 1),
    "emcy": (FAULT_JOINT_FAULT | FAULT_EMCY, 1),
    "nmt_loss": (FAULT_JOINT_FAULT | FAULT_NMT_STATE, 2),
    "hb_loss": (FAULT_JOINT_FAULT | FAULT_HEARTBEAT, 3),
    "range": (FAULT_FEEDBACK_RANGE, 2),
}


@pytest.mark.parametrize("fault", sorted(QUICK_FAULTS))
def test_fault_ends_in_quick_stop(run, fault):
    """Fault matrix rows silent, delayed, stuck, emcy, nmt_loss, hb_loss, range: the bus
    works, so each ends in a quick stop (CiA 402 quick stop, IEC 60204-1 stop
    category 2) and stands enabled; bounds in command periods on the bus."""
    c = config()
    name = "fault_" + fault
    bit, joint = QUICK_FAULTS[fault]
    j = joint - 1
    assert steps(name)["run_rc"] == 0, "did not reach RUN before the fault: " + text(name, "run.txt")
    held = check_held(name, bit, STOP_QUICK, (j,))
    b, _d = bus(name)
    W = int(c["watchdog_periods"])
    log = text(name, "exec.log")
    extra, ok_extra = "", True
    frame = fault in ("stuck", "emcy", "nmt_loss", "range")    # caused by a drive's frame
    if fault == "silent":
        n_f = b.tpdo1[j][-1][0]
        what, bound = "joint 2's last TPDO1", W + WATCHDOG_EXTRA_PERIODS
    elif fault == "delayed":
        before = [n for n, t, _p in b.tpdo1[j] if t < held[0].utime / 1e6]
        after = [n for n, t, _p in b.tpdo1[j] if t >= held[0].utime / 1e6]
        n_f = before[-1]
        gap = (after[0] if after else b.periods[-1].n) - n_f
        what, bound = "joint 1's last timely TPDO1 (then a gap of %d periods)" % gap, W + WATCHDOG_EXTRA_PERIODS
        ok_extra = gap > W
        extra = "; its TPDO1s then %d ms late" % 600
    elif fault in ("stuck", "emcy"):
        code = {"stuck": 0x8611, "emcy": 0x4210}[fault]
        n_f = drive_fault_seen(name, b, j, code)
        what, bound = "the drive's first frame showing the fault (EMCY 0x%04X, or its statusword)" % code, \
            DETECT_PERIODS
        name_ = {0x8611: "FOLLOWING_ERROR", 0x4210: "TEMPERATURE_DEVICE"}[code]
        ok_extra = held[-1].emcy_code[j] == code and held[-1].emcy_name[j] == name_ and "EMCY 0x%04X %s" % (code, name_) in log
        extra = "; LCM names it: emcy_code 0x%04X %s, error register 0x%02X" % (held[-1].emcy_code[j],
                                                                               held[-1].emcy_name[j],
                                                                               held[-1].emcy_register[j])
    elif fault == "nmt_loss":
        e = first_after_run(name, b, b.emcy, lambda r: r[2] == j and r[3] == 0x8100)
        h = first_after_run(name, b, b.hb[j], lambda r: r[2] == cia301.PREOP)
        assert e or h, "neither the EMCY 0x8100 nor a PRE-OPERATIONAL heartbeat of node 2 on the bus"
        n_f = min(r[0] for r in (e, h) if r)
        what, bound = "node 2's first frame showing the loss (EMCY 0x8100 or heartbeat PRE-OPERATIONAL)", DETECT_PERIODS
        ok_extra = "node 2 (joint 2): NMT state PRE-OPERATIONAL" in log and held[-1].nmt_state[j] == 127
        extra = "; LCM nmt_state %d (PRE-OPERATIONAL); the drive's own reaction EMCY 0x8100" % held[-1].nmt_state[j]
    elif fault == "hb_loss":
        last = [r for r in b.hb[j] if r[1] < held[0].utime / 1e6][-1]
        cons = max(300.0, c["drive_timeout_ms"]) / 1e3
        n_f = last[0]
        bound = math.ceil(cons / c["T"]) + WATCHDOG_EXTRA_PERIODS
        what = "node 3's last heartbeat (consumer time %.0f ms)" % (cons * 1e3)
        q = Stop(name, n_f, (j,), after=latch_period(name))
        t_det = q.t_onset - last[1]
        pdos_on = [t for _n, t, _p in b.tpdo1[j] if t > last[1] + cons]
        ok_extra = t_det >= cons - c["T"] and len(pdos_on) > 10 and "node 3 (joint 3): heartbeat lost" in log
        extra = "; %.0f ms after the heartbeat (not before the consumer time); its TPDO1s went on (%d after it)" % (
            t_det * 1e3, len(pdos_on))
        assert t_det >= cons - c["T"], "the heartbeat loss seen before the consumer time: %.3f s" % t_det
    elif fault == "range":
        hi = phi5_limits()[1] + 0.05        # + vsaexec's --meas-margin
        n_f = next(n for n, _t, p in b.tpdo1[j] if p[1] > hi)
        what, bound = "the first TPDO1 of drive 2 out of range", DETECT_PERIODS
        ok_extra = "MEAS_RANGE" in log
    quick_stop_row(name, fault, n_f, what, bound, (j,), extra, ok_extra, frame)
    assert ok_extra, extra


def test_fault_flag_then_fault_reset_then_resume(run):
    """Joint 3's drive reports an error for 5 s (EMCY 0x5000): a quick stop, HOLD;
    RESUME is refused while the fault is latched, FAULT_RESET while the drive's
    cause persists; once it has gone FAULT_RESET is accepted (the drive's fault
    reset, the faults cleared) and moves nothing; RESUME then ramps back onto
    the path and the run goes on."""
    name = "fault_flag"
    st = steps(name)
    assert st["run_rc"] == 0 and st["hold_rc"] == 0, st
    b, _d = bus(name)
    n_f = drive_fault_seen(name, b, 2, 0x5000)
    q = quick_stop_row(name, "flag", n_f, "the drive's first frame showing the fault (EMCY 0x5000, or its "
                       "statusword)", DETECT_PERIODS, (2,), frame=True)
    s = states(name)
    held = [m for m in s if m.mode == MODE["HOLD"] and m.fault_bits]
    assert held and all(m.stop_kind == STOP_QUICK and m.fault_bits & FAULT_EMCY for m in held)
    assert st["resume_early_rc"] == 1 and "FAULT_RESET" in text(name, "resume_early.txt")
    # the drive's cause ends with its EMCY 0x0000 on the bus: the early FAULT_RESET must
    # have been answered before it for its refusal to mean anything (else the scenario's
    # timing is off, not the executor)
    clear = first_after_run(name, b, b.emcy, lambda r: r[2] == 2 and r[3] == 0)
    early = request_reply(name, 8)[0][1]
    assert clear and early and early.utime / 1e6 < clear[1], "the early FAULT_RESET was answered after the " \
        "drive's cause had gone"
    assert st["reset_early_rc"] == 1, "FAULT_RESET refused while the cause persists: " + text(name, "reset_early.txt")
    assert st["reset_rc"] == 0 and st["resume_rc"] == 0 and st["rerun_rc"] == 0, st
    r = hilcheck.parse_state_line(text(name, "reset_state.txt"))
    assert r["mode"] == "HOLD" and r["fault_bits"] == 0, r
    # the reset moved nothing: the targets of HOLD stand until the RESUME's ramp
    (c_reset, rep_reset), = [(c_, r_) for c_, r_ in request_reply(name, 8) if r_ and r_.accepted]
    (c_res, rep_res), = [(c_, r_) for c_, r_ in request_reply(name, 4) if r_ and r_.accepted]
    n0, n1 = b.sync_n_at(c_reset.utime / 1e6), b.sync_n_at(rep_res.utime / 1e6)
    chans = following_channels((2,))
    moved = max(np.abs(b.period(n).pos - b.period(q.stand).pos)[chans].max() for n in range(n0, n1))
    after = [m for m in s if m.utime > rep_res.utime]
    modes = [m.mode for m in after]
    assert MODE["RAMP_IN"] in modes and MODE["RUN"] in modes and modes.index(MODE["RAMP_IN"]) < modes.index(MODE["RUN"])
    assert all(m.fault_bits == 0 for m in after)
    log = text(name, "exec.log")
    print("flag: HOLD; RESUME refused (%r); FAULT_RESET refused while the cause persists (%r), accepted after; "
          "targets moved %.2g rad between the reset and the RESUME; then RAMP, RUN to cycle %d"
          % (text(name, "resume_early.txt").strip()[-60:], text(name, "reset_early.txt").strip()[-70:], moved,
             max(m.cycle for m in after)))
    assert moved == 0
    assert "EMCY 0x0000 NO_ERROR" in log and "faults reset" in log


def test_duplicated_node_boots_into_the_running_bus(run):
    """A second drive simulator as joint 2 joins the running bus: its boot-up
    message (node 2 booted while OPERATIONAL: NMT_STATE) quick-stops within
    REACT_PERIODS of the period the executor read it in, DELIVERY_PERIODS after
    it was on the bus."""
    name = "fault_duplicate"
    assert steps(name)["run_rc"] == 0, text(name, "run.txt")
    check_held(name, FAULT_NMT_STATE, STOP_QUICK, (1,))
    b, _d = bus(name)
    h = first_after_run(name, b, b.hb[1], lambda r: r[2] == cia301.BOOTUP)
    assert h, "no boot-up message of the second node 2 on the bus"
    log = text(name, "exec.log")
    ok = "node 2 (joint 2): boot-up" in log
    # the new node's start-up loads the VM: its boot-up, on the bus before SYNC n + 1,
    # reached the executor only after the call that sent SYNC n + 1 had read its
    # socket, even on an idle host (DELIVERY_PERIODS)
    quick_stop_row(name, "duplicate", h[0], "the second node 2's boot-up", DETECT_PERIODS, (1,),
                   "; the log names it: node 2 boot-up while running", ok, frame=True)


def freeze_row(name, key, n_f, what, bound):
    q = Stop(name, n_f, ())
    k = q.stand - n_f
    measured = "standing (frozen, no deceleration: %d periods) %d command period%s after %s (bound %d)" % (
        q.length, k, "" if k == 1 else "s", what, bound)
    print("%s: %s" % (name, measured))
    ok = 0 < k <= bound and q.length == 0
    fault_matrix.record(key, measured, ok, k)
    assert 0 < k <= bound and q.length == 0, measured
    return q


def test_error_frames_counted_bus_off_freezes(run):
    """Error frames: an RX warning and two protocol violations are counted, the run
    goes on; bus-off freezes the set-point (the bus does not work: no controlled
    stop reaches the drives) within 2 command periods."""
    name = "fault_bus_errors"
    st = steps(name)
    assert st["run_rc"] == 0 and st["warning_rc"] == 0 and st["protocol_rc"] == 0 and st["bus_off_rc"] == 0, st
    assert st["running_rc"] == 0, "the run must go on after error frames: " + text(name, "running.txt")
    s = states(name)
    b, _d = bus(name)
    err = [(n, t, fid) for n, t, fid in b.errors]
    assert [fid for _n, _t, fid in err] == [0x20000004, 0x20000088, 0x20000088, 0x20000040], [hex(e[2]) for e in err]
    n_off, t_off = err[-1][0], err[-1][1]
    before = [m for m in s if m.utime / 1e6 < t_off]
    n_before = before[-1].can_err_frames
    running = all(m.fault_bits == 0 for m in before) and before[-1].mode == MODE["RUN"] and n_before == 3
    log = text(name, "exec.log")
    named = "controller problem" in log and "protocol violation" in log and "bus error" in log
    fault_matrix.record("bus_errors", "3 error frames counted (`can_err_frames` %d), classes named in the log; "
                        "RUN on to cycle %d without a fault" % (n_before, before[-1].cycle), running and named, n_before)
    assert running and named, (n_before, before[-1].mode, [hex(m.fault_bits) for m in before][-3:])
    held = check_held(name, FAULT_CAN_BUS, STOP_FREEZE)
    assert held[-1].can_err_frames == 4
    assert "CAN bus-off reported: freeze" in log
    freeze_row(name, "bus_off", n_off, "the bus-off error frame", DETECT_PERIODS)


@pytest.mark.parametrize("name", ["fault_tx_full", "fault_tx_release"])
def test_tx_queue_full_freezes(run, name):
    """ENOBUFS from the kernel (plug qdisc full): a freeze with CAN_BUS, by whichever
    of two rules comes first (executor/linux/README.md "The bus fails"): a drive's
    next target further than the step bound from the one it has (its frames lost
    meanwhile), or TX_FAIL_FRAMES failed sends in a row. By the executor's ticks,
    with SYNC, three RPDO1 and three RPDO3 per command period at 125 Hz, within
    ceil(40 / 7) command periods + 1 tick of the first failed send (plus the ticks
    a stall skipped, counted as overruns). fault_tx_full removes the plug, dropping
    what it queued; fault_tx_release first lets the queue out, late and in order."""
    c = config()
    st = steps(name)
    released = name == "fault_tx_release"
    assert st["run_rc"] == 0 and st["plug_rc"] == 0 and st["unplug_rc"] == 0, st
    assert st.get("release_rc", 0) == 0, st
    held = check_held(name, FAULT_CAN_BUS, STOP_FREEZE)
    log = text(name, "exec.log")
    failing = re.search(r"CAN transmission failing \((\d+) frames in a row since tick (\d+): ([^)]*)\): "
                        r"freeze at tick (\d+)", log)
    lost = re.search(r"CAN frames lost \((\d+) failed from tick (\d+), ([^)]*)\): joint\(s\) (\S+) step ([\d.]+) > "
                     r"([\d.]+): freeze at tick (\d+)", log)
    assert (failing is None) != (lost is None), log[-2000:]
    m = failing or lost
    n, t0, why, t1 = int(m.group(1)), int(m.group(2)), m.group(3), int(m.group(m.lastindex))
    b, _d = bus(name)
    per_period = 1 + 3 + (3 if b.periods[-1].vel is not None else 0)
    s = states(name)
    ov = next(x.overruns for x in s if x.tick >= t1) - [x.overruns for x in s if x.tick <= t0][-1]
    bound = math.ceil(TX_FAIL_FRAMES / per_period) * c["ticks"] + 1 + ov
    # the 40-frame rule: the executor looks at the count once per call, and the calls
    # that end a command period send per_period frames (+ its heartbeat), so it fires
    # before per_period + 1 more have failed; the step rule: before that, on a step
    # beyond the bound
    if failing:
        rule = "at failed send %d in a row" % n
        at_count = TX_FAIL_FRAMES <= n < TX_FAIL_FRAMES + per_period + 1
    else:
        rule = "joint(s) %s's next target %s rad from the one it has (step bound %s), at failed send %d in a row" % (
            lost.group(4), lost.group(5), lost.group(6), n)
        at_count = 0 < n < TX_FAIL_FRAMES + per_period + 1 and float(lost.group(5)) > float(lost.group(6))
    print("tx full: %s (%s) from tick %d, freeze at tick %d: %d ticks = %.1f command periods "
          "(bound %d ticks: %d frames per period, %d overruns); can_tx_fail %d"
          % (rule, why, t0, t1, t1 - t0, (t1 - t0) / c["ticks"], bound, per_period, ov, held[-1].can_tx_fail))
    # What the drives saw: the outage is the longest gap between SYNCs after the plug;
    # the core's set-point went on for the calls before the freeze, but the drives
    # keep the targets they had (the last that came off the bus), so no SYNC after
    # the outage steps them beyond the bound, and from the third on they stand.
    P, mk = b.periods, marks(b)
    gi = max((i for i in range(1, len(P)) if P[i].n > mk[0x40][0]), key=lambda i: P[i].t - P[i - 1].t)
    sb = step_bound(exec_option(name, "--vmax"))
    en = lambda i: [c for c in range(6) if P[i].enabled[c] and P[i - 1].enabled[c]]
    across = max(abs(P[i].pos[c] - P[i - 1].pos[c]) for i in range(gi, min(gi + 3, len(P))) for c in en(i))
    drift = max(abs(P[i].pos[c] - P[-1].pos[c]) for i in range(gi + 2, len(P)) for c in en(i))
    # vcan echoes a frame as it leaves the queue (echo=1, tests/hil/vm/init), and
    # removing the plug drops what it queued: each drive's first new target after
    # the outage is the one in force at its first SYNC (the last that came off the
    # bus before it: the executor holds what was echoed, not what the transport
    # took), exactly. Released instead, the queue's frames come first (the
    # targets the transport took, one period of path apart at most), none dropped.
    def first_new(j):
        i = next((i for i in range(gi + 1, len(P)) if j in P[i].new), None)
        return 0.0 if i is None else max((abs(P[i].pos[c] - P[gi].pos[c]) for c in (j, j + 3)
                                          if P[i].enabled[c] and P[gi].enabled[c]), default=0.0)
    first = max(first_new(j) for j in range(3))
    dropped = int(summary(name).get("tx_dropped", -1))
    outage = "the bus silent for %.0f ms, %d own SYNC/RPDO1 frames dropped with its queue; the first targets after " \
             "it %.2g rad from the last before, target steps up to %.4f rad (bound %.4f), then standing " \
             "(%.2g rad over %d SYNCs)" % ((P[gi].t - P[gi - 1].t) * 1e3, dropped, first, across, sb, drift,
                                           len(P) - gi - 2)
    print("tx full: " + outage)
    if released:
        assert dropped == 0, "frames counted dropped though the queue went out: " + outage
    else:
        ok = "ENOBUFS" in why and at_count and 0 < t1 - t0 <= bound and held[-1].can_tx_fail >= n
        ok = ok and across <= sb + 1e-12 and drift < 0.5 * hilcheck.RAD_PER_COUNT and first < 0.5 * hilcheck.RAD_PER_COUNT
        fault_matrix.record("tx_full", "frozen %d ticks (%.1f command periods, %.0f ms at %d Hz) after the first "
                            "failed send, %s (bound %d ticks: %d frames per period); %s; %s"
                            % (t1 - t0, (t1 - t0) / c["ticks"], (t1 - t0) * 1e3 / c["rate"], c["rate"], rule, bound,
                                per_period, why, outage), ok, t1 - t0)
        assert first < 0.5 * hilcheck.RAD_PER_COUNT, "a target the drives never had, after the outage: " + outage
    assert across <= sb + 1e-12, "a target step after the outage: " + outage
    assert drift < 0.5 * hilcheck.RAD_PER_COUNT, "the drives' targets moved after the outage: " + outage
    assert "ENOBUFS" in why
    assert at_count, "the freeze: %s (the 40-frame rule fires at %d..%d)" % (
        rule, TX_FAIL_FRAMES, TX_FAIL_FRAMES + per_period)
    assert 0 < t1 - t0 <= bound
    assert held[-1].can_tx_fail >= n


def test_dropped_feedback_keeps_running_and_is_counted(run):
    """20 % of joint 2's TPDOs and heartbeats lost: never a gap of the watchdog's 50
    command periods, so the executor keeps running; vsafw counts what it dropped."""
    c = config()
    name = "fault_drop"
    st = steps(name)
    assert st["run_rc"] == 0, text(name, "run.txt")
    s = states(name)
    fw = fw_summary(name)
    dropped, tpdos, hbs = int(fw["fb_dropped"]), int(fw["tpdos"]), int(fw["hb_sent"])
    frac = dropped / (tpdos + hbs)          # of all three drives' TPDOs and heartbeats
    b, _d = bus(name)
    t_run = next(m.utime for m in s if m.mode == MODE["RUN"]) / 1e6
    ns = [n for n, t, _p in b.tpdo1[1] if t > t_run]
    gap = max(n1 - n0 for n0, n1 in zip(ns, ns[1:]))
    W = int(c["watchdog_periods"])
    cycles = max(m.cycle for m in s)
    print("drop: vsafw dropped %d of %d TPDOs and heartbeats (%.1f %%, a third of them joint 2's); longest gap in "
          "joint 2's TPDO1 %d command periods (watchdog %d); %d cycles" % (dropped, tpdos + hbs, 100 * frac, gap, W,
                                                                          cycles))
    ok = all(m.fault_bits == 0 for m in s) and cycles >= 4 and 0.2 / 3 * 0.6 < frac < 0.2 / 3 * 1.4 and 1 < gap < W
    fault_matrix.record("drop", "%.1f %% of all TPDOs and heartbeats dropped; ran %d cycles without a fault; longest "
                        "gap %d command periods (watchdog %d)" % (100 * frac, cycles, gap, W), ok, gap)
    assert all(m.fault_bits == 0 for m in s) and cycles >= 4
    assert 0.2 / 3 * 0.6 < frac < 0.2 / 3 * 1.4
    assert 1 < gap < W


# ---------------------------------------------------------------- refused starts, tables

def test_bad_table_refused_and_nothing_sent(run):
    st = steps("bad_table")
    assert st["corrupt_rc"] == 3 and st["truncated_rc"] == 3, st      # 3: table refused
    assert st["too_fast_rc"] == 4, st                                   # 4: start refused
    assert "crc" in text("bad_table", "corrupt.txt").lower()
    assert "truncated" in text("bad_table", "truncated.txt").lower()
    assert "shortest period this table allows" in text("bad_table", "too_fast.txt")
    for k in ("corrupt", "truncated", "too_fast"):
        assert "nothing runs" in text("bad_table", k + ".txt")
    b, _d = bus("bad_table")
    master = [f for f in b.frames if f[1] in (hilcheck.ID_NMT, hilcheck.ID_SYNC, hilcheck.ID_HB_MASTER)
              or 0x200 < f[1] < 0x480 or 0x600 < f[1] < 0x604]
    assert master == [], "a refused table must not put a single frame of the master on the bus"
    assert any(h for h in b.hb), "the drives were on the bus meanwhile"


def test_sdo_configuration_refused_refuses_the_start(run):
    """Node 2 aborts the write of 0x6065 (following error window): vsaexec names the
    node, object, value and abort code, exits 4; nothing is enabled: no NMT start,
    no SYNC, no target, no controlword; the drives stay PRE-OPERATIONAL and Switch
    on disabled."""
    name = "sdo_refused"
    c = config()
    st = steps(name)
    out = text(name, "run.txt")
    b, _d = bus(name)
    value = round(c["drive_follow_window"] * 2 ** 20 / (2 * math.pi))
    want = ("refusing to start: node 2 refused the write of 0x6065:00 (following error window) = 0x%X: SDO abort "
            "0x06090030 (value range of parameter exceeded); nothing runs" % value)
    aborts = [(n, t, d) for n, t, j, d in b.sdo_resp if j == 1 and d[0] == 0x80]
    starts = [x for x in b.nmt if x[2] == 0x01]
    fw = fw_summary(name)
    after = [f for f in b.frames if aborts and f[0] > aborts[0][1] and (f[1] == hilcheck.ID_SYNC or
                                                                        0x200 < f[1] < 0x480)]
    ok = (st["run_rc"] == 4 and want in out and len(aborts) == 1 and not starts and not b.sync_t and not after
          and "OPERATION_ENABLED" not in fw["states"] and fw["nmt"].count("PRE-OPERATIONAL") == 3)
    print("sdo refused: exit %d; %r; abort frame 0x582 %s; NMT start %d, SYNC %d, PDOs %d; drives %s %s"
          % (st["run_rc"], want in out, aborts[0][2].hex() if aborts else "-", len(starts), len(b.sync_t),
             len(after), fw["nmt"], fw["states"]))
    fault_matrix.record("sdo_refused", "exit status %d, the refusal names node 2, 0x6065:00, the value and abort "
                        "0x06090030; no NMT start, %d SYNC, %d PDO; drives %s / %s"
                        % (st["run_rc"], len(b.sync_t), len(after), fw["nmt"].split(",")[0], fw["states"].split(",")[0]),
                        ok, 0)
    assert st["run_rc"] == 4 and want in out, out[-1500:]
    assert len(aborts) == 1 and aborts[0][2][1:4] == bytes([0x65, 0x60, 0x00])
    assert not starts and not b.sync_t and not after
    assert "OPERATION_ENABLED" not in fw["states"] and fw["nmt"].count("PRE-OPERATIONAL") == 3


def request_reply(name, command, pred=lambda m: True):
    """[(control_t, control_reply_t)] for the control messages of `command` in the
    scenario's LCM log that satisfy pred, each with the first reply to that command
    after it. Times: control_t.utime is the sender's clock, the reply's the
    executor's (the same machine)."""
    d = lcm(name)
    replies = [m for _t, m in d[".control_reply"] if m.command == command]
    out = []
    for _t, c in d[".control"]:
        if c.command == command and pred(c):
            r = next((r for r in replies if r.utime >= c.utime), None)
            out.append((c, r))
    return out


def test_period_too_fast_refused(run):
    """At start (exit status 4, nothing sent: test_bad_table_refused_and_nothing_sent)
    and while running over LCM: refused with the reason, the period target kept."""
    st = steps("period_change")
    assert st["too_fast_rc"] == 1, text("period_change", "too_fast.txt")
    # 0.2 s: the table's steepest channel (3.77 rad per unit phase) would need 18.8 rad/s against --vmax 10
    (c, r), = request_reply("period_change", 5, lambda m: abs(m.value - 0.2) < 1e-12)
    assert r is not None and not r.accepted and "too short for the actuator speed limits" in r.reason, r and r.reason
    latency = (r.utime - c.utime) / 1e6
    after = [m for m in states("period_change") if m.utime > r.utime]
    kept = after and all(abs(m.period_target_s - 1.3) < 1e-9 for m in after)
    at_start = steps("bad_table")["too_fast_rc"] == 4
    b, _d = bus("bad_table")
    nothing_sent = not b.sync_t and not [f for f in b.frames if 0x200 < f[1] < 0x480]
    print("period too fast: refused over LCM in %.1f ms (%r), target kept at 1.3 s: %s; at start exit 4: %s, "
          "nothing sent: %s" % (latency * 1e3, r.reason, bool(kept), at_start, nothing_sent))
    ok = latency <= LCM_REPLY_BOUND_S and kept and at_start and nothing_sent
    fault_matrix.record("period_too_fast", "at start: exit status 4, no frame sent; running: refused in %.0f ms "
                        "(\"%s\"), period target kept" % (latency * 1e3, r.reason), ok, latency)
    assert ok


def test_hot_swap_accepted_then_refused(run):
    st = steps("hot_swap")
    assert st["swap_ok_rc"] == 0, text("hot_swap", "swap_ok.txt")
    assert st["swap_bad_rc"] == 1, text("hot_swap", "swap_bad.txt")
    assert st["swap_corrupt_rc"] == 1, text("hot_swap", "swap_corrupt.txt")
    assert st["after_ok_rc"] == 0 and st["after_bad_rc"] == 0, st
    before = hilcheck.parse_state_line(text("hot_swap", "before.txt"))
    after_ok = hilcheck.parse_state_line(text("hot_swap", "after_ok.txt"))
    s = states("hot_swap")
    last = [m for m in s if m.mode == MODE["RUN"]][-1]
    assert last.fault_bits == 0 and all(m.fault_bits == 0 for m in s)
    assert last.table_swaps == 1 and last.table_swaps_refused == 2
    assert after_ok["table_crc"] != before["table_crc"]
    assert (last.table_crc & 0xFFFFFFFF) == after_ok["table_crc"], "a refused swap must keep the running table"
    # switched in at the cycle boundary: the CRC changes between a state with phase
    # near 1 and one with phase near 0 of the next cycle
    for a, b in zip(s, s[1:]):
        if a.table_crc != b.table_crc:
            assert b.cycle == a.cycle + 1 or (b.cycle == a.cycle and b.phase < 0.05), (a.phase, b.phase)
            break
    else:
        raise AssertionError("no state shows the swap")
    swaps = [m for _t, m in lcm("hot_swap")[".control_reply"] if m.command == 7]
    assert [r.accepted for r in swaps] == [True, False, False]
    print("hot swap: accepted at the boundary (CRC 0x%08x -> 0x%08x); refused: %r"
          % (before["table_crc"], after_ok["table_crc"], [r.reason for r in swaps[1:]]))
    assert "continuous" in swaps[1].reason and "crc" in swaps[2].reason.lower()
    (c, r), = request_reply("hot_swap", 7, lambda m: m.arg.endswith("offset.bin"))
    latency = (r.utime - c.utime) / 1e6
    kept = all(m.table_crc == last.table_crc for m in s if m.utime > r.utime)
    print("hot swap: the discontinuous table refused in %.1f ms, table kept: %s" % (latency * 1e3, kept))
    fault_matrix.record("swap_discontinuous", "refused in %.0f ms (\"%s\"), `table_crc` unchanged, RUN on"
                        % (latency * 1e3, r.reason), not r.accepted and kept and latency <= LCM_REPLY_BOUND_S, latency)
    assert not r.accepted and kept and latency <= LCM_REPLY_BOUND_S


# ---------------------------------------------------------------- control

def test_lcm_hold_resume_and_rejections(run):
    """HOLD over LCM quick-stops (HOLD_REQUEST reported, stop QUICK), standing
    enabled; RESUME (no fault latched, no FAULT_RESET needed) ramps back onto the
    path and runs on; a stale run id and another executor's name are rejected
    with the reason and counted. The quick stop begins within LCM_HOLD_BOUND_S
    of the request's utime and lasts as its formula says."""
    name = "control"
    c = config()
    st = steps(name)
    assert st["run_rc"] == 0 and st["hold_rc"] == 0 and st["held_rc"] == 0, st
    assert st["resume_rc"] == 0 and st["resumed_rc"] == 0, st
    assert st["stale_run_id_rc"] == 1, text(name, "stale_run_id.txt")
    assert st["wrong_target_rc"] == 1, text(name, "wrong_target.txt")
    s = states(name)
    # the request's HOLD: from the first HOLD state to the RESUME's ramp (a stall of the
    # loaded VM at the run's end, seen once, lost heartbeats during the final stop and
    # held again, rightly, with HEARTBEAT)
    i0 = next(i for i, m in enumerate(s) if m.mode == MODE["HOLD"])
    i1 = next((i for i in range(i0, len(s)) if s[i].mode != MODE["HOLD"]), len(s))
    held = s[i0:i1]
    assert all(m.fault_bits == FAULT_HOLD_REQUEST and m.stop_kind == STOP_QUICK for m in held), \
        sorted({(hex(m.fault_bits), m.stop_kind) for m in held})
    assert all(max(abs(v) for v in m.cmd_vel) == 0 for m in held)
    assert all(list(m.axis_state) == [AXIS_OPERATION_ENABLED] * 6 for m in held)
    after = s[i1:]
    assert any(m.mode == MODE["RAMP_IN"] for m in after)
    last_run = [m for m in after if m.mode == MODE["RUN"]][-1]
    assert last_run.fault_bits == 0
    assert last_run.ctrl_rejected >= 2 and last_run.ctrl_accepted >= 2
    sent = [(cm, r) for cm, r in request_reply(name, 3) if r is not None and r.accepted]
    assert len(sent) == 1, [(cm.target, cm.run_id) for cm, _r in request_reply(name, 3)]
    cm, r = sent[0]
    t_send = cm.utime / 1e6
    b, _d = bus(name)
    n_req = b.sync_n_at(t_send)
    q = quick_stop_row(name, "lcm_hold", n_req, "the request", int(LCM_HOLD_BOUND_S / c["T"]), (),
                       "; RESUME ramps back and runs; stale run id and wrong target rejected")
    latency = q.t_onset - t_send
    print("control: the quick stop's first decelerated SYNC %.1f ms after the request (reply after %.1f ms; bound "
          "%.0f ms)" % (latency * 1e3, (r.utime - cm.utime) / 1e3, LCM_HOLD_BOUND_S * 1e3))
    assert 0 < latency <= LCM_HOLD_BOUND_S


# ---------------------------------------------------------------- stalls

STALLS = [(20, 0x10), (100, 0x20), (500, 0x30)]   # ms, marker code (scenarios.sh sc_stalls)


def stall_figures(b, code):
    """(stall on the bus in s: the longest SYNC interval between the marker frames
    around SIGSTOP/SIGCONT and the next SYNC; the SYNC after it)"""
    mk = marks(b)
    n0, _t0 = mk[code]
    n1, _t1 = mk[code + 1]
    gaps = [(b.sync_t[n + 1] - b.sync_t[n], n + 1) for n in range(max(n0, 0), min(n1 + 2, len(b.sync_t) - 1))]
    return max(gaps)


def test_stalls_slip_the_phase_and_never_step(run):
    """SIGSTOP/SIGCONT of vsaexec for 20, 100 and 500 ms mid-cycle (--vmax 4,
    --overrun-periods 25 = 200 ms): the largest step between consecutive targets
    on the bus stays within vmax x command period (+ rounding) around every
    stall; 20 and 100 ms slip the phase by the ticks lost (slipped_ticks on LCM)
    and the run goes on without a fault; 500 ms is beyond --overrun-periods: a
    quick stop with OVERRUN, standing enabled."""
    name = "stalls"
    c = config()
    st = steps(name)
    assert st["run_rc"] == 0 and st["after_20_rc"] == 0 and st["after_100_rc"] == 0, st
    b, _d = bus(name)
    vmax = exec_option(name, "--vmax")
    bound = step_bound(vmax)
    s = states(name)
    ov_periods = exec_option(name, "--overrun-periods")
    res = []
    for ms, code in STALLS:
        stall_s, n_after = stall_figures(b, code)
        win = [x for x in steps_between(b) if n_after - 30 <= x[0] <= n_after + 60]
        big = max(x[1][c_] for x in win for c_ in range(6) if x[2][c_])
        # the step across the stall itself: the SYNC before the gap to the one after it
        (across,) = [max(x[1][c_] for c_ in range(6) if x[2][c_]) for x in win if x[0] == n_after]
        t_after = b.sync_t[n_after]
        pre = [m for m in s if m.utime / 1e6 < t_after - stall_s]
        post = [m for m in s if m.utime / 1e6 > t_after + 0.05]
        slipped = post[0].slipped_ticks - pre[-1].slipped_ticks
        res.append((ms, stall_s, big, slipped, n_after, across))
        print("stall %d ms: SYNCs stopped for %.0f ms on the bus; largest target step in the 30 periods before and 60 "
              "after: %.5f rad, across the stall %.5f rad (bound %.5f = vmax %.3g x %.0f ms + rounding); "
              "slipped_ticks +%d (%.0f ms of ticks)" % (ms, stall_s * 1e3, big, across, bound, vmax, c["T"] * 1e3,
                                                        slipped, slipped * c["tick"] * 1e3))
        assert big <= bound + 1e-12 and across <= bound + 1e-12
        assert stall_s >= ms / 1e3 * 0.9
        if ms < 500:
            assert stall_s < ov_periods * c["T"], "the short stall itself was longer than --overrun-periods"
            assert all(m.fault_bits == 0 for m in post if m.utime < post[0].utime + 1e6)
            assert slipped >= stall_s / c["tick"] - 3, "the phase slips by the ticks the stall lost"
    held = check_held(name, FAULT_OVERRUN, STOP_QUICK)
    log = text(name, "exec.log")
    m = re.search(r"loop stalled for (\d+) ticks \(([0-9.]+) ms\): more than --overrun-periods (\d+)", log)
    assert m and int(m.group(3)) == int(ov_periods), log[-2000:]
    n_cont = res[-1][4]
    q = quick_stop_row(name, "overrun", n_cont, "the stall (%s ticks, %s ms, > --overrun-periods %d)"
                       % (m.group(1), m.group(2), int(ov_periods)), DETECT_PERIODS, (),
                       "; stalls of 20 and 100 ms slipped the phase (slipped_ticks +%d, +%d), no fault; largest "
                       "target steps around the 20/100/500 ms stalls %.4f/%.4f/%.4f rad, across them "
                       "%.4f/%.4f/%.4f rad (bound %.4f)"
                       % (res[0][3], res[1][3], res[0][2], res[1][2], res[2][2], res[0][5], res[1][5], res[2][5],
                          bound))
    assert held[0].fault_bits == FAULT_OVERRUN, hex(held[0].fault_bits)
    assert q.length > 0


# ---------------------------------------------------------------- the matrix

def test_fault_matrix_every_row_measured_and_docs_current(run):
    """Every row of the fault matrix was measured by a test above and met its bound;
    build/hil/FAULT_MATRIX.md is written from the results; the copy in the docs
    (executor/FAULT_MATRIX.md, `make fault-matrix`) has the same rows, detection,
    reactions, bounds and LCM reports as the definition."""
    res = fault_matrix.load(fault_matrix.results_dir())
    doc = fault_matrix.table(res, " of the run in build/hil/scenarios")
    with open(os.path.join(REPO, "build", "hil", "FAULT_MATRIX.md"), "w") as f:
        f.write(doc)
    print(doc)
    missing = [k for k in fault_matrix.KEYS if k not in res]
    failed = [k for k in fault_matrix.KEYS if k in res and not res[k]["ok"]]
    assert not missing and not failed, "fault matrix rows not measured: %s; failed: %s" % (missing, failed)
    committed = open(os.path.join(REPO, "executor", "FAULT_MATRIX.md")).read()
    assert fault_matrix.static_part(committed) == fault_matrix.static_part(doc), \
        "executor/FAULT_MATRIX.md is out of date with tests/hil/fault_matrix.py: run make fault-matrix"
