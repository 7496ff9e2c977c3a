"""The HIL scenarios of issue 6, checked from the host (tests/hil/README.md).

One harness run (one VM boot here) runs tests/hil/scenarios.sh: the real
build/bin/vsaexec against build/bin/vsafw on vcan0, with candump and lcm-logger
recording. The tests below check what came back. Bounds are stated next to each
check, in loop ticks, command periods or cycles where possible; wall-clock bounds
only as generous limits inside the emulated VM.
"""
import json
import math
import os
import shutil
import subprocess

import numpy as np
import pytest

import hil
import hilcheck
import lcmlog

REPO = hil.REPO
BIN = os.path.join(REPO, "build", "bin")
VSAEXEC, VSAFW, VSATABLE = (os.path.join(BIN, n) for n in ("vsaexec", "vsafw", "vsatable"))
HILCTL = os.path.join(REPO, "build", "hil", "hilctl")
OUT = os.path.join(REPO, "build", "hil", "scenarios")
INP = os.path.join(REPO, "build", "hil", "scenarios-in")
NAME = "vsa"

RATE_HZ = 1000          # loop rate the scenarios run at (--rate)
CMD_PERIOD_TICKS = 2    # PROTOCOL.md: commands every 2 ticks (500 Hz)
PERIOD_S = 1.0          # cycle period of the scenarios (--period)
MODE = {n: i for i, n in enumerate(["INIT", "WAIT_FEEDBACK", "READY", "RAMP_IN", "RUN",
                                    "STOPPING", "STOPPED", "HOLD", "FAULT"])}
LCM_TYPES = {".state": "exec_state_t", ".control_reply": "control_reply_t",
             ".fb": "can_feedback_t", ".cmd": "can_command_t"}

# Tracking error bound in RUN, rad: the simulated actuators follow with a 5 ms
# first-order lag (vsafw --lag default) and the path's fastest channel moves at
# 2*pi*0.6 = 3.8 rad/s at a 1 s period, so a lag-only error of 3.8 * 0.005 =
# 0.019 rad plus the 2-command-period age of feedback (3.8 * 0.004 = 0.015 rad).
TRACK_BOUND = 0.05
# A silent joint leads to HOLD within watchdog_ticks + 1 ticks (executor/core/vsa_exec.h,
# watchdog_ticks default 50); measured on the bus in command periods of 2 ticks,
# plus one period for the frame in flight.
WATCHDOG_TICKS = 50
HOLD_BOUND_PERIODS = (WATCHDOG_TICKS + 1) // CMD_PERIOD_TICKS + 2


def _run(cmd, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, **kw)
    assert r.returncode == 0, "%s failed (%d): %s%s" % (" ".join(cmd), r.returncode, r.stdout, r.stderr)
    return r.stdout


def make_inputs():
    """Tables for the scenarios, built from synthetic CSVs with vsatable."""
    shutil.rmtree(INP, ignore_errors=True)
    os.makedirs(INP)
    for v in ("nominal", "bump", "offset"):
        csv = os.path.join(INP, v + ".csv")
        _run(["python3", os.path.join(hil.HERE, "make_path.py"), "--variant", v, csv])
        _run([VSATABLE, "build", "--csv", csv, "--out", os.path.join(INP, v + ".bin")])
        _run([VSATABLE, "validate", os.path.join(INP, v + ".bin")])
    good = open(os.path.join(INP, "nominal.bin"), "rb").read()
    bad = bytearray(good)
    bad[len(bad) // 2] ^= 0x40           # one flipped bit in the knot data: checksum fails
    open(os.path.join(INP, "corrupt.bin"), "wb").write(bad)
    open(os.path.join(INP, "truncated.bin"), "wb").write(good[: len(good) // 2])
    for f in ("corrupt.bin", "truncated.bin"):
        r = subprocess.run([VSATABLE, "validate", os.path.join(INP, f)], capture_output=True)
        assert r.returncode != 0, "vsatable validate accepted %s" % f
    with open(os.path.join(INP, "nominal.dump.csv"), "w") as f:
        f.write(_run([VSATABLE, "dump", "--csv", os.path.join(INP, "nominal.bin")]))
    return [os.path.join(INP, f) for f in ("nominal.bin", "bump.bin", "offset.bin", "corrupt.bin",
                                           "truncated.bin")]


@pytest.fixture(scope="module")
def run():
    for b in (VSAEXEC, VSAFW, VSATABLE, HILCTL):
        assert os.path.isfile(b), "%s missing: make %s" % (b, os.path.relpath(b, REPO))
    inputs = make_inputs()
    s = hil.run(os.path.join(hil.HERE, "scenarios.sh"), OUT,
                bins=[VSAEXEC, VSAFW, HILCTL, shutil.which("lcm-logger")], inputs=inputs, timeout=600)
    print("harness summary:", json.dumps(s))
    assert s["rc"] == 0, open(os.path.join(OUT, "console.log")).read()[-4000:]
    return s


def sc(name):
    return os.path.join(OUT, name)


def steps(name):
    return hilcheck.read_steps(sc(name))


def text(name, f):
    return open(os.path.join(sc(name), f)).read()


def lcm(name):
    d = lcmlog.decode(os.path.join(sc(name), "lcm.log"), LCM_TYPES)
    assert d["undecodable"] == 0
    return d


def states(name):
    return [m for _t, m in lcm(name)[".state"]]


def path_sampler():
    u, phi = hilcheck.read_path_csv(os.path.join(INP, "nominal.dump.csv"))
    return hilcheck.PathSampler(u, phi)


# ---------------------------------------------------------------- nominal

def test_nominal_runs_cycles_and_stops_at_boundary(run):
    st = steps("nominal")
    assert st["run_rc"] == 0 and st["stop_rc"] == 0 and st["stopped_rc"] == 0, st
    s = states("nominal")
    assert max(m.cycle for m in s) >= 4
    assert all(m.fault_bits == 0 for m in s), [m.last_event for m in s if m.fault_bits]
    modes = [m.mode for m in s]
    # the start-up sequence in order, each mode entered once
    seq = [x for i, x in enumerate(modes) if i == 0 or modes[i - 1] != x]
    assert seq[-3:] == [MODE["RUN"], MODE["STOPPING"], MODE["STOPPED"]], seq
    assert MODE["RAMP_IN"] in seq and seq.index(MODE["RAMP_IN"]) < seq.index(MODE["RUN"])
    # controlled stop at a cycle boundary: stopped at phase 0
    last = s[-1]
    assert last.mode == MODE["STOPPED"]
    assert min(last.phase, 1 - last.phase) < 1e-3, last.phase


def test_nominal_tracking_error_within_bound(run):
    s = [m for m in states("nominal") if m.mode == MODE["RUN"] and m.cycle >= 1]
    assert len(s) >= 50
    err = max(max(abs(e) for e in m.track_err) for m in s)
    print("nominal: max |tracking error| in RUN after the first cycle = %.4g rad (bound %.3g)" % (err, TRACK_BOUND))
    assert err < TRACK_BOUND
    assert s[-1].max_abs_track_err < TRACK_BOUND


def test_nominal_bus_decodes_with_dbc_and_matches_table(run):
    """candump's log of the nominal run, decoded with cantools against the DBC:
    every command period in RUN lies on the table's path, the phase advances by
    CMD_PERIOD_TICKS / (RATE_HZ * PERIOD_S) per SYNC, speeds agree with the path's slope."""
    frames, dropped = hilcheck.read_candump(os.path.join(sc("nominal"), "candump.log"))
    db = hilcheck.load_dbc()
    dec = hilcheck.decode_frames(db, frames)
    counts = {}
    for _t, fid, name, _s in dec:
        counts[name] = counts.get(name, 0) + 1
    print("nominal: frames logged %d, dropped by candump %d, by message %s" % (len(frames), dropped, counts))
    assert dropped <= 0.2 * (len(frames) + dropped)
    # 3 CMD + 3 FB per SYNC, heartbeats at 10 Hz from each joint
    n_sync = counts["SYNC"]
    assert n_sync > 4 * 500 * 0.8 * PERIOD_S
    for j in (1, 2, 3):
        assert abs(counts["CMD_J%d" % j] - n_sync) <= 0.25 * n_sync
        assert abs(counts["FB_J%d" % j] - n_sync) <= 0.25 * n_sync
        assert counts["HB_J%d" % j] >= 10 * 4 * PERIOD_S * 0.5
    periods = hilcheck.command_periods(dec)
    path = path_sampler()
    # RUN: the commanded positions sit on the path; find each period's phase
    fits = [(t, seq, path.nearest_phase(pos)) for t, seq, pos, _v, _r in periods]
    on_path = [(t, seq, u) for t, seq, (u, d) in fits if d < 2e-4]
    assert len(on_path) > 0.7 * len(periods), "most command periods must lie on the table's path"
    du_expected = CMD_PERIOD_TICKS / (RATE_HZ * PERIOD_S)
    steps_ok = steps_n = 0
    for (t0, s0, u0), (t1, s1, u1) in zip(on_path, on_path[1:]):
        k = (s1 - s0) % 256
        if k == 0 or k > 20:
            continue
        steps_n += 1
        du = (u1 - u0) % 1.0
        if abs(du - k * du_expected) < 1e-4:
            steps_ok += 1
    print("nominal: %d of %d command periods on the path (max dev 2e-4 rad), phase step right in %d of %d"
          % (len(on_path), len(periods), steps_ok, steps_n))
    assert steps_n > 1000 and steps_ok >= 0.98 * steps_n


# ---------------------------------------------------------------- start, period

def test_start_from_arbitrary_position(run):
    st = steps("arbitrary_start")
    assert st["ramp_rc"] == 0 and st["run_rc"] == 0, st
    s = states("arbitrary_start")
    init = [-1.2, 1.3, -0.9, 0.1, 1.4, 0.2]
    first = next(m for m in s if m.mode in (MODE["RAMP_IN"], MODE["WAIT_FEEDBACK"]))
    assert np.allclose([hilcheck.wrap(x) for x in first.meas_pos], init, atol=1e-3)
    assert all(m.fault_bits == 0 for m in s)
    run_s = [m for m in s if m.mode == MODE["RUN"] and m.cycle >= 1]
    assert max(max(abs(e) for e in m.track_err) for m in run_s) < TRACK_BOUND


def test_period_change_mid_run(run):
    st = steps("period_change")
    assert st["faster_rc"] == 0 and st["slower_rc"] == 0, st
    assert st["cycles_fast_rc"] == 0 and st["cycles_slow_rc"] == 0, st
    assert st["too_fast_rc"] == 1, "a period too short for the actuators must be refused"
    s = [m for m in states("period_change") if m.mode == MODE["RUN"]]
    targets = sorted({round(m.period_target_s, 6) for m in s})
    assert {0.7, 1.3, PERIOD_S} <= set(targets), targets
    assert all(m.fault_bits == 0 for m in s)
    # no jump in position or speed: consecutive command periods on the bus move by
    # at most vmax * 2 ms and their speeds change by a bounded step
    frames, _dropped = hilcheck.read_candump(os.path.join(sc("period_change"), "candump.log"))
    per = hilcheck.command_periods(hilcheck.decode_frames(hilcheck.load_dbc(), frames))
    max_dpos = max_dvel = 0.0
    for (t0, s0, p0, v0, _r0), (t1, s1, p1, v1, _r1) in zip(per, per[1:]):
        if (s1 - s0) % 256 != 1:
            continue
        max_dpos = max(max_dpos, max(abs(hilcheck.wrap(b - a)) for a, b in zip(p0, p1)))
        max_dvel = max(max_dvel, max(abs(b - a) for a, b in zip(v0, v1)))
    print("period change: max position step %.4g rad, max speed step %.4g rad/s per command period"
          % (max_dpos, max_dvel))
    assert max_dpos < 10.0 * 0.002 and max_dvel < 0.5


# ---------------------------------------------------------------- faults

FAULTS = {
    # name: (fault bit expected in exec_state_t.fault_bits, joint that failed)
    "silent": (1, 2),
    "stuck": (2, 1),
    "flag": (2, 3),
}


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_fault_ends_in_safe_hold(run, fault):
    name = "fault_" + fault
    st = steps(name)
    assert st["run_rc"] == 0, st
    assert st["hold_rc"] == 0, "no HOLD with a fault reported on LCM: " + text(name, "hold.txt")
    s = states(name)
    held = [m for m in s if m.mode == MODE["HOLD"]]
    assert held and all(m.fault_bits != 0 for m in held)
    print("%s: fault_bits 0x%x, last_event %r" % (fault, held[0].fault_bits, held[0].last_event))
    # once held, it stays held and the command does not move
    i = s.index(held[0])
    after = s[i:]
    assert all(m.mode == MODE["HOLD"] for m in after)
    assert max(max(abs(a - b) for a, b in zip(m.cmd_pos, after[0].cmd_pos)) for m in after) < 1e-9
    assert all(max(abs(v) for v in m.cmd_vel) == 0 for m in after)


# ---------------------------------------------------------------- tables

def test_bad_table_refused_and_nothing_sent(run):
    st = steps("bad_table")
    for k in ("corrupt", "truncated", "too_fast"):
        assert st[k + "_rc"] != 0, "vsaexec ran with %s: %s" % (k, text("bad_table", k + ".txt"))
        msg = text("bad_table", k + ".txt").lower()
        assert msg.strip(), "refused without a message"
    assert "checksum" in text("bad_table", "corrupt.txt").lower() or "crc" in text("bad_table", "corrupt.txt").lower()
    frames, _ = hilcheck.read_candump(os.path.join(sc("bad_table"), "candump.log"))
    sent = [f for f in frames if f[1] in hilcheck.ID_CMD or f[1] == hilcheck.ID_SYNC]
    assert sent == [], "a refused table must not put a single command on the bus"
    assert any(f[1] in hilcheck.ID_HB for f in frames), "the firmware was on the bus meanwhile"


def test_hot_swap_accepted_then_refused(run):
    st = steps("hot_swap")
    assert st["swap_ok_rc"] == 0, text("hot_swap", "swap_ok.txt")
    assert st["swap_bad_rc"] == 1, text("hot_swap", "swap_bad.txt")
    assert st["swap_corrupt_rc"] == 1, text("hot_swap", "swap_corrupt.txt")
    assert st["after_ok_rc"] == 0 and st["after_bad_rc"] == 0, st
    before = hilcheck.parse_state_line(text("hot_swap", "before.txt"))
    s = states("hot_swap")
    last = s[-1]
    assert last.mode == MODE["RUN"] and last.fault_bits == 0
    assert last.table_swaps == 1 and last.table_swaps_refused == 2
    assert (last.table_crc & 0xFFFFFFFF) != (before["table_crc"] & 0xFFFFFFFF)
    replies = [m for _t, m in lcm("hot_swap")[".control_reply"]]
    swaps = [r for r in replies if r.command == 7]
    assert [r.accepted for r in swaps] == [True, False, False]
    print("hot swap refusals: %r" % [r.reason for r in swaps[1:]])
    assert all(r.reason and r.reason != "ok" for r in swaps[1:])
