"""The user-space loopback CAN transport (executor/can/can_loop.c) and vsacan:
every other node receives each frame, the sender does not, error frames pass,
and the frame format is Linux's struct can_frame. Spec: SYSTEM.md "Virtual CAN
loopback" (user-space loopback for fast unit tests)."""
import subprocess
import time

from conftest import CAN_ERR_FLAG, VSACAN, LoopNode, new_bus


def test_frames_reach_every_other_node_but_not_the_sender():
    bus = new_bus()
    a, b, c = LoopNode(bus), LoopNode(bus), LoopNode(bus)
    try:
        a.send(0x123, b"\x01\x02")
        assert b.recv() == (0x123, b"\x01\x02")
        assert c.recv() == (0x123, b"\x01\x02")
        assert a.recv(0.1) is None
    finally:
        for n in (a, b, c):
            n.close()


def test_vsacan_dump_and_send_in_candump_format():
    bus = new_bus()
    dump = subprocess.Popen([str(VSACAN), "dump", "loop:" + bus, "--count", "3", "--duration", "10"],
                            stdout=subprocess.PIPE, text=True)
    node = LoopNode(bus)
    try:
        time.sleep(0.3)
        node.send(0x181, bytes(range(8)))
        node.send(0x080, b"\x05\x15")
        node.send(CAN_ERR_FLAG | 0x40, bytes(8))  # an error frame (bus-off class)
        out, _ = dump.communicate(timeout=10)
    finally:
        node.close()
    lines = out.splitlines()
    assert len(lines) == 3
    assert lines[0].endswith("loop:%s 181#0001020304050607" % bus)
    assert lines[1].endswith(" 080#0515")
    assert lines[2].endswith(" 20000040#0000000000000000")
    assert lines[0].startswith("(") and ") " in lines[0]
    # and vsacan send reaches a node
    node = LoopNode(bus)
    try:
        subprocess.run([str(VSACAN), "send", "loop:" + bus, "701#0203"], check=True, timeout=10)
        assert node.recv(2.0) == (0x701, b"\x02\x03")
    finally:
        node.close()


def test_vsacan_rejects_bad_frames_and_specs():
    r = subprocess.run([str(VSACAN), "send", "loop:x", "12#00"], capture_output=True, text=True)
    assert r.returncode == 2
    r = subprocess.run([str(VSACAN), "send", "loop:bad/name", "123#00"], capture_output=True, text=True)
    assert r.returncode == 1 and "only [A-Za-z0-9_.-]" in r.stderr
