"""Self-test of the HIL harness (tests/hil/README.md): SocketCAN and vcan work where
the script runs, candump records the bus, results and exit codes come back.

Runs tests/hil/selftest.sh once (in the VM on hosts without SocketCAN) and checks
its artifacts from the host."""
import json
import os
import re

import pytest

import hil
import lcmlog

REPO = hil.REPO
OUT = os.path.join(REPO, "build", "hil", "selftest")
PINGPONG = os.path.join(REPO, "build", "hil", "canpingpong")
HILCTL = os.path.join(REPO, "build", "hil", "hilctl")
PING_COUNT = 20000
LOG_LINE = re.compile(r"^\((\d+\.\d+)\) (\w+) ([0-9A-F]{3})#([0-9A-F]*)$")


@pytest.fixture(scope="module")
def run():
    for b in (PINGPONG, HILCTL):
        assert os.path.isfile(b), "build it first: make %s" % os.path.relpath(b, REPO)
    s = hil.run(os.path.join(hil.HERE, "selftest.sh"), OUT,
                bins=[PINGPONG, HILCTL, "/usr/bin/lcm-logger"], timeout=180)
    print("harness summary:", json.dumps(s))
    return s


def frames():
    out, drops = [], []
    with open(os.path.join(OUT, "candump.log")) as f:
        for line in f:
            line = line.strip()
            m = LOG_LINE.match(line)
            if m:
                out.append((m.group(3), bytes.fromhex(m.group(4))))
                continue
            m = re.match(r"DROPCOUNT: dropped \d+ CAN frames? on '\w+' socket \(total drops (\d+)\)", line)
            if m:
                drops.append(int(m.group(1)))
                continue
            raise AssertionError("unexpected candump line: %r" % line)
    return out, (drops[-1] if drops else 0)


def test_script_ran_and_succeeded(run):
    assert run["rc"] == 0, open(os.path.join(OUT, "console.log")).read()
    assert not run["timed_out"]
    if run["mode"] == "vm":
        # Booted Debian's stock kernel, and said how long that took.
        assert open(os.path.join(OUT, "uname.txt")).read().strip().endswith("-amd64")
        assert run["boot_s"] is not None and 0 < run["boot_s"] < 120


def test_cansend_frames_recorded_in_order(run):
    fr, _ = frames()
    sent = [(f, d) for f, d in fr if f.startswith("12")]
    assert sent == [("12%d" % i, bytes.fromhex("DEADBEEF0%d" % i)) for i in range(10)]


def test_pingpong_moved_every_frame(run):
    txt = open(os.path.join(OUT, "pingpong.txt")).read()
    m = re.search(r"sent=(\d+) received=(\d+) mismatched=(\d+) lost=(\d+) own_echo=(\d+)", txt)
    assert m, txt
    sent, received, mismatched, lost, echo = map(int, m.groups())
    assert (sent, received, mismatched, lost, echo) == (PING_COUNT, PING_COUNT, 0, 0, 0)
    assert "pingpong_rc=0" in txt


def test_candump_accounts_for_every_frame(run):
    """Back-to-back frames overrun the emulated candump; what it kept plus what it
    reports dropped (candump -d) must be exactly what was sent, and what it kept
    must be the frames canpingpong sent, in order, byte for byte."""
    fr, dropped = frames()
    ping = [d for f, d in fr if f == "7F0"]
    assert len(ping) + dropped == PING_COUNT
    assert fr[-1] == ("7FF", bytes.fromhex("E0F0"))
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
    script = tmp_path / "fail.sh"
    script.write_text("echo about to fail\nexit 3\n")
    s = hil.run(str(script), os.path.join(REPO, "build", "hil", "selftest-rc"), timeout=180)
    assert s["rc"] == 3
    assert "about to fail" in open(os.path.join(REPO, "build", "hil", "selftest-rc", "console.log")).read()


def test_hard_timeout_stops_the_run(tmp_path):
    script = tmp_path / "hang.sh"
    script.write_text("sleep 1000\n")
    s = hil.run(str(script), os.path.join(REPO, "build", "hil", "selftest-timeout"), timeout=4)
    assert s["timed_out"] and s["rc"] == 124
    assert s["total_s"] < 20
