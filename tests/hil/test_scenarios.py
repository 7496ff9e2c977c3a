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
MODE = {n: i for i, n in enumerate(["INIT", "WAIT_FEEDBACK", "READY", "RAMP_IN", "RUN",
                                    "STOPPING", "STOPPED", "HOLD", "FAULT"])}
FAULT_FEEDBACK_TIMEOUT, FAULT_JOINT_FAULT = 1, 2     # lcmtypes/exec_state_t.lcm
LCM_TYPES = {".state": "exec_state_t", ".control_reply": "control_reply_t",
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
        assert r.returncode != 0, "the table reader accepted %s" % f
    with open(os.path.join(INP, "nominal.dump.csv"), "w") as f:
        f.write(_run([VSATABLE, "dump", "--csv", "--samples", "4000", os.path.join(INP, "nominal.bin")]))
    return [os.path.join(INP, f) for f in ("nominal.bin", "bump.bin", "offset.bin", "corrupt.bin",
                                           "truncated.bin")]


@pytest.fixture(scope="module")
def run():
    for b in (VSAEXEC, VSAFW, VSATABLE, HILCTL):
        assert os.path.isfile(b), "%s missing: make %s" % (b, os.path.relpath(b, REPO))
    inputs = make_inputs()
    if os.environ.get("HIL_REUSE") == "1":   # developers: check the artifacts of the last run again
        return json.load(open(os.path.join(OUT, "hil-summary.json")))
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


def clean_run_states(s):
    """RUN states after the first cycle whose overrun count did not change since
    the previous state (no loop stall in between)."""
    out = []
    for a, b in zip(s, s[1:]):
        if b.mode == MODE["RUN"] and b.cycle >= 1 and b.overruns == a.overruns:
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


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_fault_ends_in_safe_hold(run, fault):
    name = "fault_" + fault
    bit, joint = FAULTS[fault]
    st = steps(name)
    if fault != "delayed":
        assert st["run_rc"] == 0, "did not reach RUN before the fault: " + text(name, "run.txt")
    assert st["hold_rc"] == 0, "no HOLD with a fault reported on LCM: " + text(name, "hold.txt")
    assert st["exec_exit"] == 5, "vsaexec's exit status after a hold: 5"
    s = states(name)
    held = [m for m in s if m.mode == MODE["HOLD"]]
    assert held and all(m.fault_bits & bit for m in held), [hex(m.fault_bits) for m in held]
    i = s.index(held[0])
    after = [m for m in s[i:] if m.mode == MODE["HOLD"]]
    assert all(m.mode in (MODE["HOLD"], MODE["READY"]) for m in s[i:])   # READY: after SIGTERM
    # held: the set-point frozen, speed 0
    assert max(max(abs(a - b) for a, b in zip(m.cmd_pos, after[0].cmd_pos)) for m in after) < 1e-9
    assert all(max(abs(v) for v in m.cmd_vel) == 0 for m in after)
    # reaction on the bus, in command periods (SYNC seq), and in VM time
    _rate, _cmd, ticks, wd, _follow = config()
    _f, _d, dec = bus(name)
    per = hilcheck.command_periods(dec)
    fb = [(t, sig) for t, fid, _n, sig in dec if fid == hilcheck.ID_FB[joint - 1]]
    if fault == "silent":
        t_f, s_f = fb[-1][0], int(fb[-1][1]["seq_echo"])      # its last feedback
        bound = -(-(wd + 1 + ticks) // ticks) + 1
    elif fault == "delayed":
        t_f, s_f = None, None
    else:
        t_f, s_f = next((t, int(sig["seq_echo"])) for t, sig in fb if sig["state"] == 3)   # FAULT reported
        bound = JOINT_FAULT_BOUND_PERIODS
    print("%s: fault_bits 0x%x, last_event %r" % (fault, held[0].fault_bits, held[0].last_event))
    if t_f is not None:
        h = hold_onset(per, t_f)
        k = (h[1] - s_f) % 256
        print("%s: HOLD on the bus %d command periods (%d ticks; %.1f ms VM time) after %s (bound %d periods)"
              % (fault, k, k * ticks, (h[0] - t_f) * 1e3,
                 "the joint's last feedback" if fault == "silent" else "the joint reported FAULT", bound))
        assert 0 < k <= bound
    else:
        stale = held[-1].can_rx_stale
        print("%s: %d stale feedback frames counted" % (fault, stale))
        assert stale > 100


def test_dropped_feedback_keeps_running_and_is_counted(run):
    """20 % of joint 2's feedback lost: never 50 ticks without one (watchdog), so the
    executor keeps running; vsafw counts what it dropped, the executor receives less."""
    import re
    st = steps("fault_drop")
    assert st["run_rc"] == 0, text("fault_drop", "run.txt")
    s = states("fault_drop")
    assert all(m.fault_bits == 0 for m in s) and max(m.cycle for m in s) >= 3
    fw = text("fault_drop", "fw.log")
    m = re.search(r"fb_sent=(\d+) fb_dropped=(\d+)", fw)
    sent, dropped = int(m.group(1)), int(m.group(2))
    frac = dropped / (sent + dropped)
    print("drop: vsafw dropped %d of %d feedback frames (%.1f %% of all joints' feedback)"
          % (dropped, sent + dropped, 100 * frac))
    assert 0.2 / 3 * 0.6 < frac < 0.2 / 3 * 1.4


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
