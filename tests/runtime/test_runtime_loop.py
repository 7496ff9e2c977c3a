"""vsaexec, the CANopen master, against vsafw's CiA 402 drives on the user-space
loopback bus (no LCM): bounded runs, the bus recorded with vsacan and decoded
with cantools against the DBC and compared with the path the table was made
from; the drives' start (configuration refused, a drive that never boots);
refusals, faults (silent, stuck, EMCY, delayed, NMT and heartbeat loss),
foreign and error frames, another master, a duplicated node. Spec: SYSTEM.md
"Executor", "CAN"; executor/protocol/PROTOCOL.md. (The same scenarios on real
SocketCAN/vcan run in tests/hil.)"""
import math
import os
import re
import subprocess
import tempfile
import time

import numpy as np
import pytest

import hilcheck
import paths
from margins import BESIDE_WATCHDOG, STALL_MARGINS
from conftest import BUILD, CAN_ERR_FLAG, VSAEXEC, VSAFW, LoopNode, command_periods, dump_command, new_bus, parse_summary

# rad: |measured - commanded| compares the newest command with a position sampled
# at the SYNC before it, two command periods older (4 ms at <= 7.5 rad/s: 0.03),
# plus what the drive's 5 ms lag leaves with its own feed-forward
TRACK_BOUND = 0.05


class Run:
    # Runs that test something else than the watchdogs widen them (margins=True,
    # margins.STALL_MARGINS); tests about one of them pass their own value.
    def __init__(self, table, exec_args=(), fw_args=(), dump=True, inject=None, timeout=60, bus=None, env=None,
                 margins=True):
        bus = bus or new_bus()
        if margins:
            exec_args = [*STALL_MARGINS, *exec_args]
        self.dump_p = None
        procs = []
        try:
            if dump:  # to a file, so the dump never waits for the reader (the bus would drop frames)
                # (in memory where there is a tmpfs: a write to a disk file can stall the recorder)
                self.dump_f = tempfile.TemporaryFile(mode="w+", dir="/dev/shm" if os.path.isdir("/dev/shm") else None)
                self.dump_p = subprocess.Popen(dump_command(bus), stdout=self.dump_f, text=True)
                procs.append(self.dump_p)
                time.sleep(0.1)   # bound before the drives' boot-up messages go out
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
        """[(n, pos[6], enabled, complete)] per SYNC n: the targets in force at it (conftest.py)."""
        return command_periods(db, self.frames)


class PathGrid:
    def __init__(self, variant, n=20000):
        self.u = np.arange(n) / n
        self.phi = np.array([paths.phi_at(u, variant) for u in self.u])

    def nearest(self, pos):
        d = np.abs((self.phi - pos[None, :] + np.pi) % (2 * np.pi) - np.pi).max(axis=1)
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
    # (rx_stale counts a simulator's late answers: one that stalls past the next SYNC sends
    # two TPDO1 in one interval after an empty one, co_master.h)
    assert int(s["rx_other_master"]) == 0 and int(s["rx_duplicate"]) < 3
    assert r.fw["states"] == "SWITCH_ON_DISABLED,SWITCH_ON_DISABLED,SWITCH_ON_DISABLED", \
        "the executor disables the drives on exit"
    assert r.fw["nmt"] == "PRE-OPERATIONAL,PRE-OPERATIONAL,PRE-OPERATIONAL"
    assert r.fw["errors"] == "0x0000,0x0000,0x0000"
    assert s["nodes"].count(":OPERATIONAL:0x0000:0x0") == 3, s["nodes"]
    assert "3 drives configured (68 objects each, written and read back) and OPERATIONAL" in r.err


def test_nominal_bus_decodes_with_the_dbc_and_lies_on_the_path(nominal_run, dbc):
    r = nominal_run
    per = r.command_periods(dbc)
    # targets start once a drive has reported its position; from then on the three
    # RPDO1 between every two SYNCs
    # every drive had a new target at every SYNC but the first two (its first position
    # arrives after the first SYNC), and those it lost while it stalled (a loop-bus
    # node's queue holds 10 frames): the drives' count of SYNCs without a new target
    assert int(r.fw["stale_syncs"]) <= 3 * 3 + 0.01 * 3 * int(r.fw["syncs"]), r.fw
    first = next(i for i, f in enumerate(r.frames) if f[1] == 0x201)
    n_sync = sum(1 for f in r.frames[first:] if f[1] == 0x080)
    assert sum(1 for p in per if p[3]) >= 0.99 * n_sync - 2, "three RPDO1 between two SYNCs on the recording"
    # every SYNC vsaexec sent reached the drives (counted by them in OPERATIONAL; the
    # dump is not real-time and loses frames when its 10-frame queue overflows)
    assert 0.99 * int(r.summary["syncs"]) <= int(r.fw["syncs"]) <= int(r.summary["syncs"])
    assert all(len(d) == 0 for _t, fid, d in r.frames if fid == 0x080), "SYNC without counter (DLC 0)"
    grid = PathGrid("nominal")
    fits = [(n, *grid.nearest(pos)) for n, pos, enabled, _c in per if enabled]
    on = [(n, u) for n, u, d in fits if d < 2e-4]
    print("command periods %d, enabled %d, on the path (2e-4 rad) %d" % (len(per), len(fits), len(on)))
    assert len(on) > 0.6 * len(fits)
    # in steady RUN the phase advances by 2 ticks / (1000 Hz * 0.5 s) per SYNC
    du = [((u1 - u0) % 1.0) for (s0, u0), (s1, u1) in zip(on, on[1:]) if s1 - s0 == 1]
    expected = 2 / (1000 * 0.5)
    steady = [x for x in du if abs(x - expected) < 1e-5]
    print("phase steps at the set period: %d of %d (the rest: start/stop slews)" % (len(steady), len(du)))
    assert len(du) > 500 and len(steady) > 100
    fast = sum(1 for x in du if x > expected + 1e-5)
    # faster steps only where the loop caught up missed ticks (overrun policy)
    assert fast <= int(r.summary["overruns"]), (fast, r.summary["overruns"])
    # (bus load over the recording, for the report)
    t0 = next(t for t, fid, _d in r.frames if fid == 0x201)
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
    # the targets are absolute and multi-turn on the bus: phi1 ends two turns past the table's start
    assert per[-1][1][0] == pytest.approx(paths.phi_at(0.0, "crank")[0] + 2 * 2 * math.pi, abs=1e-4)
    steps = [np.abs(b[1] - a[1]).max() for a, b in zip(per, per[1:]) if b[0] - a[0] == 1 and a[3] and b[3]]
    big = sum(1 for x in steps if x > 10.0 * 0.002 * 1.001)
    # no jump at the cycle boundary; a longer step only where the loop caught up
    # missed ticks (overrun policy: more ticks in one command period)
    assert big <= int(r.summary["overruns"]), (big, r.summary["overruns"], max(steps))


def test_start_from_an_arbitrary_position_is_speed_limited(tables, dbc):
    init = "-1.2,1.3,-0.9,0.1,1.4,0.2"
    r = Run(tables["nominal"], ["--period", "1.0", "--cycles", "1", "--vmax", "4"], ["--init", init])
    assert r.rc == 0, r.err + r.out
    per = r.command_periods(dbc)
    x0 = [float(x) for x in init.split(",")]
    # the targets are the drives' own positions until the ramp starts, and it starts there
    moving = next(i for i, p in enumerate(per) if np.abs(p[1] - per[0][1]).max() > 3e-6)   # half a count
    assert moving > 0
    assert np.allclose(per[moving - 1][1], x0, atol=1e-3)
    assert np.abs(per[moving][1] - per[moving - 1][1]).max() < 4.0 * 0.002
    steps = [np.abs(b[1] - a[1]).max() for a, b in zip(per, per[1:]) if b[0] - a[0] == 1 and a[3] and b[3]]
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
    assert not [f for f in r.frames if f[1] in (0x000, 0x080) or 0x201 <= f[1] <= 0x203 or 0x601 <= f[1] <= 0x603]
    assert [f for f in r.frames if 0x701 <= f[1] <= 0x703], "the drives were on the bus"


FAULTS = {  # name: (vsafw options, vsaexec options, exec_state_t fault bits expected, joint that faults)
    "silent": (["--silence-after", "1.0@2"], [], 1, 2),                                  # FEEDBACK_TIMEOUT
    "stuck": (["--stuck", "1:1.0"], ["--drive-follow-window", "0.3"], 2 | 32768, 1),           # JOINT_FAULT | EMCY
    "flag": (["--fault-flag", "3:1.0"], [], 2 | 32768, 3),
    "delayed": (["--delay", "80@1", "--faults-after", "1.0"], [], 1, 1),
    "nmt_loss": (["--nmt-loss", "2:1.0"], [], 2 | 8192, 2),                               # | NMT_STATE
    "hb_loss": (["--hb-loss", "3:1.0"], [], 2 | 16384, 3),                                # | HEARTBEAT
}


def first_sync_after(frames, pred):
    """The number (counted from the first SYNC of the log) of the last SYNC before
    the first frame that satisfies pred(id, data), or None."""
    n = -1
    for _t, fid, data in frames:
        if fid == 0x080:
            n += 1
        elif pred(fid, data):
            return n
    return None


def quick_stop_periods(period_s, amax=50.0, cmd_hz=500):
    """Command periods a quick stop from the path's peak speed at period_s lasts at
    most (executor/core/vsa_exec.h "Stops": 1.5 v / amax), plus one for rounding."""
    v = max(abs(paths.phi_at((k + 1) / 2000, "nominal")[c] - paths.phi_at(k / 2000, "nominal")[c]) * 2000
            for k in range(2000) for c in range(6)) / period_s
    return math.ceil(1.5 * v / amax * cmd_hz) + 1


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_injected_fault_ends_in_hold(tables, dbc, fault):
    fw_args, exec_args, bit, joint = FAULTS[fault]
    # the watchdog cases set the watchdog their bound is about, and widen the rest
    watchdog = 25
    if fault in ("silent", "delayed"):
        exec_args = ["--watchdog-periods", str(watchdog), *BESIDE_WATCHDOG, *exec_args]
    r = Run(tables["nominal"], ["--period", "0.5", "--duration", "2.5", *exec_args], fw_args,
            margins=fault not in ("silent", "delayed"))
    assert r.rc == 5, r.out + r.err
    s = r.summary
    assert s["mode"] == "HOLD" and int(s["faults"], 16) & bit == bit, s
    # the drives where the bus still works come to rest by a quick stop, not a freeze
    assert s["stop"] == "QUICK" and int(s["quick_stops"]) >= 1 and int(s["freezes"]) == 0, s
    per = r.command_periods(dbc)
    # once standing the targets of the drives that still follow are constant until the end
    # (a faulted drive's targets are its own position: it stops by its fault reaction)
    keep = [c for c in range(6) if c % 3 != joint - 1]
    last = per[-1][1][keep]
    frozen = 0
    for p in reversed(per):
        if np.abs(p[1][keep] - last).max() > 1e-9:
            break
        frozen += 1
    assert frozen >= 10
    stand_n = per[len(per) - frozen][0]
    qs = quick_stop_periods(0.5)
    if fault in ("stuck", "flag"):
        # bound: the drive's EMCY starts the quick stop on the next tick, which stands within
        # the quick stop's length: counted on the bus from the EMCY to the first constant period
        emcy_n = first_sync_after(r.frames, lambda fid, d: fid == 0x080 + joint and d[:2] != b"\0\0")
        code = {"stuck": 0x8611, "flag": 0x5000}[fault]
        assert "EMCY 0x%04X" % code in r.err
        print("%s: standing %d command periods after the EMCY (bound 2 + quick stop %d)" % (fault, stand_n - emcy_n, qs))
        assert stand_n - emcy_n <= 2 + qs
    if fault in ("silent", "delayed"):
        # bound: a silent joint starts the quick stop within watchdog x 2 ticks + 1 tick, i.e.
        # watchdog + 1 command periods, its targets in force at the SYNC after, then the quick
        # stop's length; counted on the bus from the joint's last timely TPDO1: its last one
        # (silent), the one before the gap its 80 ms delay opens (delayed)
        ns, n = [], -1
        for _t, fid, _d in r.frames:
            if fid == 0x080:
                n += 1
            elif fid == 0x180 + joint:
                ns.append(n)
        last_n = ns[-1] if fault == "silent" else max((b - a, a) for a, b in zip(ns, ns[1:]))[1]
        periods = stand_n - last_n
        bound = watchdog + 2 + qs
        print("%s joint: standing %d command periods after its last timely feedback (bound %d)" % (fault, periods, bound))
        assert periods <= bound
    if fault == "nmt_loss":
        assert "node 2 (joint 2): NMT state PRE-OPERATIONAL: left OPERATIONAL" in r.err
        assert "EMCY 0x8100 COMMUNICATION" in r.err, "the drive's own reaction (0x6007 = 1)"
    if fault == "hb_loss":
        assert "node 3 (joint 3): heartbeat lost" in r.err
        assert [f for f in r.frames if f[1] == 0x183][-1][0] > r.frames[-1][0] - 0.5, "its PDOs went on"


def test_a_drive_refusing_its_configuration_refuses_the_start(tables):
    r = Run(tables["nominal"], ["--period", "0.5", "--cycles", "1"], ["--sdo-refuse", "2:0x6065:0:0x06090030"])
    assert r.rc == 4, r.out + r.err
    want = ("refusing to start: node 2 refused the write of 0x6065:00 (following error window) = 0x%X: "
            "SDO abort 0x06090030 (value range of parameter exceeded); nothing runs" % round(1.0 * 2 ** 20 / (2 * math.pi)))
    assert want in r.err, r.err
    assert r.summary["end"] == "start_refused"
    assert not [f for f in r.frames if f[1] == 0x080 or 0x201 <= f[1] <= 0x203], "no SYNC, no target"
    assert "SWITCH_ON_DISABLED" in r.fw["states"] and "OPERATION_ENABLED" not in r.fw["states"]


def test_a_drive_that_never_boots_refuses_the_start(tables):
    r = Run(tables["nominal"], ["--period", "0.5", "--cycles", "1", "--boot-timeout", "0.5"], ["--joints", "1,2"])
    assert r.rc == 4, r.out + r.err
    assert "refusing to start: node 3 sent no boot-up message within the boot timeout" in r.err
    resets = [f for f in r.frames if f[1] == 0 and f[2] == b"\x82\x03"]
    assert len(resets) >= 1, "NMT reset communication of node 3"


def test_foreign_and_error_frames_are_counted_not_fatal(tables):
    def inject(node):
        time.sleep(1.0)
        for _ in range(5):
            node.send(0x555, b"\x01")                 # not ours: dropped by the filter
        node.send(0x185, bytes(8))                    # a TPDO1 of node 5, which we do not drive
        node.send(0x705, b"\x05")                     # its heartbeat
        node.send(CAN_ERR_FLAG | 0x04, bytes(8))      # controller problem: counted
        node.send(0x181, b"\x00\x00")                  # our drive 1's TPDO1 with a wrong DLC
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


def test_another_master_on_the_bus_is_detected(tables):
    """One stray SYNC and NMT command of another master: counted and reported, the
    run completes (CAN can deliver a frame twice)."""
    def inject(node):
        time.sleep(1.0)
        node.send(0x080, b"")
        node.send(0x000, b"\x01\x00")      # start all nodes: they are, nothing changes
    r = Run(tables["nominal"], ["--period", "0.5", "--cycles", "1"], inject=inject)
    assert r.rc == 0, r.err
    assert int(r.summary["rx_other_master"]) >= 2
    assert "another master sends on this bus" in r.err


def test_another_master_commanding_the_bus_holds(tables):
    """Another master's SYNC every 2 ms for 0.2 s (in 3 of 16 command periods at
    least): HOLD with DUPLICATE_NODE (4096), exit status 5."""
    def inject(node):
        time.sleep(1.0)
        for _ in range(100):
            node.send(0x080, b"")
            time.sleep(0.002)
    r = Run(tables["nominal"], ["--period", "0.5", "--duration", "2.5"], inject=inject)
    assert r.rc == 5, r.err
    assert int(r.summary["faults"], 16) & 4096, r.summary
    assert "duplicated node: " in r.err and "another master" in r.err


def test_cli(tables):
    h = subprocess.run([str(VSAEXEC), "--help"], capture_output=True, text=True)
    assert h.returncode == 0 and "examples:" in h.stdout and "loop:NAME" in h.stdout and "--nodes" in h.stdout
    b = subprocess.run([str(VSAEXEC), "--bus-load"], capture_output=True, text=True)
    assert b.returncode == 0 and "total 532600 bit/s = 53.26 %" in b.stdout, b.stdout
    b = subprocess.run([str(VSAEXEC), "--bus-load", "--cmd-rate", "250"], capture_output=True, text=True)
    assert "RPDO3 velocity offsets 101250 (on)" in b.stdout and "= 41.76 %" in b.stdout, b.stdout
    for args in (["--table"], ["--can", "x"], ["--table", "t", "--can", "x", "--rate", "0"],
                 ["--table", str(tables["nominal"]), "--can", "loop:x", "--cmd-rate", "300"],
                 ["--table", str(tables["nominal"]), "--can", "loop:x", "--vmax", "1,2"],
                 ["--table", str(tables["nominal"]), "--can", "loop:x", "--nodes", "1,1,2"],
                 ["--table", str(tables["nominal"]), "--can", "loop:x", "--nodes", "1,2"],
                 ["--table", str(tables["nominal"]), "--can", "loop:x", "--nodes", "1,2,127"],
                 ["--table", str(tables["nominal"]), "--can", "loop:x", "--rate", "3000", "--cmd-rate", "3000"]):
        r = subprocess.run([str(VSAEXEC), *args], capture_output=True, text=True, timeout=10)
        assert r.returncode == 2, (args, r.stderr)
    w = subprocess.run([str(VSAEXEC), "--table", str(tables["nominal"]), "--can", "loop:" + new_bus(),
                        "--lcm", "none", "--cmd-rate", "1000", "--duration", "0.2", "--boot-timeout", "0.1"],
                       capture_output=True, text=True)
    assert "WARNING" in w.stderr and "bus load" in w.stderr


def test_new_options_refuse_bad_values(tables):
    base = ["--table", str(tables["nominal"]), "--can", "loop:x"]
    for extra in (["--amax", "0"], ["--amax", "1,2"], ["--amax", "20000"], ["--watchdog-periods", "0"],
                  ["--following-window", "-1"], ["--following-window", "nope"], ["--overrun-periods", "0"],
                  ["--start-timeout", "0"], ["--cpu", "-1"], ["--vmax", " 3"]):
        r = subprocess.run([str(VSAEXEC), *base, *extra], capture_output=True, text=True, timeout=10)
        assert r.returncode == 2 and "bad option or value" in r.stderr, (extra, r.stderr)


def test_real_time_set_up_failures_are_fatal(tables):
    """A loop thread that cannot be set up as asked does not run (exit 1, nothing on the bus
    moved), with or without --no-rt for what --no-rt does not cover (--cpu); a set-up that
    works says what it holds, including whether the kernel is PREEMPT_RT."""
    for rt in ([], ["--no-rt"]):
        r = Run(tables["nominal"], ["--period", "0.5", "--cycles", "1", "--cpu", "1023", *rt], dump=False)
        assert r.rc == 1 and "real-time set-up failed" in r.err and "--cpu 1023" in r.err, r.err
        assert "nothing runs" in r.err
    r = Run(tables["nominal"], ["--period", "0.5", "--duration", "0.3", "--cpu", "0"], dump=False)
    assert "SCHED_FIFO 80, memory locked, CPU DMA latency 0 us held, loop on CPU 0" in r.err, r.err
    assert "PREEMPT_RT" in r.err


def test_a_drive_in_fault_at_power_up_ends_the_start_with_its_joint_named(tables):
    """WAIT_FEEDBACK gives up after --start-timeout (it used to wait forever): a bounded run
    exits with 4, naming the joint, instead of never ending."""
    r = Run(tables["nominal"], ["--period", "0.5", "--cycles", "1", "--start-timeout", "1"],
            ["--fault-flag", "2:0"], dump=False)
    assert r.rc == 4, r.out + r.err
    assert "refusing to start: joint(s) 2 not ready" in r.err and "--start-timeout 1 s" in r.err, r.err
    s = r.summary
    assert s["end"] == "start_timeout" and s["mode"] == "IDLE" and int(s["faults"], 16) & 131072, s
    # given up after the timeout (1 s = 1000 ticks at 1 kHz), not before, nor much after
    assert 1000 <= int(s["ticks"]) <= 1100, s


def test_socketcan_failure_is_reported(tables):
    r = subprocess.run([str(VSAEXEC), "--table", str(tables["nominal"]), "--can", "vsanx0",
                        "--lcm", "none", "--duration", "1"], capture_output=True, text=True, timeout=10)
    assert r.returncode == 1
    assert "socket(PF_CAN" in r.stderr or "SIOCGIFINDEX" in r.stderr, r.stderr


def test_a_duplicated_drive_refuses_the_start(tables):
    """Two simulators answer as the same nodes: every SDO request of the start is
    answered twice; the start is refused naming the node, early in the configuration
    (the master fails a node at its third answer too many, so how many requests went
    out before depends on how late the second simulator answers: 9-12 of the three
    nodes' 399 on an idle machine, 35 seen on a loaded one), and nothing runs.
    (A duplicate that appears while running is seen by two TPDO1 per SYNC:
    test_another_master_commanding_the_bus_holds, tests/canopen/co_master_test.cc.)"""
    bus = new_bus()
    extra = subprocess.Popen([str(VSAFW), "--can", "loop:" + bus, "--duration", "30"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        r = Run(tables["nominal"], ["--period", "0.5", "--duration", "1.5"], dump=False, bus=bus)
    finally:
        extra.kill()
        extra.wait()
    assert r.rc == 4, r.out + r.err
    assert re.search(r"refusing to start: node \d answered SDO requests twice \(\d+ answers too many\): two devices "
                     r"with node id \d on the bus; nothing runs", r.err), r.err
    assert int(r.fw["sdo_requests"]) < 133, "refused only after a whole node's configuration (133 requests)"


def test_no_allocation_in_the_loop(tables):
    """An LD_PRELOAD counter of malloc/calloc/realloc on the loop thread while the
    loop runs (tests/runtime/alloc_count.c) sees none during a run with start-up,
    ramp, cycles, stop, foreign and error frames; the same counter sees the
    start-up's allocations when told to count everything (so it does count)."""
    so = str(BUILD / "obj" / "runtime_tests" / "alloc_count.so")

    def inject(node):
        time.sleep(1.0)
        node.send(0x185, bytes(8))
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
