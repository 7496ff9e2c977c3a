"""Self-test of the HIL harness (tests/hil/README.md): SocketCAN and vcan work where
the script runs, candump records the bus, results and exit codes come back.

Runs tests/hil/selftest.sh once (in the VM on hosts without SocketCAN) and checks
its artifacts from the host."""
import json
import math
import os
import re
import struct
from collections import namedtuple

import pytest

import cia301
import hil
import lcmlog
import selftest_canopen as co

REPO = hil.REPO
OUT = os.path.join(REPO, "build", "hil", "selftest")
PINGPONG = os.path.join(REPO, "build", "hil", "canpingpong")
CANECHO = os.path.join(REPO, "build", "hil", "canecho")
ECHO_ROUNDS = 200
HILCTL = os.path.join(REPO, "build", "hil", "hilctl")
PING_COUNT = 20000


@pytest.fixture(scope="module")
def run():
    for b in (PINGPONG, CANECHO, HILCTL):
        assert os.path.isfile(b), "build it first: make %s" % os.path.relpath(b, REPO)
    s = hil.run(os.path.join(hil.HERE, "selftest.sh"), OUT,
                bins=[PINGPONG, CANECHO, HILCTL, "/usr/bin/lcm-logger"], timeout=180)
    print("harness summary:", json.dumps(s))
    return s


def frames():
    """The self-test's candump log (cia301.read_log): frames and candump's drop count."""
    return cia301.read_log(os.path.join(OUT, "candump.log"))


def test_script_ran_and_succeeded(run):
    assert run["rc"] == 0, open(os.path.join(OUT, "console.log")).read()
    assert not run["timed_out"]
    if run["mode"] == "vm":
        # Booted Debian's stock kernel, and said how long that took.
        assert open(os.path.join(OUT, "uname.txt")).read().strip().endswith("-amd64")
        assert run["boot_s"] is not None and 0 < run["boot_s"] < 120


def test_cansend_frames_recorded_in_order(run):
    fr, _ = frames()
    sent = [(f.cob, f.data) for f in fr if 0x120 <= f.cob <= 0x12F]
    assert sent == [(0x120 + i, bytes.fromhex("DEADBEEF0%d" % i)) for i in range(10)]


def test_pingpong_moved_every_frame(run):
    txt = open(os.path.join(OUT, "pingpong.txt")).read()
    m = re.search(r"sent=(\d+) received=(\d+) mismatched=(\d+) lost=(\d+) own_echo=(\d+)", txt)
    assert m, txt
    sent, received, mismatched, lost, echo = map(int, m.groups())
    assert (sent, received, mismatched, lost, echo) == (PING_COUNT, PING_COUNT, 0, 0, 0)
    assert "pingpong_rc=0" in txt


def test_transport_tells_own_echo_from_peer_frames(run):
    """The project's SocketCAN transport (executor/can/can_socketcan.c), as vsaexec
    (filters, own echo) and vsafw (everything, no echo) open it: every frame the
    other socket sent arrives as a peer's, the master's own SYNC as its echo, the
    frame outside its filters not at all (src/canecho.c)."""
    txt = open(os.path.join(OUT, "canecho.txt")).read()
    m = re.search(r"rounds=(\d+) d_peer=(\d+) d_own=(\d+) m_own=(\d+) m_peer=(\d+) extra=(\d+) wrong=(\d+)", txt)
    assert m, txt
    n, d_peer, d_own, m_own, m_peer, extra, wrong = map(int, m.groups())
    assert (n, d_peer, d_own, m_own, m_peer, extra, wrong) == (ECHO_ROUNDS, 2 * ECHO_ROUNDS, 0, ECHO_ROUNDS,
                                                               ECHO_ROUNDS, 0, 0), txt
    assert "canecho_rc=0" in txt


def test_candump_accounts_for_every_frame(run):
    """Back-to-back frames overrun the emulated candump; what it kept plus what it
    reports dropped (candump -d) must be exactly what was sent: cansend's ten,
    canpingpong's, canecho's three per round (SYNC, the filtered 0x301, TPDO) and
    the end marker (candump's drop count cannot say whose frames it lost: beside
    two CPU hogs it lost 146 of canecho's 600 as well), and what it kept of
    canpingpong's must be its frames, in order, byte for byte."""
    fr, dropped = frames()
    ping = [f.data for f in fr if f.cob == 0x7F0]
    echo = [f for f in fr if f.cob in (0x080, 0x301, 0x181)]
    sent = [f for f in fr if 0x120 <= f.cob <= 0x12F]
    assert len(fr) == len(ping) + len(echo) + len(sent) + 1, "frames nobody sent in the log"
    assert len(fr) + dropped == 10 + PING_COUNT + 3 * ECHO_ROUNDS + 1
    assert len(ping) <= PING_COUNT and len(echo) <= 3 * ECHO_ROUNDS
    assert fr[-1][1:] == (cia301.CAN_EFF_FLAG | 0x1FFFFFFF, bytes.fromhex("E0F0"))     # hilmark's end marker
    last = -1
    for d in ping:
        seq = int.from_bytes(d[0:4], "little")
        assert seq > last
        assert d[4:] == bytes([0xA5, (seq * 7) & 0xFF, 0x5A, (~seq) & 0xFF])
        last = seq


def test_lcm_multicast_works_inside(run):
    """hilctl published one vsa.control_t; nobody replied (exit 3 = timeout); the
    logger recorded it and it decodes with the generated types."""
    txt = open(os.path.join(OUT, "hilctl.txt")).read()
    assert "hilctl_rc=3" in txt, txt
    log = lcmlog.decode(os.path.join(OUT, "lcm.log"), {".control": "control_t"})
    assert log["undecodable"] == 0
    assert len(log[".control"]) == 1
    _t, m = log[".control"][0]
    assert (m.target, m.run_id, m.command, m.value, m.arg) == ("hiltest", 4242, 5, 1.25, "/hil/in/none")


def test_exit_status_comes_back(tmp_path):
    """Also: without --python, hilpy says so in the VM (exit 127); directly it is the
    venv's python whatever the option."""
    script = tmp_path / "fail.sh"
    script.write_text("hilpy -c 'print(6 * 7)'\necho hilpy_rc=$?\necho about to fail\nexit 3\n")
    s = hil.run(str(script), os.path.join(REPO, "build", "hil", "selftest-rc"), timeout=180)
    assert s["rc"] == 3
    log = open(os.path.join(REPO, "build", "hil", "selftest-rc", "console.log")).read()
    assert "about to fail" in log
    if s["mode"] == "vm":
        assert "hilpy: no host python in this run" in log and "hilpy_rc=127" in log
    else:
        assert "42\nhilpy_rc=0" in log


def test_hard_timeout_stops_the_run(tmp_path):
    script = tmp_path / "hang.sh"
    script.write_text("sleep 1000\n")
    s = hil.run(str(script), os.path.join(REPO, "build", "hil", "selftest-timeout"), timeout=4)
    assert s["timed_out"] and s["rc"] == 124
    assert s["total_s"] < 20


# ---------------------------------------------------------------- CANopen
# python-canopen on vcan0 (tests/hil/README.md, "The CANopen self-test"): the
# host's venv python in the VM (hil.py --python, hilpy), a LocalNode device and a
# RemoteNode master (selftest_canopen.py) in two processes, candump on the bus.
# The host reads the bus with its own CiA 301 decoder (cia301.py) and checks it
# against what both nodes logged.

CO_OUT = os.path.join(REPO, "build", "hil", "selftest-canopen")
CO_INPUTS = [os.path.join(hil.HERE, "selftest_canopen.py"), os.path.join(hil.HERE, "selftest_canopen.eds")]
NODE = co.NODE_ID
SAME_FRAME_S = 2e-6     # candump's timestamps are whole microseconds, python-can's nanoseconds
CoRun = namedtuple("CoRun", "summary rc master device frames dropped")


def _percentile(xs, p):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(p / 100.0 * (len(xs) - 1))))]


def _co_artifacts():
    rc = {}
    with open(os.path.join(CO_OUT, "rc.txt")) as f:
        for line in f:
            for kv in line.split():
                k, v = kv.split("=", 1)
                rc[k] = v
    master = json.load(open(os.path.join(CO_OUT, "master.json")))
    device = json.load(open(os.path.join(CO_OUT, "device.json")))
    frames, dropped = cia301.read_log(os.path.join(CO_OUT, "candump.log"))
    return rc, master, device, frames, dropped


def setpoint_ages(answered):
    """Per answered SYNC k, k - j for the set-point setpoint_for(j) it applied (None
    before the first): 1 when the master's answer to TPDO k-1 came in time."""
    j_of = {co.setpoint_for(d["k"]): d["k"] for d in answered}
    return [d["k"] - j_of[d["applied"]] if d["applied"] in j_of else None for d in answered]


def co_figures(run):
    """What the run measured (beside the harness's boot and total times): interpreter
    start, import times and peak memory of each node, SDO round trips,
    the SYNC producer's rate and spread per rate, heartbeat periods (reported by
    make hil-selftest, not asserted)."""
    m, d, frames = run.master, run.device, run.frames
    fig = {}
    for who, log in (("master", m), ("device", d)):
        for k, v in log["figures"].items():
            fig["%s_%s" % (who, k)] = round(v, 2) if v is not None else None
    a, b = m["rtt_ops"]
    rtt = [op["s"] * 1e3 for op in m["sdo_ops"][a:b]]
    fig["sdo_rtt_ms"] = {"n": len(rtt), "median": round(_percentile(rtt, 50), 2),
                         "p90": round(_percentile(rtt, 90), 2), "max": round(max(rtt), 2)}
    syncs = [f.t for f in frames if f.cob == 0x080]
    for ph in m["phases"] + [m["stopped_phase"]]:
        ts = [t for t in syncs if ph["t_start"] <= t <= ph["t_stop"]]
        iv = [(y - x) * 1e3 for x, y in zip(ts, ts[1:])]
        period = 1e3 / ph["rate_hz"]
        key = "sync_%dhz%s" % (ph["rate_hz"], "_stopped" if ph is m["stopped_phase"] else "")
        if len(iv) < 2:
            fig[key] = {"n": len(ts)}
            continue
        mean = sum(iv) / len(iv)
        fig[key] = {"n": len(ts), "rate_hz": round(1e3 / mean, 2),
                    "interval_ms": {"min": round(min(iv), 2), "median": round(_percentile(iv, 50), 2),
                                    "p99": round(_percentile(iv, 99), 2), "max": round(max(iv), 2),
                                    "sd": round(math.sqrt(sum((x - mean) ** 2 for x in iv) / len(iv)), 3)},
                    "late_over_1.5_periods": sum(1 for x in iv if x > 1.5 * period)}
    ages = [a for a in setpoint_ages([x for x in d["syncs"] if "k" in x]) if a is not None]
    fig["setpoint_age_syncs"] = {"1": ages.count(1), "2": ages.count(2), "more": sum(1 for a in ages if a > 2),
                                 "max": max(ages)}
    hb = [(f.t, f.data[0]) for f in frames if f.cob == 0x700 + NODE]
    t_50 = next(x.t_end for x in cia301.sdo_transfers(frames, NODE)
                if x.direction == "download" and (x.index, x.sub) == (0x1017, 0))
    pre = [t for t, st in hb if st == cia301.PREOP and t < t_50]
    run50 = [t for t, st in hb if st == cia301.OPERATIONAL]      # at 50 ms from the write on
    for key, ts in (("heartbeat_100ms_preop_interval_ms", pre), ("heartbeat_50ms_operational_interval_ms", run50)):
        iv = [(y - x) * 1e3 for x, y in zip(ts, ts[1:])]
        fig[key] = round(_percentile(iv, 50), 2) if iv else None
    return fig


@pytest.fixture(scope="module")
def canopen_run():
    """One VM run of selftest_canopen.sh with --python, its artifacts, figures.json written."""
    if os.environ.get("HIL_REUSE") == "1":   # developers: check the artifacts of the last run again
        s = json.load(open(os.path.join(CO_OUT, "hil-summary.json")))
    else:
        s = hil.run(os.path.join(hil.HERE, "selftest_canopen.sh"), CO_OUT, inputs=CO_INPUTS,
                    python=True, timeout=600)
    print("harness summary:", json.dumps(s))
    assert s["rc"] == 0, open(os.path.join(CO_OUT, "console.log")).read()[-4000:]
    run = CoRun(s, *_co_artifacts())
    with open(os.path.join(CO_OUT, "figures.json"), "w") as f:
        json.dump(co_figures(run), f, indent=1)
    return run


def test_canopen_both_nodes_ran(canopen_run):
    r = canopen_run
    assert (r.rc["master_rc"], r.rc["device_rc"]) == ("0", "0"), open(os.path.join(CO_OUT, "console.log")).read()
    assert r.master["errors"] == [] and r.device["errors"] == []
    assert r.summary["python"] and not r.summary["timed_out"]
    if r.summary["mode"] == "vm":
        assert r.summary["boot_s"] is not None


# What may be on the bus: (function, node) -> data length (CiA 301 7.3.5, 7.2).
CO_FRAMES = {("NMT", None): 2, ("SYNC", None): 0, ("TPDO1", NODE): 6, ("RPDO1", NODE): 4,
             ("SDO_RX", NODE): 8, ("SDO_TX", NODE): 8, ("NMT_EC", NODE): 1}


def co_bus(run):
    """The frames python-canopen sent, without the script's end marker (1FFFFFFF#E0F0, extended)."""
    assert run.frames[-1] == cia301.Frame(run.frames[-1].t, cia301.CAN_EFF_FLAG | 0x1FFFFFFF, bytes.fromhex("E0F0"))
    return run.frames[:-1]


def test_canopen_bus_holds_only_canopen_frames(canopen_run):
    bus = co_bus(canopen_run)
    assert canopen_run.dropped == 0
    seen = {}
    for f in bus:
        kind = cia301.function(f.cob)
        assert kind in CO_FRAMES, "t=%.6f: unexpected COB-ID 0x%03X" % (f.t, f.cob)
        assert len(f.data) == CO_FRAMES[kind], "t=%.6f: 0x%03X with %d bytes" % (f.t, f.cob, len(f.data))
        seen[kind] = seen.get(kind, 0) + 1
    assert set(seen) == set(CO_FRAMES)


def test_canopen_sdo_frames_are_the_masters_transfers(canopen_run):
    """Every transfer on the bus, decoded frame by frame, is one the master made, in
    order, with the same data, and framed as CiA 301 says for its size: expedited
    up to 4 bytes (command 0x23/0x27/0x2B/0x2F down, answered 0x43..0x4F up),
    segmented beyond or for a DOMAIN download (0x21 with the size, 7 bytes a
    segment, toggle alternating)."""
    ops = canopen_run.master["sdo_ops"]
    xs = cia301.sdo_transfers(co_bus(canopen_run), NODE)
    assert len(xs) == len(ops)
    for x, op in zip(xs, ops):
        what = "%r vs %r" % (x, op)
        data = bytes.fromhex(op["data"])
        assert (x.direction, x.index, x.sub, x.data, x.abort) == (op["op"], op["index"], op["sub"], data, None), what
        n = len(data)
        segmented = n > 4 or op.get("force_segment")
        assert x.mode == ("segmented" if segmented else "expedited"), what
        assert x.size == n, what
        assert x.segments == (max(1, math.ceil(n / 7)) if segmented else 0), what
        if x.direction == "download":
            assert x.request_cs == (0x21 if segmented else 0x23 | (4 - n) << 2), what
            assert x.response_cs == 0x60, what
        else:
            assert x.request_cs == 0x40, what
            assert x.response_cs == (0x41 if segmented else 0x43 | (4 - n) << 2), what
    # The test covers every kind it names.
    assert {0x21, 0x23, 0x2B, 0x2F} <= {x.request_cs for x in xs}
    assert {0x41, 0x43, 0x47, 0x4B, 0x4F} <= {x.response_cs for x in xs}


def u32(v):
    """v as CANopen puts an UNSIGNED32 on the bus (little endian)."""
    return struct.pack("<I", v)


def _reads(run, index, sub=0):
    """The data of every SDO upload the master made of (index, sub), in order."""
    return [bytes.fromhex(op["data"]) for op in run.master["sdo_ops"]
            if op["op"] == "upload" and (op["index"], op["sub"]) == (index, sub)]


def test_canopen_sdo_values(canopen_run):
    r = canopen_run
    assert _reads(r, 0x1000) == [u32(0x00020192)]
    assert _reads(r, 0x1018, 1) == [u32(0xABC)]
    assert _reads(r, 0x1001) == [b"\x00"]
    assert _reads(r, 0x1008) == [b"vsa-compliance HIL self-test node"]
    assert _reads(r, 0x2000, 2) == [struct.pack("<h", 0), struct.pack("<h", -1234)]
    assert _reads(r, 0x2000, 3) == [b"\xa5"]
    # written, read back, RTT_SAMPLES times, and kept over the reset of communication
    assert _reads(r, 0x2000, 1) == [u32(0x12345678)] * (2 + co.RTT_SAMPLES)
    assert _reads(r, 0x2001) == [b"segmented download: 45 bytes in 7 segments..."]
    assert _reads(r, 0x2002) == [b"\x01\x02\x03"]
    assert r.device["data_2000"] == ["78563412", struct.pack("<h", -1234).hex(), "a5"]
    # After the reset of communication: the EDS values (heartbeat 100 ms, TPDO invalid).
    assert _reads(r, 0x1017)[-1] == struct.pack("<H", 100)
    assert _reads(r, 0x1800, 1)[-1] == u32(0x80000000 | (0x180 + NODE))


def test_canopen_pdo_mapping_written_over_sdo(canopen_run):
    """The device runs the mapping the master wrote (python-canopen's PdoMap.save):
    TPDO1 0x2100:1 (16 bit) and :2 (32), RPDO1 0x2200:1 (32), both synchronous."""
    cfg = canopen_run.device["pdo_config"]
    assert cfg == [[
        {"pdo": "tpdo", "n": 1, "cob_id": 0x180 + NODE, "enabled": True, "trans_type": 1,
         "map": [[0x2100, 1, 16], [0x2100, 2, 32]]},
        {"pdo": "rpdo", "n": 1, "cob_id": 0x200 + NODE, "enabled": True, "trans_type": 1,
         "map": [[0x2200, 1, 32]]}]]
    assert _reads(canopen_run, 0x1A00, 1) == [u32(0x21000110)]
    assert _reads(canopen_run, 0x1600, 1) == [u32(0x22000120)]


def test_canopen_nmt_commands_and_heartbeats(canopen_run):
    """The master's NMT commands on the bus, each answered by the heartbeat it asks
    for; boot-up first and after the reset of communication; the device's NMT log
    is the bus's."""
    r = canopen_run
    bus = co_bus(r)
    nmt = [f for f in bus if f.cob == 0]
    assert [tuple(f.data) for f in nmt] == [(cia301.NMT_START, NODE), (cia301.NMT_STOP, NODE),
                                            (cia301.NMT_PREOP, NODE), (cia301.NMT_RESET_COMM, NODE)]
    assert [c["cmd"] for c in r.master["nmt"]] == [f.data[0] for f in nmt]
    assert len(r.device["nmt"]) == len(nmt)
    for c, f in zip(r.device["nmt"], nmt):
        assert (c["cmd"], abs(c["t"] - f.t) < SAME_FRAME_S) == (f.data[0], True)
    hb = [(f.t, cia301.heartbeat_state(f)) for f in bus if f.cob == 0x700 + NODE]
    assert bus[0].cob == 0x700 + NODE and hb[0][1] == cia301.BOOTUP
    runs = [s for i, (_t, s) in enumerate(hb) if i == 0 or hb[i - 1][1] != s]
    assert runs == [cia301.BOOTUP, cia301.PREOP, cia301.OPERATIONAL, cia301.STOPPED, cia301.PREOP,
                    cia301.BOOTUP, cia301.PREOP]
    # Each state change comes after its command and before the next one.
    changes = [t for i, (t, s) in enumerate(hb) if i > 0 and hb[i - 1][1] != s]
    cmd_t = [f.t for f in nmt]
    assert changes[0] < cmd_t[0]
    for i, t in enumerate(cmd_t):
        nxt = cmd_t[i + 1] if i + 1 < len(cmd_t) else float("inf")
        assert t < changes[i + 1] < nxt


NMT_TO = {cia301.NMT_START: cia301.OPERATIONAL, cia301.NMT_STOP: cia301.STOPPED,
          cia301.NMT_PREOP: cia301.PREOP, cia301.NMT_RESET_COMM: cia301.PREOP}


def test_canopen_pdo_exchange_follows_sync(canopen_run):
    """Walking the bus in its one order (cia301.read_log), as the device must see it:
    every SYNC reached the device, in the state the NMT commands before it set;
    at each one in OPERATIONAL it applied the last RPDO received since the
    previous SYNC (else kept its set-point) and answered TPDO k = (k, set-point),
    after the SYNC; none in any other state. The master got the TPDOs in the
    same order and answered each TPDO k with the RPDO setpoint_for(k)."""
    r = canopen_run
    bus = co_bus(r)
    dev = iter(r.device["syncs"])
    state, pending, applied, k, expect = cia301.PREOP, None, 0, 0, []
    for f in bus:
        if f.cob == 0:
            state = NMT_TO[f.data[0]]
        elif f.cob == 0x200 + NODE and state == cia301.OPERATIONAL:
            pending = struct.unpack("<I", f.data)[0]
        elif f.cob == 0x080:
            d = next(dev)
            assert abs(d["t"] - f.t) < SAME_FRAME_S and d["state"] == state, (d, f)
            if state != cia301.OPERATIONAL:
                assert "k" not in d
                continue
            if pending is not None:
                applied, pending = pending, None
            k += 1
            assert (d["k"], d["applied"]) == (k, applied), (d, f)
            expect.append((f.t, k & 0xFFFF, applied))
    assert next(dev, None) is None
    tpdo = [(f.t,) + struct.unpack("<HI", f.data) for f in bus if f.cob == 0x180 + NODE]
    assert [(k, e) for _t, k, e in tpdo] == [(k, e) for _t, k, e in expect]
    assert all(t > ts for (t, _k, _e), (ts, _k2, _e2) in zip(tpdo, expect))
    rpdo = [(f.t, struct.unpack("<I", f.data)[0]) for f in bus if f.cob == 0x200 + NODE]
    assert [(t["k"], t["echo"]) for t in r.master["tpdos"]] == [(k, e) for _t, k, e in tpdo]
    assert r.master["rpdos"] == [v for _t, v in rpdo] == [co.setpoint_for(k) for _t, k, _e in tpdo]
    for d in r.device["syncs"]:
        if d.get("rpdo_t") is not None:     # the frame it named is that set-point's
            assert [v for t, v in rpdo if abs(t - d["rpdo_t"]) < SAME_FRAME_S] == [d["applied"]]
    for ph in r.master["phases"]:
        assert ph["tpdos"] == ph["syncs_seen"] >= co.MIN_EXCHANGES


def test_canopen_no_pdo_while_stopped(canopen_run):
    """The device saw the SYNCs sent while it was STOPPED (and answered none, above)."""
    r = canopen_run
    stopped = [d for d in r.device["syncs"] if d["state"] == cia301.STOPPED]
    assert len(stopped) == r.master["stopped_phase"]["syncs_seen"] >= co.STOPPED_SYNCS
    assert {d["state"] for d in r.device["syncs"]} == {cia301.OPERATIONAL, cia301.STOPPED}
