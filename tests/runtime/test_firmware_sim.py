"""The firmware simulator vsafw against a test executor written here in Python on
the loopback bus, frames encoded and decoded with cantools and the DBC: the
enable state machine, feedback at each SYNC, dynamics (lag, speed limit),
watchdog, and each fault injection. Spec: SYSTEM.md "firmware_sim";
executor/protocol/PROTOCOL.md."""
import math
import subprocess
import time

import pytest

from conftest import VSAFW, LoopNode, new_bus, parse_summary

JS = {"BOOT": 0, "DISABLED": 1, "ENABLED": 2, "FAULT": 3}
REQ = {"DISABLE": 0, "ENABLE": 1, "RESET": 2, "NONE": 3}


def wrap(x):
    return (x + math.pi) % (2 * math.pi) - math.pi


class Exec:
    """Minimal executor: CMD x3 + SYNC per period, collects FB."""

    def __init__(self, dbc, bus):
        self.db, self.node, self.seq = dbc, LoopNode(bus), 0
        self.fb = {}       # joint -> last decoded FB
        self.fb_log = []   # (t, joint, decoded)
        self.hb = []
        self.sync_t = {}

    def period(self, pos=None, vel=None, req=("NONE",) * 3, send_cmd=True, wait=0.002):
        if send_cmd:
            pos = pos or [0.0] * 6
            vel = vel or [0.0] * 6
            for j in range(3):
                data = self.db.get_message_by_name("CMD_J%d" % (j + 1)).encode(
                    {"pos_primary": wrap(pos[j]), "pos_vsa": wrap(pos[j + 3]),
                     "vel_primary": vel[j], "vel_vsa": vel[j + 3]})
                self.node.send(0x101 + j, data)
        self.seq = (self.seq + 1) % 256
        sync = self.db.get_message_by_name("SYNC").encode(
            {"seq": self.seq, "req_j1": REQ[req[0]], "req_j2": REQ[req[1]], "req_j3": REQ[req[2]]})
        self.sync_t[self.seq] = time.monotonic()
        self.node.send(0x080, sync)
        self.collect(wait)

    def collect(self, duration):
        for t, fid, data in self.node.drain(duration):
            if 0x181 <= fid <= 0x183:
                d = self.db.decode_message(fid, data, decode_choices=False)
                self.fb[fid - 0x181] = d
                self.fb_log.append((t, fid - 0x181, d))
            elif 0x701 <= fid <= 0x703:
                self.hb.append((t, fid - 0x701, self.db.decode_message(fid, data, decode_choices=False)))

    def meas(self):
        return [self.fb[j]["pos_primary"] for j in range(3)] + [self.fb[j]["pos_vsa"] for j in range(3)]

    def states(self):
        return [self.fb[j]["state"] for j in range(3)]

    def close(self):
        self.node.close()


@pytest.fixture
def fw(dbc):
    procs, execs = [], []

    def start(*args, duration=20):
        bus = new_bus()
        e = Exec(dbc, bus)
        # --cmd-rate 50: a 200 ms SYNC timeout, so a Python pause on a busy machine is no fault
        p = subprocess.Popen([str(VSAFW), "--can", "loop:" + bus, "--duration", str(duration),
                              "--cmd-rate", "50", *args],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        procs.append(p)
        execs.append(e)
        # BOOT -> DISABLED (50 ms), socket bound; read what came meanwhile (heartbeats):
        # a loop-bus node's queue holds only 10 frames (net.unix.max_dgram_qlen)
        for _ in range(4):
            time.sleep(0.05)
            e.collect(0.0)
        return e, p

    yield start
    for p in procs:
        if p.poll() is None:
            p.terminate()
        p.communicate(timeout=10)
    for e in execs:
        e.close()


def enable(e, pos, periods=20):
    for _ in range(periods):
        e.period(pos, req=("ENABLE",) * 3)


def test_feedback_at_sync_and_state_machine(fw):
    init = [0.1, -0.2, 0.3, 0.4, 0.5, -0.6]
    e, p = fw("--init", ",".join(map(str, init)))
    e.period(send_cmd=False, req=("DISABLE",) * 3, wait=0.05)
    assert sorted(e.fb) == [0, 1, 2]
    assert e.states() == [JS["DISABLED"]] * 3
    assert all(abs(a - b) < 2e-6 for a, b in zip(e.meas(), init))
    assert all(fb["seq_echo"] == e.seq for fb in e.fb.values())
    # ENABLE without a fresh CMD in the window: stays DISABLED
    e.period(send_cmd=False, req=("ENABLE",) * 3, wait=0.05)
    assert e.states() == [JS["DISABLED"]] * 3
    enable(e, init)
    assert e.states() == [JS["ENABLED"]] * 3
    # DISABLE one joint
    e.period(init, req=("DISABLE", "NONE", "NONE"), wait=0.05)
    assert e.states() == [JS["DISABLED"], JS["ENABLED"], JS["ENABLED"]]
    # heartbeats came meanwhile, with the state
    assert {j for _t, j, _d in e.hb} == {0, 1, 2}


def test_following_the_target_with_lag_and_speed_limit(fw):
    e, p = fw("--speed-limit", "2.0", "--lag", "0.01", "--follow-limit", "2")
    enable(e, [0.0] * 6)
    # a step of 1 rad on phi1: the actuator moves at no more than 2 rad/s
    target = [1.0, 0, 0, 0, 0, 0]
    log = []
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and not (log and abs(log[-1] - 1.0) < 1e-3):
        e.period(target, req=("ENABLE",) * 3)
        log.append(e.fb[0]["pos_primary"])
    assert log[-1] == pytest.approx(1.0, abs=0.01)
    assert any(0.1 < x < 0.9 for x in log), "moves gradually, not in one step"
    sp = [fb for _t, j, fb in e.fb_log if j == 0 and fb["fault_speed_limit"]]
    assert sp, "speed limiting is reported"


def test_wrapped_command_is_unwrapped_near_the_target(fw):
    e, p = fw("--speed-limit", "50")
    enable(e, [0.0] * 6)
    # turn phi1 through +pi and beyond: 0 -> 4 rad in small steps
    x = 0.0
    for _ in range(400):
        x += 0.01
        e.period([x, 0, 0, 0, 0, 0], vel=[5, 0, 0, 0, 0, 0], req=("ENABLE",) * 3, wait=0.001)
    for _ in range(50):
        e.period([x, 0, 0, 0, 0, 0], req=("ENABLE",) * 3, wait=0.001)
    assert abs(wrap(e.fb[0]["pos_primary"] - x)) < 0.01
    assert e.states() == [JS["ENABLED"]] * 3
    p.terminate()
    s = parse_summary(p.communicate(timeout=10)[0], "vsafw")
    assert float(s["pos"].split(",")[0]) == pytest.approx(x, abs=0.01)   # multi-turn inside


def test_sync_timeout_latches_fault_and_reset_clears_it(fw):
    e, p = fw()
    enable(e, [0.0] * 6)
    e.collect(0.4)   # no SYNC for 400 ms > 10 periods of --cmd-rate 50
    e.period([0.0] * 6, req=("ENABLE",) * 3, wait=0.05)
    assert e.states() == [JS["FAULT"]] * 3
    assert all(fb["fault_cmd_timeout"] == 1 for fb in e.fb.values())
    e.period([0.0] * 6, req=("ENABLE",) * 3, wait=0.02)
    assert e.states() == [JS["FAULT"]] * 3, "latched: ENABLE does not leave FAULT"
    e.period([0.0] * 6, req=("RESET",) * 3, wait=0.02)
    assert e.states() == [JS["DISABLED"]] * 3
    enable(e, [0.0] * 6)
    assert e.states() == [JS["ENABLED"]] * 3


def test_fault_flag_injection(fw):
    e, p = fw("--fault-flag", "2:0.4")
    enable(e, [0.0] * 6)
    assert e.states() == [JS["ENABLED"]] * 3
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and e.states()[1] != JS["FAULT"]:
        e.period([0.0] * 6, req=("ENABLE",) * 3)
    assert e.states() == [JS["ENABLED"], JS["FAULT"], JS["ENABLED"]]
    assert e.fb[1]["fault_flag"] == 1
    e.period([0.0] * 6, req=("RESET",) * 3, wait=0.02)
    assert e.states()[1] == JS["FAULT"], "the cause persists: RESET refused"


def test_stuck_actuator_gives_following_error_fault(fw):
    e, p = fw("--stuck", "4", "--follow-limit", "0.1")
    enable(e, [0.0] * 6)
    x = 0.0
    for _ in range(300):
        x = min(x + 0.004, 0.5)
        e.period([0, 0, 0, x, 0, 0], req=("ENABLE",) * 3)
        if e.states()[0] == JS["FAULT"]:
            break
    assert e.states()[0] == JS["FAULT"] and e.fb[0]["fault_following"] == 1
    assert abs(e.fb[0]["pos_vsa"]) < 1e-5, "the stuck actuator did not move"
    assert e.states()[1:] == [JS["ENABLED"]] * 2


def test_silence_after_a_time(fw):
    e, p = fw("--silence-after", "0.5@3")
    enable(e, [0.0] * 6)
    n_before = len(e.fb_log)
    time.sleep(0.6)
    e.fb_log.clear()
    for _ in range(30):
        e.period([0.0] * 6, req=("ENABLE",) * 3)
    joints = {j for _t, j, _d in e.fb_log}
    assert n_before > 0 and joints == {0, 1}, "joint 3 went silent, the others did not"


def test_dropped_feedback_at_a_rate(fw):
    e, p = fw("--drop", "0.3@1", "--seed", "7")
    enable(e, [0.0] * 6, periods=5)
    e.fb_log.clear()
    n = 400
    for _ in range(n):
        e.period([0.0] * 6, req=("ENABLE",) * 3, wait=0.001)
    e.collect(0.1)
    got = {j: sum(1 for _t, jj, _d in e.fb_log if jj == j) for j in range(3)}
    assert got[1] == n and got[2] == n
    assert 0.5 * n < got[0] < 0.9 * n, got   # about 70 % arrive


def test_delayed_feedback(fw):
    e, p = fw("--delay", "30@2")
    enable(e, [0.0] * 6, periods=5)
    e.fb_log.clear()
    for _ in range(50):
        e.period([0.0] * 6, req=("ENABLE",) * 3)
    e.collect(0.1)
    lags = {0: [], 1: []}
    for t, j, d in e.fb_log:
        if j in lags and d["seq_echo"] in e.sync_t:
            lags[j].append(t - e.sync_t[d["seq_echo"]])
    assert lags[1] and min(lags[1]) >= 0.030, "joint 2's feedback leaves no earlier than 30 ms after its SYNC"
    assert lags[0] and min(lags[0]) < 0.030


def test_bad_options_exit_2():
    for args in (["--can", "loop:x", "--drop", "1.5"], ["--can", "loop:x", "--stuck", "7"], ["--init", "1,2"],
                 ["--can", "loop:x", "--silence-after", "1@4"]):
        r = subprocess.run([str(VSAFW), *args], capture_output=True, text=True, timeout=10)
        assert r.returncode == 2, (args, r.stderr)
    r = subprocess.run([str(VSAFW), "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "examples:" in r.stdout
