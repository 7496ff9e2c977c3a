"""The user-space loopback CAN transport (executor/can/can_loop.c) and vsacan:
every other node receives each frame, the sender does not, error frames pass,
and the frame format is Linux's struct can_frame; the own echo the CANopen
master numbers its feedback by (VSA_CAN_OWN_ECHO: flagged, first, filtered,
its loss counted). Spec: SYSTEM.md "Virtual CAN loopback" (user-space loopback
for fast unit tests); executor/can/can_transport.h. (SocketCAN's
CAN_RAW_RECV_OWN_MSGS is exercised on vcan0 by tests/hil.)"""
import subprocess
import threading
import time

from conftest import BUILD, CAN_ERR_FLAG, VSACAN, LoopNode, new_bus

ECHO_TOOL = BUILD / "obj" / "runtime_tests" / "echo_tool"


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
        node.send(0x080, b"")
        node.send(CAN_ERR_FLAG | 0x40, bytes(8))  # an error frame (bus-off class)
        out, _ = dump.communicate(timeout=10)
    finally:
        node.close()
    lines = out.splitlines()
    assert len(lines) == 3
    assert lines[0].endswith("loop:%s 181#0001020304050607" % bus)
    assert lines[1].endswith(" 080#")
    assert lines[2].endswith(" 20000040#0000000000000000")
    assert lines[0].startswith("(") and ") " in lines[0]
    # and vsacan send reaches a node
    node = LoopNode(bus)
    try:
        subprocess.run([str(VSACAN), "send", "loop:" + bus, "701#05"], check=True, timeout=10)
        assert node.recv(2.0) == (0x701, b"\x05")
    finally:
        node.close()


def test_vsacan_rejects_bad_frames_and_specs():
    r = subprocess.run([str(VSACAN), "send", "loop:x", "12#00"], capture_output=True, text=True)
    assert r.returncode == 2
    r = subprocess.run([str(VSACAN), "send", "loop:bad/name", "123#00"], capture_output=True, text=True)
    assert r.returncode == 1 and "only [A-Za-z0-9_.-]" in r.stderr


def test_own_echo_is_flagged_comes_before_any_reaction_and_follows_the_filters():
    """A peer answers every SYNC at once with a TPDO1: the sender sees its own SYNC
    (flagged own) before the answer, every time; its 0x301 frame, outside its
    filters, is not echoed but reaches the peer."""
    bus = new_bus()
    peer = LoopNode(bus)
    seen, stop = [], threading.Event()

    def answer():
        while not stop.is_set():
            f = peer.recv(0.05)
            if f:
                seen.append(f[0])
                if f[0] == 0x080:
                    peer.send(0x181, bytes(8))
    th = threading.Thread(target=answer)
    th.start()
    try:
        time.sleep(0.1)
        out = subprocess.run([str(ECHO_TOOL), "loop:" + bus, "order", "20"], capture_output=True, text=True,
                             timeout=60, check=True).stdout
    finally:
        stop.set()
        th.join()
        peer.close()
    periods = [p.strip().splitlines() for p in out.split("--") if p.strip()]
    assert len(periods) == 20
    assert all(p == ["own 080", "peer 181"] for p in periods), periods
    assert seen.count(0x080) == 20 and seen.count(0x301) == 20


def test_every_echo_arrives_or_is_counted_lost():
    """300 SYNCs sent without reading: each echo is received or counted as lost,
    none vanishes unseen. (Linux exempts a datagram socket sending to itself from
    the net.unix.max_dgram_qlen limit, so here none is lost; the count is for
    kernels that are not.)"""
    out = subprocess.run([str(ECHO_TOOL), "loop:" + new_bus(), "flood", "300"], capture_output=True, text=True,
                         timeout=60, check=True).stdout
    lost, own = (int(kv.split("=")[1]) for kv in out.split())
    print("flood of 300 SYNCs: %d echoes received, %d lost" % (own, lost))
    assert lost + own == 300 and own > 0, out
