"""vsaexec against vsafw on the user-space loopback bus (no LCM): bounded runs,
the bus recorded with vsacan and decoded with cantools against the DBC and
compared with the path the table was made from; start-up, refusals, faults,
foreign and error frames. Spec: SYSTEM.md "Executor", "CAN"; issue 6.
(The same scenarios on real SocketCAN/vcan run in tests/hil.)"""
import math
import re
import subprocess
import tempfile
import time

import numpy as np
import pytest

import hilcheck
import paths
from conftest import BUILD, CAN_ERR_FLAG, VSACAN, VSAEXEC, VSAFW, LoopNode, command_periods, new_bus, parse_summary

TRACK_BOUND = 0.05   # rad: 5 ms lag at <= 7.5 rad/s plus one feedback period of age


def wrap(x):
    return (x + np.pi) % (2 * np.pi) - np.pi


class Run:
    # This machine is a shared VM whose processes stall now and then for tens of ms
    # even under SCHED_FIFO (steal time, measured up to 120 ms in the bench). Runs
    # that test something else than the watchdogs widen them (margins=True): the
    # executor's feedback watchdog to 400 ms, the simulator's SYNC timeout to 400 ms,
    # and its following-error limit to 1 rad (after a stall the loop catches up the
    # missed ticks, and a fast channel such as the crank's jumps by speed x stall).
    # Tests about the following error pass their own --follow-limit (the last wins).
    def __init__(self, table, exec_args=(), fw_args=(), dump=True, inject=None, timeout=60, bus=None, env=None,
                 margins=True):
        bus = bus or new_bus()
        if margins:
            exec_args = ["--watchdog-ms", "400", *exec_args]
            fw_args = ["--cmd-rate", "25", "--follow-limit", "1.0", *fw_args]
        self.dump_p = None
        procs = []
        try:
            if dump:  # to a file, so the dump never waits for the reader (the bus would drop frames)
                self.dump_f = tempfile.TemporaryFile(mode="w+")
                self.dump_p = subprocess.Popen([str(VSACAN), "dump", "loop:" + bus], stdout=self.dump_f, text=True)
                procs.append(self.dump_p)
            fw = subprocess.Popen([str(VSAFW), "--can", "loop:" + bus, *fw_args],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            procs.append(fw)
            time.sleep(0.3)
            ex = subprocess.Popen([str(VSAEXEC), "--table", str(table), "--can", "loop:" + bus, "--lcm", "none",
                                   *exec_args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
            procs.append(ex)
            if inject:
                node = LoopNode(bus)
                try:
                    inject(node)
                finally:
                    node.close()
            self.out, self.err = ex.communicate(timeout=timeout)
            self.rc = ex.returncode
            fw.terminate()
            fo, _ = fw.communicate(timeout=10)
            self.fw = parse_summary(fo, "vsafw")
            self.frames = []
            if self.dump_p:
                time.sleep(0.1)
                self.dump_p.terminate()
                self.dump_p.wait(timeout=10)
                self.dump_f.seek(0)
                self.frames = hilcheck.parse_candump(self.dump_f.read(), "vsacan dump")[0]
        finally:
            for p in procs:   # never leave a process behind, also when a step above failed
                if p.poll() is None:
                    p.kill()
                    p.wait()
        self.summary = parse_summary(self.out, "vsaexec") if "summary" in self.out else None

    def command_periods(self, db):
        """[(seq, pos[6], vel[6], req)] for each SYNC preceded by its 3 CMD frames."""
        return command_periods(db, self.frames)


class PathGrid:
    def __init__(self, variant, n=20000):
        self.u = np.arange(n) / n
        self.phi = np.array([paths.phi_at(u, variant) for u in self.u])

    def nearest(self, pos):
        d = np.abs(wrap(self.phi - pos[None, :])).max(axis=1)
        i = int(np.argmin(d))
        # refine between grid neighbours with the table tolerance in mind
        return self.u[i], d[i]


@pytest.fixture(scope="module")
def nominal_run(tables):
    return Run(tables["nominal"], ["--period", "0.5", "--cycles", "3"])


def test_nominal_run_completes_cycles_and_stops_at_the_boundary(nominal_run):
    r = nominal_run
    assert r.rc == 0, r.err
    s = r.summary
    print("nominal summary:", r.out.strip())
    assert s["end"] == "cycles_done" and s["mode"] == "STOPPED" and s["faults"] == "0x0"
    assert abs(float(s["cycles_equiv"]) - 3.0) < 0.01
    assert float(s["max_track_err"]) < TRACK_BOUND
    assert int(s["can_tx_fail"]) == 0 and int(s["rx_bad"]) == 0
    assert r.fw["states"] == "DISABLED,DISABLED,DISABLED", "the executor disables the joints on exit"


def test_nominal_bus_decodes_with_the_dbc_and_lies_on_the_path(nominal_run, dbc):
    r = nominal_run
    per = r.command_periods(dbc)
    # commands start once every joint has reported; from then on 3 CMD before every SYNC
    first_cmd = next(i for i, f in enumerate(r.frames) if 0x101 <= f[1] <= 0x103)
    n_sync = sum(1 for f in r.frames[first_cmd:] if f[1] == 0x080)
    assert len(per) >= 0.99 * n_sync - 2, "3 CMD frames before every SYNC"
    seqs = [p[0] for p in per]
    gaps = sum(1 for a, b in zip(seqs, seqs[1:]) if (b - a) % 256 != 1)
    # the SYNC counter increments by one per command period; a gap is a frame the
    # (non-real-time) dump process lost when its 10-frame queue overflowed
    assert gaps <= 0.01 * len(seqs), gaps
    grid = PathGrid("nominal")
    fits = [(seq, *grid.nearest(pos)) for seq, pos, _v, req in per if req == (1, 1, 1)]
    on = [(seq, u) for seq, u, d in fits if d < 2e-4]
    print("command periods %d, enabled %d, on the path (2e-4 rad) %d" % (len(per), len(fits), len(on)))
    assert len(on) > 0.6 * len(fits)
    # in steady RUN the phase advances by 2 ticks / (1000 Hz * 0.5 s) per SYNC
    du = [((u1 - u0) % 1.0) for (s0, u0), (s1, u1) in zip(on, on[1:]) if (s1 - s0) % 256 == 1]
    expected = 2 / (1000 * 0.5)
    steady = [x for x in du if abs(x - expected) < 1e-5]
    print("phase steps at the set period: %d of %d (the rest: start/stop slews)" % (len(steady), len(du)))
    assert len(du) > 500 and len(steady) > 100
    fast = sum(1 for x in du if x > expected + 1e-5)
    # faster steps only where the loop caught up missed ticks (overrun policy)
    assert fast <= int(r.summary["overruns"]), (fast, r.summary["overruns"])
    # (bus load over the recording, for the report)
    t0 = next(t for t, fid, _d in r.frames if fid == 0x080)
    t1 = [t for t, fid, _d in r.frames if fid == 0x080][-1]
    bits = sum(55 + 10 * len(d) for t, _fid, d in r.frames if t0 <= t <= t1)
    load = bits / (t1 - t0) / 1e6
    print("measured bus load on the loopback bus: %.3f (computed worst case %s)" % (load, r.summary["bus_load"]))
    assert load < 0.60


def test_crank_channel_turns_continuously(tables, dbc):
    r = Run(tables["crank"], ["--period", "1.0", "--cycles", "2", "--duration", "30"])
    assert r.rc == 0, r.err + r.out
    assert r.summary["faults"] == "0x0"
    # the joint turned twice: the firmware's multi-turn position of phi1
    pos1 = float(r.fw["pos"].split(",")[0])
    assert pos1 == pytest.approx(paths.phi_at(0.0, "crank")[0] + 2 * 2 * math.pi, abs=0.05)
    per = r.command_periods(dbc)
    steps = [np.abs(wrap(b[1] - a[1])).max() for a, b in zip(per, per[1:]) if (b[0] - a[0]) % 256 == 1]
    big = sum(1 for x in steps if x > 10.0 * 0.002 * 1.001)
    # no jump across the wrap at +-pi or the cycle boundary; a longer step only where
    # the loop caught up missed ticks (overrun policy: more ticks in one command period)
    assert big <= int(r.summary["overruns"]), (big, r.summary["overruns"], max(steps))


def test_start_from_an_arbitrary_position_is_speed_limited(tables, dbc):
    init = "-1.2,1.3,-0.9,0.1,1.4,0.2"
    r = Run(tables["nominal"], ["--period", "1.0", "--cycles", "1", "--vmax", "4"], ["--init", init])
    assert r.rc == 0, r.err + r.out
    per = r.command_periods(dbc)
    first = per[0][1]   # commands mirror the measurement before the ramp ...
    assert np.allclose(first, [float(x) for x in init.split(",")], atol=1e-3)
    first_enabled = next(p for p in per if p[3] == (1, 1, 1))[1]   # ... and the ramp starts there
    assert np.allclose(first_enabled, [float(x) for x in init.split(",")], atol=0.01)
    steps = [np.abs(wrap(b[1] - a[1])).max() for a, b in zip(per, per[1:]) if (b[0] - a[0]) % 256 == 1]
    big = sum(1 for x in steps if x > 4.0 * 0.002 * 1.001)
    print("max command step %.4g rad per 2 ms (vmax 4 rad/s -> %.4g); longer steps %d, overruns %s"
          % (max(steps), 4 * 0.002, big, r.summary["overruns"]))
    assert big <= int(r.summary["overruns"])


@pytest.mark.parametrize("which", ["corrupt", "truncated", "too_fast"])
def test_refused_tables_and_periods_send_nothing(tables, which):
    table = tables["nominal"] if which == "too_fast" else tables[which]
    args = ["--period", "0.05"] if which == "too_fast" else []
    r = Run(table, args)
    assert r.rc == (4 if which == "too_fast" else 3), r.err
    assert r.summary is None
    msg = r.err.lower()
    assert "nothing runs" in msg
    if which == "corrupt":
        assert "crc" in msg or "checksum" in msg
    if which == "too_fast":
        assert "shortest period" in msg
    assert not [f for f in r.frames if f[1] == 0x080 or 0x101 <= f[1] <= 0x103]
    assert [f for f in r.frames if 0x701 <= f[1] <= 0x703], "the firmware was on the bus"


FAULTS = {  # name: (vsafw options, exec_state_t fault bit expected)
    "silent": (["--silence-after", "1.0@2"], 1),
    "stuck": (["--stuck", "1:1.0", "--follow-limit", "0.3"], 2),
    "flag": (["--fault-flag", "3:1.0"], 2),
    "delayed": (["--delay", "80@1", "--faults-after", "1.0"], 1 | 32),   # FEEDBACK_TIMEOUT | STALE
}


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_injected_fault_ends_in_hold(tables, dbc, fault):
    fw_args, bit = FAULTS[fault]
    # the watchdog cases run with the default 50 ms watchdog (their bound is about it)
    r = Run(tables["nominal"], ["--period", "0.5", "--duration", "2.5"], fw_args,
            margins=fault in ("stuck", "flag"))
    assert r.rc == 5, r.out + r.err
    s = r.summary
    assert s["mode"] == "HOLD" and int(s["faults"], 16) & bit == bit, s
    per = r.command_periods(dbc)
    # once held the command is frozen with zero speed until the end
    last = per[-1]
    assert np.all(last[2] == 0)
    frozen = 0
    for p in reversed(per):
        if np.abs(p[1] - last[1]).max() > 1e-9:
            break
        frozen += 1
    assert frozen >= 10
    if fault in ("stuck", "flag"):
        # bound: a joint reporting FAULT leads to HOLD on the next tick; counted on the
        # bus from the first FB with state FAULT to the first frozen command period
        cur_seq, fault_seq = None, None
        for _t, fid, data in r.frames:
            if fid == 0x080:
                cur_seq = data[0]
            elif 0x181 <= fid <= 0x183 and fault_seq is None and (data[6] >> 4) == 3:
                fault_seq = cur_seq
        hold_seq = per[len(per) - frozen][0]
        periods = (hold_seq - fault_seq) % 256
        print("%s: HOLD %d command periods after the first FAULT feedback (bound 2)" % (fault, periods))
        assert periods <= 2
    if fault == "silent":
        # bound: a silent joint leads to HOLD within watchdog (50 ticks) + 1 tick,
        # i.e. 26 command periods; counted on the bus from joint 2's last feedback
        seq_of = []
        cur_seq = None
        last_fb_seq = None
        for _t, fid, data in r.frames:
            if fid == 0x080:
                cur_seq = data[0]
            elif fid == 0x182:
                last_fb_seq = cur_seq
        hold_index = len(per) - frozen
        hold_seq = per[hold_index][0]
        periods = (hold_seq - last_fb_seq) % 256
        print("silent joint: HOLD %d command periods after its last feedback (bound 27)" % periods)
        assert periods <= 27


def test_foreign_and_error_frames_are_counted_not_fatal(tables):
    def inject(node):
        time.sleep(1.0)
        for _ in range(5):
            node.send(0x555, b"\x01")                 # not ours: dropped by the filter
        node.send(0x180, b"\x01")                     # passes the filter, not ours
        node.send(0x700, b"")
        node.send(CAN_ERR_FLAG | 0x04, bytes(8))      # controller problem: counted
        node.send(0x181, b"\x00\x00")                  # our FB ID with a wrong DLC
    r = Run(tables["nominal"], ["--period", "0.5", "--cycles", "2"], inject=inject)
    assert r.rc == 0, r.err
    s = r.summary
    assert int(s["rx_foreign"]) >= 2 and int(s["rx_filtered"]) >= 5, s
    assert int(s["err_frames"]) >= 1 and int(s["rx_bad"]) >= 1, s
    assert s["faults"] == "0x0"


def test_bus_off_error_frame_holds(tables):
    def inject(node):
        time.sleep(1.5)
        node.send(CAN_ERR_FLAG | 0x40, bytes(8))       # CAN_ERR_BUSOFF
    r = Run(tables["nominal"], ["--period", "0.5", "--duration", "2.5"], inject=inject)
    assert r.rc == 5 and int(r.summary["faults"], 16) & 16, r.out


def test_a_second_executor_on_the_bus_is_detected(tables):
    """One stray SYNC/CMD pair: counted and reported, the run completes (CAN can
    deliver a frame twice)."""
    def inject(node):
        time.sleep(1.0)
        node.send(0x080, b"\x00\x00")
        node.send(0x101, bytes(8))
    r = Run(tables["nominal"], ["--period", "0.5", "--cycles", "1"], inject=inject)
    assert r.rc == 0, r.err
    assert int(r.summary["rx_foreign"]) >= 2
    assert "another node sends SYNC/CMD" in r.err


def test_a_second_executor_commanding_the_bus_holds(tables):
    """Another executor's SYNC every 2 ms for 0.2 s (in 3 of 16 command periods at
    least): HOLD with DUPLICATE_NODE (4096), exit status 5."""
    def inject(node):
        time.sleep(1.0)
        for k in range(100):
            node.send(0x080, bytes([k & 0xFF, 0x3F]))
            time.sleep(0.002)
    r = Run(tables["nominal"], ["--period", "0.5", "--duration", "2.5"], inject=inject)
    assert r.rc == 5, r.err
    assert int(r.summary["faults"], 16) & 4096, r.summary
    assert "duplicated node: SYNC/CMD frames of another executor" in r.err


def test_cli(tables):
    h = subprocess.run([str(VSAEXEC), "--help"], capture_output=True, text=True)
    assert h.returncode == 0 and "examples:" in h.stdout and "loop:NAME" in h.stdout
    b = subprocess.run([str(VSAEXEC), "--bus-load"], capture_output=True, text=True)
    assert b.returncode == 0 and "444750 bit/s = 44.4" in b.stdout
    for args in (["--table"], ["--can", "x"], ["--table", "t", "--can", "x", "--rate", "0"],
                 ["--table", str(tables["nominal"]), "--can", "loop:x", "--cmd-rate", "300"],
                 ["--table", str(tables["nominal"]), "--can", "loop:x", "--vmax", "1,2"]):
        r = subprocess.run([str(VSAEXEC), *args], capture_output=True, text=True, timeout=10)
        assert r.returncode == 2, (args, r.stderr)
    w = subprocess.run([str(VSAEXEC), "--table", str(tables["nominal"]), "--can", "loop:" + new_bus(),
                        "--lcm", "none", "--cmd-rate", "1000", "--duration", "0.2"], capture_output=True, text=True)
    assert "WARNING" in w.stderr and "bus load" in w.stderr


def test_socketcan_failure_is_reported(tables):
    r = subprocess.run([str(VSAEXEC), "--table", str(tables["nominal"]), "--can", "vsanx0",
                        "--lcm", "none", "--duration", "1"], capture_output=True, text=True, timeout=10)
    assert r.returncode == 1
    assert "socket(PF_CAN" in r.stderr or "SIOCGIFINDEX" in r.stderr, r.stderr


def test_a_duplicated_joint_controller_is_detected(tables):
    """Two simulators answer every SYNC with the same IDs: counted and reported."""
    bus = new_bus()
    extra = subprocess.Popen([str(VSAFW), "--can", "loop:" + bus, "--duration", "30"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        r = Run(tables["nominal"], ["--period", "0.5", "--duration", "1.5"], dump=False, bus=bus)
    finally:
        extra.kill()
        extra.wait()
    assert int(r.summary["rx_duplicate"]) > 10, r.summary
    assert "duplicated node: a joint answered twice per SYNC" in r.err
    assert r.rc == 5 and int(r.summary["faults"], 16) & 4096, r.summary


def test_no_allocation_in_the_loop(tables):
    """An LD_PRELOAD counter of malloc/calloc/realloc on the loop thread while the
    loop runs (tests/runtime/alloc_count.c) sees none during a run with start-up,
    ramp, cycles, stop, foreign and error frames; the same counter sees the
    start-up's allocations when told to count everything (so it does count)."""
    so = str(BUILD / "obj" / "runtime_tests" / "alloc_count.so")

    def inject(node):
        time.sleep(1.0)
        node.send(0x180, b"\x01")
        node.send(CAN_ERR_FLAG | 0x04, bytes(8))
    import os as _os
    env = dict(_os.environ, LD_PRELOAD=so)
    r = Run(tables["nominal"], ["--period", "0.5", "--cycles", "2"], dump=False, inject=inject, env=env)
    assert r.rc == 0
    m = re.search(r"alloc-check: flag found, (\d+) allocations in the loop", r.err)
    assert m, r.err[-500:]
    assert int(m.group(1)) == 0
    env["ALLOC_COUNT_ALL"] = "1"
    r2 = Run(tables["nominal"], ["--period", "0.5", "--cycles", "1"], dump=False, env=env)
    m2 = re.search(r"alloc-check: flag found, (\d+) allocations", r2.err)
    assert m2 and int(m2.group(1)) > 0
