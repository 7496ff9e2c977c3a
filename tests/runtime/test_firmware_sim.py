"""The drive simulator vsafw against a minimal CANopen master written here in
Python on the loopback bus (frames built by hand and decoded with cantools and
the DBC): configuration by SDO, the CiA 402 state machine through the
controlword, feedback at each SYNC, dynamics (lag, speed limit), multi-turn
positions, the RPDO deadline, and each fault injection. Spec: SYSTEM.md
"firmware_sim"; executor/protocol/PROTOCOL.md; firmware_sim/README.md.
(tests/canopen drives vsafw with python-canopen, an independent stack.)"""
import math
import struct
import subprocess
import time

import pytest

from conftest import VSAFW, LoopNode, new_bus, parse_summary

CPR = 2 ** 20 / (2 * math.pi)   # counts per rad
SOD, RTSO, SO, OE, QSA, FRA, FAULT = "SOD", "RTSO", "SO", "OE", "QSA", "FRA", "FAULT"
CW = {"shutdown": 0x06, "switch_on": 0x07, "enable": 0x0F, "disable": 0x00, "quick_stop": 0x02, "reset": 0x80}


def state_of(sw):
    for mask, val, name in ((0x4F, 0x40, SOD), (0x6F, 0x21, RTSO), (0x6F, 0x23, SO), (0x6F, 0x27, OE),
                            (0x6F, 0x07, QSA), (0x4F, 0x0F, FRA), (0x4F, 0x08, FAULT)):
        if sw & mask == val:
            return name
    return "?"


class Master:
    """SDO writes, NMT, SYNC, RPDO1 targets, RPDO2 controlwords; records TPDO1
    positions, TPDO2 statuswords, EMCY and heartbeats of nodes 1..3."""

    def __init__(self, dbc, bus):
        self.db, self.node = dbc, LoopNode(bus)
        self.pos = {}          # node -> (counts axis 1, counts axis 2), last TPDO1
        self.pos_log = []      # (t, node, counts)
        self.sw = {}           # node -> (sw1, sw2)
        self.sw_log = []
        self.emcy = []         # (t, node, code, register, axis)
        self.hb = []           # (t, node, state)
        self.sdo = {}          # node -> last SDO answer
        self.sync_t = []

    def take(self, frames):
        for t, fid, data in frames:
            n = fid & 0x7F
            if 0x181 <= fid <= 0x183:
                p = struct.unpack("<ii", data)
                self.pos[n] = p
                self.pos_log.append((t, n, p))
            elif 0x281 <= fid <= 0x283:
                w = struct.unpack("<HH", data)
                self.sw[n] = w
                self.sw_log.append((t, n, w))
            elif 0x081 <= fid <= 0x083:
                d = self.db.decode_message(fid, data, decode_choices=False)
                self.emcy.append((t, n, d["error_code"], d["error_register"], d["axis"]))
            elif 0x701 <= fid <= 0x703:
                self.hb.append((t, n, data[0]))
            elif 0x581 <= fid <= 0x583:
                self.sdo[n] = data

    def collect(self, duration):
        self.take(self.node.drain(duration))

    def sdo_write(self, n, index, sub, value, size):
        """Expedited download; returns 0 or the abort code."""
        cmd = {1: 0x2F, 2: 0x2B, 4: 0x23}[size]
        self.sdo.pop(n, None)
        self.node.send(0x600 + n, bytes([cmd, index & 0xFF, index >> 8, sub]) +
                       (value & (2 ** (8 * size) - 1)).to_bytes(size, "little").ljust(4, b"\0"))
        end = time.monotonic() + 2
        while n not in self.sdo and time.monotonic() < end:
            self.collect(0.005)
        a = self.sdo[n]
        return 0 if a[0] == 0x60 else struct.unpack("<I", a[4:8])[0]

    def nmt(self, cs, n=0):
        self.node.send(0x000, bytes([cs, n]))

    def configure(self, deadline_ms=200):
        """What the executor's master would write, in short: heartbeat 100 ms, the
        RPDO1 deadline, CSP on both axes; then NMT start of all nodes."""
        for n in (1, 2, 3):
            assert self.sdo_write(n, 0x1017, 0, 100, 2) == 0
            assert self.sdo_write(n, 0x1400, 5, deadline_ms, 2) == 0
            assert self.sdo_write(n, 0x6060, 0, 8, 1) == 0
            assert self.sdo_write(n, 0x6860, 0, 8, 1) == 0
        self.nmt(1)
        self.collect(0.05)

    def targets(self, pos):
        for j in range(3):
            self.node.send(0x201 + j, struct.pack("<ii", round(pos[j] * CPR), round(pos[j + 3] * CPR)))

    def controlword(self, cw, nodes=(1, 2, 3)):
        for n in nodes:
            self.node.send(0x300 + n, struct.pack("<HH", cw, cw))

    def period(self, pos=None, wait=0.002):
        if pos is not None:
            self.targets(pos)
        self.sync_t.append(time.monotonic())
        self.node.send(0x080, b"")
        self.collect(wait)

    def states(self, n):
        w = self.sw.get(n)
        return (state_of(w[0]), state_of(w[1])) if w else None

    def meas(self):
        return [self.pos[n][0] / CPR for n in (1, 2, 3)] + [self.pos[n][1] / CPR for n in (1, 2, 3)]

    def enable(self, pos):
        """Shutdown, Switch on, Enable operation (one legal transition each), targets at pos."""
        for c in ("shutdown", "switch_on", "enable"):
            self.controlword(CW[c])
            for _ in range(8):
                self.period(pos)

    def close(self):
        self.node.close()


@pytest.fixture
def fw(dbc):
    procs, masters = [], []

    def start(*args, duration=20, configure=True, deadline_ms=200):
        bus = new_bus()
        m = Master(dbc, bus)
        p = subprocess.Popen([str(VSAFW), "--can", "loop:" + bus, "--duration", str(duration), *args],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        procs.append(p)
        masters.append(m)
        m.collect(0.3)   # the boot-up messages
        if configure:
            m.configure(deadline_ms)
        return m, p

    yield start
    for p in procs:
        if p.poll() is None:
            p.terminate()
        p.communicate(timeout=10)
    for m in masters:
        m.close()


def test_feedback_at_sync_and_the_state_machine(fw):
    init = [0.1, -0.2, 3.6, 0.4, 0.5, -7.1]
    m, p = fw("--init", ",".join(map(str, init)))
    assert {n for _t, n, st in m.hb if st == 0} == {1, 2, 3}, "boot-up messages"
    m.period(wait=0.05)
    assert sorted(m.pos) == [1, 2, 3]
    assert all(abs(a - b) < 1e-5 for a, b in zip(m.meas(), init)), "absolute multi-turn positions"
    assert [m.states(n) for n in (1, 2, 3)] == [(SOD, SOD)] * 3
    # Enable operation straight from Switch on disabled is no legal transition: it stays
    m.controlword(CW["enable"])
    for _ in range(10):
        m.period(init)
    assert [m.states(n) for n in (1, 2, 3)] == [(SOD, SOD)] * 3
    m.enable(init)
    assert [m.states(n) for n in (1, 2, 3)] == [(OE, OE)] * 3
    seen = [state_of(w[0]) for _t, n, w in m.sw_log if n == 1]
    assert [s for i, s in enumerate(seen) if i == 0 or seen[i - 1] != s][-4:] == [SOD, RTSO, SO, OE]
    # disable one drive (Disable voltage)
    m.controlword(CW["disable"], nodes=(1,))
    m.collect(0.05)
    assert [m.states(n) for n in (1, 2, 3)] == [(SOD, SOD), (OE, OE), (OE, OE)]
    # one TPDO1 per node and SYNC, right after it
    m.pos_log.clear()
    for _ in range(50):
        m.period(init)
    m.collect(0.02)
    assert {n: sum(1 for _t, k, _p in m.pos_log if k == n) for n in (1, 2, 3)} == {1: 50, 2: 50, 3: 50}


def test_following_the_target_with_lag_and_speed_limit(fw):
    m, p = fw("--speed-limit", "2.0", "--lag", "0.01")
    assert m.sdo_write(1, 0x6065, 0, round(2.0 * CPR), 4) == 0   # a window the 1 rad step stays within
    m.period(wait=0.02)
    x0 = m.meas()
    m.enable(x0)
    # a step of 1 rad on phi1: the actuator moves at no more than 2 rad/s
    target = [x0[0] + 1.0] + x0[1:]
    log, t_start = [], time.monotonic()
    deadline = t_start + 5
    while time.monotonic() < deadline and not (log and abs(log[-1] - target[0]) < 1e-3):
        m.period(target)
        log.append(m.pos[1][0] / CPR)
    t_end = time.monotonic()
    assert log[-1] == pytest.approx(target[0], abs=0.01)
    assert any(0.1 < x - x0[0] < 0.9 for x in log), "moves gradually, not in one step"
    assert t_end - t_start >= 1.0 / 2.0 * 0.95, "no faster than the speed limit"
    assert any(w[0] & 0x0800 for _t, n, w in m.sw_log if n == 1), "internal limit active (statusword bit 11)"


def test_positions_are_absolute_and_multi_turn(fw):
    m, p = fw("--speed-limit", "50")
    m.period(wait=0.02)
    m.enable([0.0] * 6)
    x = 0.0
    for _ in range(400):   # turn phi1 through +pi and beyond: 0 -> 8 rad
        x += 0.02
        m.period([x, 0, 0, 0, 0, 0], wait=0.001)
    for _ in range(50):
        m.period([x, 0, 0, 0, 0, 0], wait=0.001)
    assert m.pos[1][0] / CPR == pytest.approx(x, abs=0.01)
    assert m.states(1) == (OE, OE)
    p.terminate()
    s = parse_summary(p.communicate(timeout=10)[0], "vsafw")
    assert float(s["pos"].split(",")[0]) == pytest.approx(x, abs=0.01)


def test_rpdo_deadline_faults_and_only_a_reset_clears_it(fw):
    m, p = fw(deadline_ms=100)
    m.period(wait=0.02)
    x0 = m.meas()
    m.enable(x0)
    m.collect(0.3)   # no targets for 300 ms > the 100 ms deadline 0x1400:05
    m.period(x0, wait=0.05)
    assert [m.states(n) for n in (1, 2, 3)] == [(FAULT, FAULT)] * 3
    assert {(n, c) for _t, n, c, _r, _a in m.emcy} >= {(1, 0x8250), (2, 0x8250), (3, 0x8250)}
    m.controlword(CW["enable"])
    m.period(x0, wait=0.05)
    assert [m.states(n) for n in (1, 2, 3)] == [(FAULT, FAULT)] * 3, "enable does not leave Fault"
    m.controlword(CW["reset"])
    m.period(x0, wait=0.05)
    assert [m.states(n) for n in (1, 2, 3)] == [(SOD, SOD)] * 3
    assert any(c == 0 for _t, _n, c, _r, _a in m.emcy), "error reset EMCY"
    m.controlword(CW["disable"])
    m.enable(x0)
    assert [m.states(n) for n in (1, 2, 3)] == [(OE, OE)] * 3


def test_fault_flag_and_emcy_injection(fw):
    m, p = fw("--fault-flag", "2:0.8", "--emcy", "3:0.8:0x4210")
    m.period(wait=0.02)
    x0 = m.meas()
    m.enable(x0)
    assert [m.states(n) for n in (1, 2, 3)] == [(OE, OE)] * 3
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and not (m.states(2) == (FAULT, FAULT) and m.states(3) == (FAULT, FAULT)):
        m.period(x0)
    assert [m.states(n) for n in (1, 2, 3)] == [(OE, OE), (FAULT, FAULT), (FAULT, FAULT)]
    codes = {(n, c) for _t, n, c, _r, _a in m.emcy}
    assert (2, 0x5000) in codes and (3, 0x4210) in codes
    assert all(r & 0x01 for _t, n, c, r, _a in m.emcy if c), "generic error bit"
    assert any(r & 0x08 for _t, n, c, r, _a in m.emcy if c == 0x4210), "temperature bit"
    m.controlword(CW["disable"], nodes=(2,))
    m.controlword(CW["reset"], nodes=(2,))
    m.period(x0, wait=0.05)
    assert m.states(2) == (FAULT, FAULT), "the cause persists: the reset does not clear it"


def test_stuck_actuator_gives_a_following_error_fault(fw):
    m, p = fw("--stuck", "4")
    m.period(wait=0.02)
    x0 = m.meas()
    for n in (1, 2, 3):
        assert m.sdo_write(n, 0x6865, 0, round(0.1 * CPR), 4) == 0   # following error window of axis 2: 0.1 rad
    m.enable(x0)
    x = 0.0
    for _ in range(300):
        x = min(x + 0.004, 0.5)
        m.period([x0[0], x0[1], x0[2], x0[3] + x, x0[4], x0[5]])
        if m.states(1) and m.states(1)[1] == FAULT:
            break
    assert m.states(1) == (OE, FAULT)
    assert (1, 0x8611, 1) in {(n, c, a) for _t, n, c, _r, a in m.emcy}, "FOLLOWING_ERROR of axis 2"
    assert abs(m.pos[1][1] / CPR - x0[3]) < 1e-5, "the stuck actuator did not move"
    assert m.states(2) == (OE, OE) and m.states(3) == (OE, OE)


def test_silence_after_a_time(fw):
    m, p = fw("--silence-after", "1.0@3")
    m.period(wait=0.02)
    x0 = m.meas()
    m.enable(x0)
    n_before = len(m.pos_log)
    time.sleep(1.0)
    m.collect(0.0)
    m.pos_log.clear()
    for _ in range(30):
        m.period(x0)
    assert n_before > 0 and {n for _t, n, _p in m.pos_log} == {1, 2}, "drive 3 went silent, the others did not"


def test_dropped_feedback_at_a_rate(fw):
    m, p = fw("--drop", "0.3@1", "--seed", "7")
    for _ in range(10):
        m.period(wait=0.005)
    x0 = m.meas()
    m.enable(x0)
    m.pos_log.clear()
    n = 400
    for _ in range(n):
        m.period(x0, wait=0.001)
    m.collect(0.1)
    got = {k: sum(1 for _t, j, _p in m.pos_log if j == k) for k in (1, 2, 3)}
    assert got[2] == n and got[3] == n
    assert 0.5 * n < got[1] < 0.9 * n, got   # about 70 % arrive


def test_delayed_feedback(fw):
    m, p = fw("--delay", "30@2")
    m.period(wait=0.05)
    x0 = m.meas()
    m.enable(x0)
    m.collect(0.1)   # what the delay still holds back arrives
    m.pos_log.clear()
    m.sync_t.clear()
    for _ in range(50):
        m.period(x0, wait=0.004)
    m.collect(0.1)
    # with the SYNCs 4 ms apart a TPDO1 of drive 2 arrives 30 ms after its SYNC: the k-th of them
    # is not before the k-th SYNC + 30 ms; drive 1's come right after their SYNC
    lag = {}
    for k in (1, 2):
        ts = [t for t, n, _p in m.pos_log if n == k]
        lag[k] = min(t - s for t, s in zip(ts, m.sync_t))
    assert lag[2] >= 0.030, lag
    assert lag[1] < 0.030, lag


def test_bad_options_exit_2():
    for args in (["--can", "loop:x", "--drop", "1.5"], ["--can", "loop:x", "--stuck", "7"], ["--init", "1,2"],
                 ["--can", "loop:x", "--silence-after", "1@4"], ["--can", "loop:x", "--nodes", "1,1,2"],
                 ["--can", "loop:x", "--sdo-refuse", "2:0x6065:0"], ["--can", "loop:x", "--emcy", "4:1:0x5000"]):
        r = subprocess.run([str(VSAFW), *args], capture_output=True, text=True, timeout=10)
        assert r.returncode == 2, (args, r.stderr)
    r = subprocess.run([str(VSAFW), "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "examples:" in r.stdout
