"""The HIL scenarios of issue 6, checked from the host (tests/hil/README.md).

One harness run (one VM boot here) runs tests/hil/scenarios.sh: the real
build/bin/vsaexec against build/bin/vsafw on vcan0, with candump and lcm-logger
recording. The tests below check what came back. Bounds are stated next to each
check, in loop ticks, command periods or cycles where possible; wall-clock bounds
only as generous limits inside the emulated VM.
"""
import functools
import json
import math
import os
import shutil
import subprocess

import numpy as np
import pytest

import fault_matrix
import hil
import hilcheck
import lcmlog

REPO = hil.REPO
BIN = os.path.join(REPO, "build", "bin")
VSAEXEC, VSAFW = (os.path.join(BIN, n) for n in ("vsaexec", "vsafw"))
HILCTL = os.path.join(REPO, "build", "hil", "hilctl")
VSATABLE = os.path.join(BIN, "vsatable")      # builds, validates and samples the tables
OUT = os.path.join(REPO, "build", "hil", "scenarios")
INP = os.path.join(REPO, "build", "hil", "scenarios-in")
NAME = "vsa"

PERIOD_S = 1.0          # cycle period of the scenarios (--period)
RANGE_MARGIN = 0.3      # limited.bin: phi5's limits around its path range, rad (scenarios.sh sc_range)
MODE = {n: i for i, n in enumerate(["INIT", "WAIT_FEEDBACK", "READY", "RAMP_IN", "RUN",
                                    "STOPPING", "STOPPED", "HOLD", "FAULT"])}
# lcmtypes/exec_state_t.lcm FAULT_*
FAULT_FEEDBACK_TIMEOUT, FAULT_JOINT_FAULT, FAULT_CAN_BUS, FAULT_STALE = 1, 2, 16, 32
FAULT_HOLD_REQUEST, FAULT_FEEDBACK_RANGE, FAULT_DUPLICATE_NODE = 512, 2048, 4096
LCM_TYPES = {".state": "exec_state_t", ".control_reply": "control_reply_t", ".control": "control_t",
             ".fb": "can_feedback_t", ".cmd": "can_command_t"}
FW_LAG_S = 0.005        # vsafw --lag default: first-order lag of every actuator
# Scheduling allowance: the emulated VM stalls processes for tens of ms on a loaded
# host; 20 ms of path motion is allowed on top of the physics in the bounds below.
STALL_S = 0.020
# A silent joint leads to HOLD within watchdog_ticks + 1 ticks (executor/core/vsa_exec.h;
# watchdog_ticks from config()); on the bus, in command periods of `ticks` ticks,
# plus the tick the feedback arrived in and the next command period.
# A joint that reports FAULT (stuck actuator, fault flag) leads to HOLD in the same
# tick its feedback is read: on the bus within this many command periods.
JOINT_FAULT_BOUND_PERIODS = 3
# Duplicated node: HOLD once 3 command periods had a duplicate (vsaexec.c
# DUP_HOLD_PERIODS), read in the next tick: on the bus within one period more.
DUPLICATE_BOUND_PERIODS = 4
# Bus-off: the error frame is read in the next tick, HOLD at once; on the bus in
# the next command period (or the one after, if that tick had already sent).
BUS_OFF_BOUND_PERIODS = 2
# TX queue full: HOLD after 10 command periods of failed sends (vsaexec.c
# TX_FAIL_HOLD_PERIODS, 4 frames each), counted in loop ticks by the executor.
TX_FAIL_HOLD_PERIODS = 10
# Requests over LCM, in the VM: delivery (UDP multicast on loopback) and
# scheduling of three processes; a reply, and a HOLD on the bus, within these.
LCM_REPLY_BOUND_S = 0.5
LCM_HOLD_BOUND_S = 0.25


def config():
    """What scenarios.sh ran with (its config.txt): loop rate, command rate, loop
    ticks per command period, watchdog ticks, the joints' following-error limit."""
    import re
    t = open(os.path.join(OUT, "config.txt")).read()
    m = re.search(r"loop (\d+) Hz, commands (\d+) Hz, watchdog (\d+) ticks .*follow limit ([0-9.]+) rad", t)
    rate, cmd, wd, follow = int(m.group(1)), int(m.group(2)), int(m.group(3)), float(m.group(4))
    return rate, cmd, rate // cmd, wd, follow


def _run(cmd, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, **kw)
    assert r.returncode == 0, "%s failed (%d): %s%s" % (" ".join(cmd), r.returncode, r.stdout, r.stderr)
    return r.stdout


def nominal_rows():
    """[(t, phi1..phi6)] of the nominal path CSV (make_path.py)."""
    import csv
    with open(os.path.join(INP, "nominal.csv")) as f:
        return [(float(r["t"]), *(float(r["phi%d" % k]) for k in range(1, 7))) for r in csv.DictReader(f)]


def phi5_limits():
    """limited.bin's limits of phi5: its range on the nominal path +- RANGE_MARGIN."""
    phi5 = [r[5] for r in nominal_rows()]
    return min(phi5) - RANGE_MARGIN, max(phi5) + RANGE_MARGIN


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
    # limited.bin: nominal with VSA actuator 2 (phi5) limited to its path range +- 0.3 rad
    lo, hi = phi5_limits()
    # the joints power up at the path's start (0 would be outside phi5's limits: start refused)
    with open(os.path.join(INP, "limited.init"), "w") as f:
        f.write(",".join("%.6f" % x for x in nominal_rows()[0][1:]))
    _run([VSATABLE, "build", "--csv", os.path.join(INP, "nominal.csv"), "--out", os.path.join(INP, "limited.bin"),
          "--limit", "phi5=%.6f,%.6f" % (lo, hi)])
    for f in ("corrupt.bin", "truncated.bin"):
        r = subprocess.run([VSATABLE, "validate", os.path.join(INP, f)], capture_output=True)
        assert r.returncode != 0, "the table reader accepted %s" % f
    with open(os.path.join(INP, "nominal.dump.csv"), "w") as f:
        f.write(_run([VSATABLE, "dump", "--csv", "--samples", "4000", os.path.join(INP, "nominal.bin")]))
    return [os.path.join(INP, f) for f in ("nominal.bin", "bump.bin", "offset.bin", "corrupt.bin",
                                           "truncated.bin", "limited.bin", "limited.init")]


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


def sc(name):
    return os.path.join(OUT, name)


def steps(name):
    return hilcheck.read_steps(sc(name))


def text(name, f):
    return open(os.path.join(sc(name), f)).read()


@functools.lru_cache(maxsize=None)
def lcm(name):
    d = lcmlog.decode(os.path.join(sc(name), "lcm.log"), LCM_TYPES)
    assert d["undecodable"] == 0
    return d


def states(name):
    return [m for _t, m in lcm(name)[".state"]]


def path_sampler():
    u, phi = hilcheck.read_path_csv(os.path.join(INP, "nominal.dump.csv"))
    return hilcheck.PathSampler(u, phi)


# ---------------------------------------------------------------- helpers

def path_speed_peak(period_s):
    """Fastest channel speed on the nominal path at a period, rad/s (from the table's slopes)."""
    import csv
    with open(os.path.join(INP, "nominal.dump.csv")) as f:
        rows = list(csv.DictReader(f))
    return max(abs(float(r["dphi%d" % k])) for r in rows for k in range(1, 7)) / period_s


def clean_run_states(s, settle_s=0.1):
    """RUN states after the first cycle with no loop overrun in the settle_s before
    them: a stall of the emulated VM stalls the simulated joints too, and they take
    some command periods to catch up with the path (seen: 130 ms stall, errors of
    0.45, 0.31, 0.22 rad in the next three states)."""
    out = []
    for i, b in enumerate(s):
        if b.mode != MODE["RUN"] or b.cycle < 1 or i == 0:
            continue
        j = i - 1
        while j > 0 and b.utime - s[j].utime < settle_s * 1e6:
            j -= 1
        if b.overruns == s[j].overruns:
            out.append(b)
    return out


@functools.lru_cache(maxsize=None)
def bus(name):
    frames, dropped = hilcheck.read_candump(os.path.join(sc(name), "candump.log"))
    return frames, dropped, hilcheck.decode_frames(hilcheck.load_dbc(), frames)


def bus_tracking(dec):
    """Per feedback frame of an ENABLED joint: |command applied at SYNC s - position
    sampled at SYNC s| (max of the joint's two channels), s = the frame's seq_echo."""
    last, cur, errs = {}, {}, []
    for _t, fid, name, sig in dec:
        if fid in hilcheck.ID_CMD:
            cur[hilcheck.ID_CMD.index(fid)] = sig
        elif fid == hilcheck.ID_SYNC:
            if len(cur) == 3:
                last[int(sig["seq"])] = cur
            cur = {}
        elif fid in hilcheck.ID_FB and sig["state"] == 2:
            j = hilcheck.ID_FB.index(fid)
            c = last.get(int(sig["seq_echo"]))
            if c:
                errs.append(max(abs(hilcheck.wrap(c[j]["pos_primary"] - sig["pos_primary"])),
                                abs(hilcheck.wrap(c[j]["pos_vsa"] - sig["pos_vsa"]))))
    return sorted(errs)


def run_window(name, settled=False):
    """CLOCK_REALTIME (s) from the first RUN state with cycle >= 1 (and, if settled,
    the period slew finished) to the last RUN state."""
    s = states(name)
    run = [m for m in s if m.mode == MODE["RUN"]]
    t0 = next(m.utime for m in run if m.cycle >= 1 and
              (not settled or abs(m.period_s - m.period_target_s) < 1e-9)) / 1e6
    return t0, run[-1].utime / 1e6


# ---------------------------------------------------------------- nominal

def test_nominal_runs_cycles_and_stops_at_boundary(run):
    st = steps("nominal")
    assert st["run_rc"] == 0 and st["stop_rc"] == 0 and st["stopped_rc"] == 0, st
    assert st["exec_exit"] == 0
    s = states("nominal")
    assert max(m.cycle for m in s) >= 5
    assert all(m.fault_bits == 0 for m in s), [m.last_event for m in s if m.fault_bits]
    # start-up in order, each once (the executor's event log names every transition;
    # the 50 Hz state may miss a short mode): wait for feedback, ramp, run, stop, stopped
    import re
    seq = re.findall(r"^vsaexec: mode \w+ -> (\w+)", text("nominal", "exec.log"), re.M)
    assert seq[:5] == ["WAIT_FEEDBACK", "RAMP", "RUN", "STOPPING", "STOPPED"], seq
    modes = [m.mode for m in s]
    assert modes.index(MODE["RAMP_IN"]) < modes.index(MODE["RUN"]) < modes.index(MODE["STOPPED"])
    # controlled stop at a cycle boundary: stopped at phase 0
    stopped = [m for m in s if m.mode == MODE["STOPPED"]]
    assert all(min(m.phase, 1 - m.phase) < 1e-6 for m in stopped), stopped[0].phase
    print("nominal: %d cycles, %d overruns in %d ticks (emulated VM), modes %s"
          % (stopped[-1].cycle, stopped[-1].overruns, stopped[-1].tick, seq))


def test_nominal_tracking_error_within_bound(run):
    """Bounds: v = the path's peak speed at the 1 s period (3.8 rad/s).
    - On the bus, the position each joint samples at SYNC s against the command
      applied at SYNC s: the actuators' 5 ms lag (feed-forward extrapolated), so
      99 % within v * (lag + STALL_S), and all within vsafw's following limit.
    - The executor's own tracking error (LCM, command now against the latest
      feedback, up to 2 command periods old): in RUN after the first cycle, without
      a loop overrun since the previous state, 95 % within v * (lag + 3 command
      periods + STALL_S)."""
    rate, cmd, _ticks, _wd, follow = config()
    v = path_speed_peak(PERIOD_S)
    _f, _d, dec = bus("nominal")
    errs = bus_tracking(dec)
    p50, p99, mx = errs[len(errs) // 2], errs[int(0.99 * len(errs))], errs[-1]
    b_bus = v * (FW_LAG_S + STALL_S)
    print("nominal: bus tracking error over %d feedback frames: median %.4f, p99 %.4f, max %.4f rad "
          "(bound p99 %.4f, max %.2f)" % (len(errs), p50, p99, mx, b_bus, follow))
    assert len(errs) > 3 * cmd * 3 * PERIOD_S
    assert p99 < b_bus and mx < follow
    clean = clean_run_states(states("nominal"))
    assert len(clean) >= 50
    e = sorted(max(abs(x) for x in m.track_err) for m in clean)
    e50, e95, emax = e[len(e) // 2], e[int(0.95 * len(e))], e[-1]
    b_lcm = v * (FW_LAG_S + 3.0 / cmd + STALL_S)
    print("nominal: executor's tracking error (LCM) in RUN, %d states without a loop overrun: "
          "median %.4f, p95 %.4f, max %.4f rad (bound p95 %.4f, max %.2f)" % (len(e), e50, e95, emax, b_lcm, follow))
    # (a stalled firmware process is not an executor overrun: hence p95, and the max
    # only against the joints' following limit)
    assert e95 < b_lcm and emax < follow
    assert states("nominal")[-1].max_abs_track_err < follow


def test_nominal_bus_decodes_with_dbc_and_matches_table(run):
    """candump's log of the nominal run, decoded with cantools against the DBC:
    frame counts per message, every command period in RUN on the table's path
    (vsatable dump --csv), the phase advancing by
    ticks_per_command / (rate * period) per SYNC."""
    rate, cmd, ticks, _wd, _follow = config()
    frames, dropped, dec = bus("nominal")
    counts = {}
    for _t, _fid, name, _s in dec:
        counts[name] = counts.get(name, 0) + 1
    known = {m.frame_id for m in hilcheck.load_dbc().messages}
    unknown = [f for f in frames if f[1] not in known]
    print("nominal: frames logged %d (dropped by candump %d), by message %s"
          % (len(frames), dropped, dict(sorted(counts.items()))))
    assert unknown == [] and dropped <= 0.01 * len(frames)
    n_sync = counts["SYNC"]
    assert n_sync > 4 * cmd * PERIOD_S
    for j in (1, 2, 3):
        assert abs(counts["CMD_J%d" % j] - n_sync) <= 5          # 3 CMD per SYNC (the first SYNCs disable, no CMD)
        assert abs(counts["FB_J%d" % j] - n_sync) <= 0.02 * n_sync  # one FB per SYNC per joint
    span = frames[-1][0] - frames[0][0]
    for j in (1, 2, 3):
        hb = counts["HB_J%d" % j] / span
        assert 5 < hb < 15, "heartbeat of joint %d at %.1f Hz, 10 Hz expected" % (j, hb)
    t0, t1 = run_window("nominal", settled=True)
    periods = [p for p in hilcheck.command_periods(dec) if t0 <= p[0] <= t1]
    path = path_sampler()
    fits = [(t, seq, path.nearest_phase(pos)) for t, seq, pos, _v, _r in periods]
    dev = max(d for _t, _s, (_u, d) in fits)
    # phase from an integer tick count: every step between consecutive SYNCs is a
    # whole number of ticks, never fewer than `ticks`; more only when the loop
    # overran (skipped ticks), and every skipped tick is counted in `overruns`
    tick_du = 1.0 / (rate * PERIOD_S)
    n = exact = integral = short = skipped = 0
    for (_t0, s0, (u0, _)), (_t1, s1, (u1, _)) in zip(fits, fits[1:]):
        if (s1 - s0) % 256 != 1:
            continue
        n += 1
        k = ((u1 - u0) % 1.0) / tick_du
        integral += abs(k - round(k)) < 0.02
        exact += round(k) == ticks and abs(k - ticks) < 0.02
        short += round(k) < ticks
        skipped += max(0, round(k) - ticks)
    # (states come every 20 ms: the window is widened by 100 ms each side, and the
    # comparison allows 10 ticks for its edges)
    run_states = [m for m in states("nominal") if t0 - 0.1 <= m.utime / 1e6 <= t1 + 0.1]
    overran = run_states[-1].overruns - run_states[0].overruns
    print("nominal: %d command periods in RUN at the set period, max distance from the table's path "
          "%.2e rad; phase steps: %d of %d whole ticks, %d exactly %d ticks; %d ticks skipped, "
          "%d overruns counted meanwhile" % (len(fits), dev, integral, n, exact, ticks, skipped, overran))
    # quantisation 7.5e-7 rad, table tolerance 1e-4 rad, dump sampling 2.5e-4 in phase
    assert len(fits) > 2 * cmd * PERIOD_S and dev < 2e-4
    assert integral >= 0.99 * n and short == 0
    assert skipped <= overran + 10


# ---------------------------------------------------------------- start, period

def test_start_from_arbitrary_position(run):
    st = steps("arbitrary_start")
    assert st["ramp_rc"] == 0 and st["run_rc"] == 0, st
    s = states("arbitrary_start")
    init = [-1.2, 1.3, -0.9, 0.1, 1.4, 0.2]
    # on the bus: the joints report where they are; the executor's first commands
    # are those measured positions (a controller is enabled on a fresh command)
    _f, _d, dec = bus("arbitrary_start")
    fb0 = {}
    for _t, fid, _n, sig in dec:
        if fid in hilcheck.ID_FB and fid not in fb0:
            fb0[fid] = sig
    got = [fb0[hilcheck.ID_FB[j]]["pos_primary"] for j in range(3)] + \
          [fb0[hilcheck.ID_FB[j]]["pos_vsa"] for j in range(3)]
    assert np.allclose(got, init, atol=1e-5), got
    # (the ramp runs on the loop's clock: after an emulator stall before the first
    # command the ramp has already moved a little, at most 0.1 rad here)
    first_cmd = hilcheck.command_periods(dec)[0][2]
    assert np.allclose(first_cmd, init, atol=0.1), first_cmd
    first = next(m for m in s if m.mode == MODE["RAMP_IN"])
    print("arbitrary start: joints at %s, first command %s, first RAMP_IN state measures %s"
          % (np.round(got, 4), np.round(first_cmd, 4), np.round(first.meas_pos, 4)))
    assert all(m.fault_bits == 0 for m in s)
    ramp = [m for m in s if m.mode == MODE["RAMP_IN"]]
    vmax = max(max(abs(x) for x in m.cmd_vel) for m in ramp)
    print("arbitrary start: %d ramp states, peak commanded speed %.3f rad/s (vsaexec --vmax 10)"
          % (len(ramp), vmax))
    assert len(ramp) >= 5 and 0 < vmax <= 10.0
    e = sorted(max(abs(x) for x in m.track_err) for m in clean_run_states(s))
    assert e[int(0.95 * len(e))] < path_speed_peak(PERIOD_S) * (FW_LAG_S + 3.0 / config()[1] + STALL_S)
    assert e[-1] < config()[4]


def test_period_change_mid_run(run):
    st = steps("period_change")
    assert st["faster_rc"] == 0 and st["slower_rc"] == 0, st
    assert st["cycles_fast_rc"] == 0 and st["cycles_slow_rc"] == 0, st
    assert st["too_fast_rc"] == 1, "a period too short for the actuators must be refused"
    s = [m for m in states("period_change") if m.mode == MODE["RUN"]]
    targets = sorted({round(m.period_target_s, 6) for m in s})
    assert {0.7, 1.3, PERIOD_S} <= set(targets), targets
    assert all(m.fault_bits == 0 for m in s)
    # the instantaneous period slews between the targets, never outside them
    assert all(0.7 - 1e-6 <= m.period_s <= 1.3 + 1e-6 for m in s if m.cycle >= 1)
    # No jump in position or speed, on the bus: every command in RUN lies on the
    # table's path (position continuous along it), and the phase advance per
    # command period (the phase rate, 1/period, to which the speed is proportional)
    # changes smoothly. Without a slew, 1.0 -> 0.7 s would change the rate by
    # 0.43 /s in one command period. Steps where the loop overran (ticks skipped,
    # counted in `overruns`) advance the phase by more and are left out.
    rate, cmd, ticks, _wd, _follow = config()
    t0, t1 = run_window("period_change")
    _f, _d, dec = bus("period_change")
    per = [p for p in hilcheck.command_periods(dec) if t0 <= p[0] <= t1]
    path = path_sampler()
    fits = [(sq, *path.nearest_phase(pos)) for _t, sq, pos, _v, _r in per]
    dev = max(f[2] for f in fits)
    r = []
    for a, b in zip(fits, fits[1:]):
        ok = (b[0] - a[0]) % 256 == 1
        r.append(((b[1] - a[1]) % 1.0) * rate / ticks if ok else None)
    r_max = 1 / 0.7 * 1.02
    smooth = [x for x in r if x is not None and x <= r_max]
    d = [abs(b - a) for a, b in zip(r, r[1:]) if a is not None and b is not None and a <= r_max and b <= r_max]
    print("period change: targets %s; %d command periods in RUN, max distance from the path %.2e rad; "
          "phase rate %.3f..%.3f /s, largest change %.4f /s per command period (bound 0.02); "
          "%d of %d steps after an overrun left out"
          % (targets, len(fits), dev, min(smooth), max(smooth), max(d), len(r) - len(smooth), len(r)))
    assert dev < 2e-4
    assert 1 / 1.3 * 0.98 < min(smooth) and max(smooth) <= r_max
    assert max(smooth) > 1 / 0.8, "the period did get shorter"
    assert len(d) >= 100 and max(d) < 0.02


# ---------------------------------------------------------------- faults

FAULTS = {
    # scenario: (fault bit in exec_state_t.fault_bits, the joint that failed)
    "silent": (FAULT_FEEDBACK_TIMEOUT, 2),
    "stuck": (FAULT_JOINT_FAULT, 1),
    "flag": (FAULT_JOINT_FAULT, 3),
    "delayed": (FAULT_FEEDBACK_TIMEOUT, 1),
}


def hold_onset(per, after_t):
    """The first command period after after_t whose six speeds are all 0 (HOLD)."""
    return next(p for p in per if p[0] > after_t and max(abs(v) for v in p[3]) == 0)


def first_run_time(name):
    """VM time (s) of the first RUN state after the first cycle: the bus is in RUN from here."""
    return next(m.utime for m in states(name) if m.mode == MODE["RUN"] and m.cycle >= 1) / 1e6


def fresh_feedback(dec, joint):
    """(t, seq_echo) of joint's FB frames that are fresh (PROTOCOL.md: seq - seq_echo <= 2,
    seq the latest SYNC on the bus before the frame)."""
    out, seq = [], None
    for t, fid, _n, sig in dec:
        if fid == hilcheck.ID_SYNC:
            seq = int(sig["seq"])
        elif fid == hilcheck.ID_FB[joint - 1] and seq is not None:
            if (seq - int(sig["seq_echo"])) % 256 <= 2:
                out.append((t, int(sig["seq_echo"])))
    return out


def check_hold(name, bit):
    """The common part of every fault that ends in HOLD: reached, the fault bit on
    every HOLD state, the set-point frozen with speed 0, exit status 5. Returns the
    HOLD states."""
    st = steps(name)
    assert st["hold_rc"] == 0, "no HOLD with a fault reported on LCM: " + text(name, "hold.txt")
    assert st["exec_exit"] == 5, "vsaexec's exit status after a hold: 5"
    s = states(name)
    held = [m for m in s if m.mode == MODE["HOLD"]]
    assert held and all(m.fault_bits & bit for m in held), [hex(m.fault_bits) for m in held]
    i = s.index(held[0])
    assert all(m.mode in (MODE["HOLD"], MODE["READY"]) for m in s[i:])   # READY: after SIGTERM
    assert max(max(abs(a - b) for a, b in zip(m.cmd_pos, held[0].cmd_pos)) for m in held) < 1e-9
    assert all(max(abs(v) for v in m.cmd_vel) == 0 for m in held)
    print("%s: fault_bits 0x%x, last_event %r" % (name, held[0].fault_bits, held[0].last_event))
    return held


def bus_reaction(name, t_f, s_f, bound, what):
    """HOLD on the bus after a fault seen at VM time t_f in command period s_f
    (SYNC seq): records and checks the number of command periods."""
    _rate, cmd, ticks, _wd, _follow = config()
    _f, _d, dec = bus(name)
    h = hold_onset(hilcheck.command_periods(dec), t_f)
    k = (h[1] - s_f) % 256
    print("%s: HOLD on the bus %d command periods (%d ticks; %.1f ms VM time) after %s (bound %d periods)"
          % (name, k, k * ticks, (h[0] - t_f) * 1e3, what, bound))
    return k, "%d command period%s (%.0f ms VM) after %s" % (k, "" if k == 1 else "s", (h[0] - t_f) * 1e3, what), \
        0 < k <= bound


# scenario: (fault bit in exec_state_t.fault_bits, the joint that failed)
FAULTS = {
    "silent": (FAULT_FEEDBACK_TIMEOUT, 2),
    "stuck": (FAULT_JOINT_FAULT, 1),
    "flag": (FAULT_JOINT_FAULT, 3),
    "delayed": (FAULT_FEEDBACK_TIMEOUT, 1),
}


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_fault_ends_in_safe_hold(run, fault):
    """Fault matrix rows silent, delayed, stuck, flag."""
    name = "fault_" + fault
    bit, joint = FAULTS[fault]
    st = steps(name)
    if fault != "delayed":
        assert st["run_rc"] == 0, "did not reach RUN before the fault: " + text(name, "run.txt")
    held = check_hold(name, bit)
    _rate, _cmd, ticks, wd, _follow = config()
    _f, _d, dec = bus(name)
    t_run = first_run_time(name)
    if fault in ("silent", "delayed"):
        # from the joint's last fresh feedback before the HOLD
        t_h = hold_onset(hilcheck.command_periods(dec), t_run)[0]
        t_f, s_f = [f for f in fresh_feedback(dec, joint) if f[0] < t_h][-1]
        bound = -(-(wd + 1 + ticks) // ticks) + 1
        what = "joint %d's last fresh feedback" % joint
    else:
        fb = [(t, sig) for t, fid, _n, sig in dec if fid == hilcheck.ID_FB[joint - 1]]
        t_f, s_f = next((t, int(sig["seq_echo"])) for t, sig in fb if sig["state"] == 3)   # FAULT reported
        bound = JOINT_FAULT_BOUND_PERIODS
        what = "the FB reporting FAULT"
    k, measured, ok = bus_reaction(name, t_f, s_f, bound, what)
    extra = ""
    if fault == "delayed":
        stale = held[-1].can_rx_stale
        print("%s: %d stale feedback frames counted" % (fault, stale))
        extra = "; %d stale frames counted" % stale
        ok = ok and stale > 100 and held[0].fault_bits & FAULT_STALE
    fault_matrix.record(fault, measured + " (bound %d)" % bound + extra, ok, k)
    assert 0 < k <= bound
    if fault == "delayed":
        assert held[-1].can_rx_stale > 100 and held[0].fault_bits & FAULT_STALE


def test_dropped_feedback_keeps_running_and_is_counted(run):
    """20 % of joint 2's feedback lost: never 100 ticks without one (watchdog), so the
    executor keeps running; vsafw counts what it dropped, the executor receives less."""
    import re
    st = steps("fault_drop")
    assert st["run_rc"] == 0, text("fault_drop", "run.txt")
    s = states("fault_drop")
    fw = text("fault_drop", "fw.log")
    m = re.search(r"fb_sent=(\d+) fb_dropped=(\d+)", fw)
    sent, dropped = int(m.group(1)), int(m.group(2))
    frac = dropped / (sent + dropped)
    # the longest gap between joint 2's fresh frames, in command periods, against the watchdog
    _rate, _cmd, ticks, wd, _follow = config()
    _f, _d, dec = bus("fault_drop")
    t_run = first_run_time("fault_drop")
    fr = [f for f in fresh_feedback(dec, 2) if f[0] >= t_run]
    gap = max((b[1] - a[1]) % 256 for a, b in zip(fr, fr[1:]))
    print("drop: vsafw dropped %d of %d feedback frames (%.1f %% of all joints' feedback); longest gap in "
          "joint 2's fresh feedback %d command periods (watchdog %d)" % (dropped, sent + dropped, 100 * frac, gap, wd // ticks))
    ok = all(m.fault_bits == 0 for m in s) and max(m.cycle for m in s) >= 3 and 0.2 / 3 * 0.6 < frac < 0.2 / 3 * 1.4
    fault_matrix.record("drop", "%.1f %% of all feedback dropped; ran %d cycles without a fault; longest gap %d "
                        "command periods (watchdog %d)" % (100 * frac, max(m.cycle for m in s), gap, wd // ticks), ok, gap)
    assert all(m.fault_bits == 0 for m in s) and max(m.cycle for m in s) >= 3
    assert 0.2 / 3 * 0.6 < frac < 0.2 / 3 * 1.4
    assert 1 < gap < wd // ticks


def test_duplicated_node_holds(run):
    """A second controller answering as joint 2: HOLD with DUPLICATE_NODE within
    DUPLICATE_BOUND_PERIODS of the first duplicated feedback on the bus."""
    name = "fault_duplicate"
    assert steps(name)["run_rc"] == 0, text(name, "run.txt")
    held = check_hold(name, FAULT_DUPLICATE_NODE)
    assert "duplicated node" in text(name, "exec.log")
    _f, _d, dec = bus(name)
    seen, first = set(), None
    for t, fid, _n, sig in dec:
        if fid == hilcheck.ID_FB[1]:
            k = int(sig["seq_echo"])
            if k in seen and t > first_run_time(name):
                first = (t, k)
                break
            seen.add(k)
            if len(seen) > 128:          # the seq wraps: remember the recent ones only
                seen = {x for x in seen if (k - x) % 256 < 64}
    assert first, "no duplicated FB_J2 on the bus"
    k, measured, ok = bus_reaction(name, first[0], first[1], DUPLICATE_BOUND_PERIODS, "the first duplicated FB_J2")
    fault_matrix.record("duplicate", measured + " (bound %d)" % DUPLICATE_BOUND_PERIODS, ok, k)
    assert 0 < k <= DUPLICATE_BOUND_PERIODS
    assert held[-1].last_event


def test_error_frames_counted_bus_off_holds(run):
    """Error frames: an RX warning and two protocol violations are counted, the
    run goes on; bus-off holds within BUS_OFF_BOUND_PERIODS."""
    name = "fault_bus_errors"
    st = steps(name)
    assert st["run_rc"] == 0 and st["warning_rc"] == 0 and st["protocol_rc"] == 0 and st["bus_off_rc"] == 0, st
    assert st["running_rc"] == 0, "the run must go on after error frames: " + text(name, "running.txt")
    s = states(name)
    frames, _d, dec = bus(name)
    err = [(t, fid) for t, fid, _data in frames if fid & 0x20000000]
    assert [fid for _t, fid in err] == [0x20000004, 0x20000088, 0x20000088, 0x20000040], [hex(f) for _t, f in err]
    t_busoff = err[-1][0]
    before = [m for m in s if m.utime / 1e6 < t_busoff]
    n_before = before[-1].can_err_frames
    running = all(m.fault_bits == 0 for m in before) and before[-1].mode == MODE["RUN"] and n_before == 3
    log = text(name, "exec.log")
    named = "controller problem" in log and "protocol violation" in log and "bus error" in log
    fault_matrix.record("bus_errors", "3 error frames counted (`can_err_frames` %d), classes named in the log; "
                        "RUN on to cycle %d without a fault" % (n_before, before[-1].cycle), running and named, n_before)
    assert running and named, (n_before, before[-1].mode, [hex(m.fault_bits) for m in before][-3:])
    held = check_hold(name, FAULT_CAN_BUS)
    assert held[-1].can_err_frames == 4
    assert "bus-off" in log
    # the command period of the bus-off frame: the latest SYNC before it
    s_f = [int(sig["seq"]) for t, fid, _n, sig in dec if fid == hilcheck.ID_SYNC and t <= t_busoff][-1]
    k, measured, ok = bus_reaction(name, t_busoff, s_f, BUS_OFF_BOUND_PERIODS, "the bus-off error frame")
    fault_matrix.record("bus_off", measured + " (bound %d)" % BUS_OFF_BOUND_PERIODS, ok, k)
    assert 0 < k <= BUS_OFF_BOUND_PERIODS


def test_tx_queue_full_holds(run):
    """ENOBUFS from the kernel (plug qdisc full): HOLD with CAN_BUS after
    TX_FAIL_HOLD_PERIODS command periods of failed sends, by the executor's ticks."""
    import re
    name = "fault_tx_full"
    st = steps(name)
    assert st["run_rc"] == 0 and st["plug_rc"] == 0 and st["unplug_rc"] == 0, st
    held = check_hold(name, FAULT_CAN_BUS)
    log = text(name, "exec.log")
    m = re.search(r"CAN transmission failing \((\d+) frames in a row since tick (\d+): ([^)]*)\): hold at tick (\d+)", log)
    assert m, log[-2000:]
    n, t0, why, t1 = int(m.group(1)), int(m.group(2)), m.group(3), int(m.group(4))
    _rate, cmd, ticks, _wd, _follow = config()
    # Ticks the loop caught up after a stall step the core without sending: they
    # lengthen the tick count, not the count of failed sends. The overruns between
    # the states around the two ticks are added to the bound.
    s = states(name)
    ov = next(m.overruns for m in s if m.tick >= t1) - [m.overruns for m in s if m.tick <= t0][-1]
    bound = TX_FAIL_HOLD_PERIODS * ticks + 1 + ov
    print("tx full: %d sends failed (%s) from tick %d, HOLD at tick %d: %d ticks = %.1f command periods "
          "(bound %d ticks, %d of them overruns); can_tx_fail %d"
          % (n, why, t0, t1, t1 - t0, (t1 - t0) / ticks, bound, ov, held[-1].can_tx_fail))
    # checked once per tick, sends 4 frames per command period: the tick after the 40th
    at_count = TX_FAIL_HOLD_PERIODS * 4 <= n < TX_FAIL_HOLD_PERIODS * 4 + 4
    ok = "ENOBUFS" in why and at_count and 0 < t1 - t0 <= bound and held[-1].can_tx_fail >= n
    fault_matrix.record("tx_full", "%d ticks (%.1f command periods, %.0f ms at %d Hz) from the first failed send to "
                        "HOLD, the tick after the 40th failure in a row (bound %d ticks); %s"
                        % (t1 - t0, (t1 - t0) / ticks, (t1 - t0) * 1e3 / config()[0], config()[0], bound, why),
                        ok, t1 - t0)
    assert "ENOBUFS" in why
    assert at_count, "HOLD the tick after the 40th failed send in a row, not %d" % n
    assert 0 < t1 - t0 <= bound
    assert held[-1].can_tx_fail >= n


def test_feedback_out_of_range_holds(run):
    """VSA actuator 2 reports 1.5 rad off, beyond limited.bin's limits + 0.05: HOLD
    with FEEDBACK_RANGE within JOINT_FAULT_BOUND_PERIODS of the first such FB."""
    name = "fault_range"
    assert steps(name)["run_rc"] == 0, text(name, "run.txt")
    held = check_hold(name, FAULT_FEEDBACK_RANGE)
    hi = phi5_limits()[1] + 0.05        # + vsaexec's --meas-margin
    _f, _d, dec = bus(name)
    t_f, s_f = next((t, int(sig["seq_echo"])) for t, fid, _n, sig in dec
                    if fid == hilcheck.ID_FB[1] and sig["pos_vsa"] > hi)
    k, measured, ok = bus_reaction(name, t_f, s_f, JOINT_FAULT_BOUND_PERIODS, "the first FB_J2 out of range")
    fault_matrix.record("range", measured + " (bound %d)" % JOINT_FAULT_BOUND_PERIODS, ok, k)
    assert 0 < k <= JOINT_FAULT_BOUND_PERIODS
    assert "MEAS_RANGE" in held[0].last_event or "MEAS_RANGE" in text(name, "exec.log")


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
    # 0.2 s: representable, but the table's steepest channel (3.77 rad per unit phase)
    # would need 18.8 rad/s against --vmax 10
    (c, r), = request_reply("period_change", 5, lambda m: abs(m.value - 0.2) < 1e-12)
    assert r is not None and not r.accepted and "too short for the actuator speed limits" in r.reason, r and r.reason
    assert "too short for the actuator speed limits" in text("bad_table", "too_fast.txt")
    latency = (r.utime - c.utime) / 1e6
    after = [m for m in states("period_change") if m.utime > r.utime]
    kept = after and all(abs(m.period_target_s - 1.3) < 1e-9 for m in after)
    at_start = steps("bad_table")["too_fast_rc"] == 4
    frames, _d, _dec = bus("bad_table")
    nothing_sent = not [f for f in frames if f[1] in hilcheck.ID_CMD or f[1] == hilcheck.ID_SYNC]
    print("period too fast: refused over LCM in %.1f ms (%r), target kept at 1.3 s: %s; at start exit 4: %s, "
          "nothing sent: %s" % (latency * 1e3, r.reason, bool(kept), at_start, nothing_sent))
    ok = latency <= LCM_REPLY_BOUND_S and kept and at_start and nothing_sent
    fault_matrix.record("period_too_fast", "at start: exit status 4, no frame sent; running: refused in %.0f ms "
                        "(\"%s\"), period target kept" % (latency * 1e3, r.reason), ok, latency)
    assert latency <= LCM_REPLY_BOUND_S and kept and at_start and nothing_sent


# ---------------------------------------------------------------- tables

def test_bad_table_refused_and_nothing_sent(run):
    st = steps("bad_table")
    assert st["corrupt_rc"] == 3 and st["truncated_rc"] == 3, st      # 3: table refused
    assert st["too_fast_rc"] == 4, st                                   # 4: start refused
    assert "crc" in text("bad_table", "corrupt.txt").lower()
    assert "truncated" in text("bad_table", "truncated.txt").lower()
    assert "period" in text("bad_table", "too_fast.txt").lower()
    for k in ("corrupt", "truncated", "too_fast"):
        assert "nothing runs" in text("bad_table", k + ".txt")
    frames, _d, _dec = bus("bad_table")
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
    replies = [m for _t, m in lcm("hot_swap")[".control_reply"]]
    swaps = [r for r in replies if r.command == 7]
    assert [r.accepted for r in swaps] == [True, False, False]
    print("hot swap: accepted at the boundary (CRC 0x%08x -> 0x%08x); refused: %r"
          % (before["table_crc"], after_ok["table_crc"], [r.reason for r in swaps[1:]]))
    assert "continuous" in swaps[1].reason and "crc" in swaps[2].reason.lower()
    # fault matrix: the discontinuous table (offset.bin), refused, the running table kept
    (c, r), = request_reply("hot_swap", 7, lambda m: m.arg.endswith("offset.bin"))
    latency = (r.utime - c.utime) / 1e6
    kept = all(m.table_crc == last.table_crc for m in s if m.utime > r.utime)
    print("hot swap: the discontinuous table refused in %.1f ms, table kept: %s" % (latency * 1e3, kept))
    fault_matrix.record("swap_discontinuous", "refused in %.0f ms (\"%s\"), `table_crc` unchanged, RUN on"
                        % (latency * 1e3, r.reason), not r.accepted and kept and latency <= LCM_REPLY_BOUND_S, latency)
    assert not r.accepted and kept and latency <= LCM_REPLY_BOUND_S


# ---------------------------------------------------------------- control

def test_lcm_hold_resume_and_rejections(run):
    """HOLD over LCM freezes the set-point (HOLD_REQUEST reported); RESUME ramps back
    onto the path and runs on; a stale run id and another executor's name are
    rejected with the reason and counted."""
    st = steps("control")
    assert st["run_rc"] == 0 and st["hold_rc"] == 0 and st["held_rc"] == 0, st
    assert st["resume_rc"] == 0 and st["resumed_rc"] == 0, st
    assert st["stale_run_id_rc"] == 1, text("control", "stale_run_id.txt")
    assert st["wrong_target_rc"] == 1, text("control", "wrong_target.txt")
    s = states("control")
    held = [m for m in s if m.mode == MODE["HOLD"]]
    assert held and all(m.fault_bits & 512 for m in held)       # FAULT_HOLD_REQUEST
    assert all(max(abs(v) for v in m.cmd_vel) == 0 for m in held)
    after = s[s.index(held[-1]) + 1:]
    assert any(m.mode == MODE["RAMP_IN"] for m in after)
    last_run = [m for m in after if m.mode == MODE["RUN"]][-1]      # (then SIGTERM: a controlled stop)
    assert last_run.fault_bits == 0 and last_run.cycle >= 3
    assert last_run.ctrl_rejected >= 2 and last_run.ctrl_accepted >= 2
    print("control: hold/resume accepted, %d rejected: %s; %s"
          % (last_run.ctrl_rejected, text("control", "stale_run_id.txt").strip(),
             text("control", "wrong_target.txt").strip()))
    # fault matrix: from the accepted HOLD's utime (sender's clock) to HOLD on the bus
    _rate, cmd, _ticks, _wd, _follow = config()
    sent = [(c, r) for c, r in request_reply("control", 3) if r is not None and r.accepted]
    assert len(sent) == 1, [(c.target, c.run_id) for c, _r in request_reply("control", 3)]
    c, r = sent[0]
    t_send = c.utime / 1e6
    _f, _d, dec = bus("control")
    h = hold_onset(hilcheck.command_periods(dec), t_send)
    latency = h[0] - t_send
    print("control: HOLD on the bus %.1f ms after the request (reply after %.1f ms; bound %.0f ms)"
          % (latency * 1e3, (r.utime - c.utime) / 1e3, LCM_HOLD_BOUND_S * 1e3))
    fault_matrix.record("lcm_hold", "HOLD on the bus %.0f ms (%.1f command periods) after the request; "
                        "stale run id and wrong target rejected" % (latency * 1e3, latency * cmd),
                        0 < latency <= LCM_HOLD_BOUND_S, latency)
    assert 0 < latency <= LCM_HOLD_BOUND_S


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
