"""python-canopen as the master against vsafw (our CiA 402 drive simulator):
identity and PDO mapping read by SDO and compared with the EDS, SDO refusals
with the right abort codes, one node walked through the CiA 402 states with the
library's BaseNode402, CSP targets followed by the position actuals, EMCY and
fault reset, heartbeat and NMT. Spec: CiA 301, CiA 402-2; our profile:
executor/protocol/PROTOCOL.md. The library is the oracle: we did not write it."""
import math
import time

import pytest

from conftest import EDS

COUNTS_PER_RAD = 2 ** 20 / (2 * math.pi)


def node402(network, node_id=2):
    import canopen
    node = canopen.BaseNode402(node_id, str(EDS))
    network.add_node(node)
    return node


def boot(network, node, timeout=3.0):
    """Reset communication and wait for the boot-up message (CiA 301 NMT).
    (NmtMaster.wait_for_bootup misses a boot-up that arrives before it is
    called, as ours does within a millisecond: listen first.)"""
    import threading
    booted = threading.Event()
    node.nmt.add_heartbeat_callback(lambda st: booted.set() if st == 0 else None)
    node.nmt.state = "RESET COMMUNICATION"
    assert booted.wait(timeout), "no boot-up message from node %d" % node.id
    node.sdo[0x1017].raw = 100          # heartbeat every 100 ms (the EDS default is 1 s)
    node.nmt.wait_for_heartbeat(timeout=1.0)


def sync_period(network, node, rpdo1):
    """period(target) -> the position actual of axis 1 in the TPDO1 answering
    the SYNC sent after the target (CSP). (PdoMap.wait_for_reception misses a
    TPDO that arrives before it is called: the callback queues them instead.)"""
    import queue
    got = queue.Queue()
    node.tpdo[1].add_callback(lambda m: got.put(m["Position actual value (axis 1)"].raw))

    def period(target=None):
        while not got.empty():
            got.get_nowait()
        if target is not None:
            rpdo1["Target position (axis 1)"].raw = target
            rpdo1.transmit()
        network.sync.transmit()
        return got.get(timeout=1.0)
    return period


def test_identity_and_mapping_by_sdo_match_the_eds(network, spec, vsafw):
    import canopen
    fw = vsafw(spec)
    node = node402(network)
    boot(network, node)
    assert node.nmt.state == "PRE-OPERATIONAL"
    od = canopen.import_od(str(EDS), node_id=2)
    assert node.sdo[0x1000].raw == od[0x1000].default == 0x00020192   # CiA 402 device
    assert node.sdo[0x1000].raw & 0xFFFF == 402
    assert node.sdo[0x1008].raw == od[0x1008].default                   # segmented upload
    assert node.sdo[0x1018][2].raw == od[0x1018][2].default
    assert node.sdo[0x1018][4].raw == 2                                # serial = node id
    assert node.sdo[0x6502].raw & 0x80 and node.sdo[0x6D02].raw & 0x80  # CSP on both axes
    # the units: 2^20 increments per turn, gear 1:1, feed 2^20 per turn (factor group)
    assert node.sdo[0x608F][1].raw == 2 ** 20 and node.sdo[0x6092][1].raw == 2 ** 20
    node.tpdo.read()
    node.rpdo.read()
    t1, t2, r1, r2 = node.tpdo[1], node.tpdo[2], node.rpdo[1], node.rpdo[2]
    assert t1.enabled and t1.cob_id == 0x182 and t1.trans_type == 1
    assert [v.index for v in t1.map] == [0x6064, 0x6864]
    assert t2.enabled and t2.cob_id == 0x282 and t2.trans_type == 255 and [v.index for v in t2.map] == [0x6041, 0x6841]
    assert r1.enabled and r1.cob_id == 0x202 and r1.trans_type == 1 and [v.index for v in r1.map] == [0x607A, 0x687A]
    assert r2.enabled and [v.index for v in r2.map] == [0x6040, 0x6840]
    assert not node.rpdo[3].enabled and [v.index for v in node.rpdo[3].map] == [0x60B1, 0x68B1]
    fw.stop()


def test_sdo_writes_refused_with_the_right_abort_codes(network, spec, vsafw):
    import canopen
    vsafw(spec, "--sdo-refuse", "2:0x6065:0:0x08000020")
    node = node402(network)
    boot(network, node)
    cases = [((0x6060, None, 1), 0x06090030),        # a mode the drive does not support
             ((0x1000, None, 5), 0x06010002),        # read-only
             ((0x2000, None, 1), 0x06020000),        # no such object
             ((0x6065, None, 100), 0x08000020),      # the injected refusal
             ((0x6092, 1, 1000), 0x06090030)]        # another position unit: refused
    for (idx, sub, val), code in cases:
        with pytest.raises(canopen.SdoAbortedError) as e:
            if idx == 0x2000:   # not in the EDS either: raw download
                node.sdo.download(0x2000, 0, b"\x01")
            else:
                (node.sdo[idx] if sub is None else node.sdo[idx][sub]).raw = val
        assert e.value.code == code, (hex(idx), hex(e.value.code))
    # a mapping change of a valid PDO is refused (CiA 301: disable first)
    with pytest.raises(canopen.SdoAbortedError):
        node.sdo[0x1A00][1].raw = 0x60610008
    # a segmented download is accepted as well as an expedited one
    node.sdo.download(0x1017, 0, (150).to_bytes(2, "little"), force_segment=True)
    assert node.sdo[0x1017].raw == 150


def test_cia402_states_and_csp_with_basenode402(network, spec, vsafw):
    fw = vsafw(spec, "--init", "0.1,0.2,0.3,0.4,-0.5,0.6", "--follow-limit", "1.0")
    node = node402(network)
    boot(network, node)
    node.sdo[0x1017].raw = 100
    node.sdo[0x6060].raw = 8
    node.sdo[0x6860].raw = 8
    node.setup_402_state_machine()          # reads the PDO configuration by SDO (PRE-OPERATIONAL)
    node.nmt.state = "OPERATIONAL"
    node.nmt.wait_for_heartbeat(timeout=2.0)
    assert node.nmt.state == "OPERATIONAL"
    rpdo1 = node.rpdo[1]
    period = sync_period(network, node, rpdo1)

    x0 = period()
    assert abs(x0 - round(0.2 * COUNTS_PER_RAD)) <= 1, x0      # joint 2 starts at 0.2 rad
    assert node.state == "SWITCH ON DISABLED"
    seen = []
    node.tpdo[2].add_callback(lambda m: seen.append(node.state))
    period(x0)   # target = actual before enabling (no jump)
    node.state = "OPERATION ENABLED"
    assert node.state == "OPERATION ENABLED"
    assert "READY TO SWITCH ON" in seen and "SWITCHED ON" in seen, seen
    assert node.op_mode == "CYCLIC SYNCHRONOUS POSITION"
    # CSP: a ramp of 0.5 rad over 100 periods; the actual follows within the lag
    targets, actuals = [], []
    for k in range(1, 101):
        t = x0 + round(k * 0.005 * COUNTS_PER_RAD)
        targets.append(t)
        actuals.append(period(t))
        time.sleep(0.005)
    for _ in range(30):
        actuals.append(period(targets[-1]))
        time.sleep(0.005)
    err_end = abs(actuals[-1] - targets[-1]) / COUNTS_PER_RAD
    lag = max(abs(a - t) for a, t in zip(actuals[10:100], targets[10:100])) / COUNTS_PER_RAD
    print("CSP ramp: final error %.2e rad, largest lag %.3f rad" % (err_end, lag))
    assert err_end < 1e-3
    assert lag < 0.05
    assert actuals[50] > actuals[10] > x0, "the axis moves with the targets"
    # quick stop: with the default option code 2 the drive stops, then Switch on disabled.
    # The command itself (CiA 402 transition 11), not BaseNode402's state setter: an
    # axis already standing passes Quick stop active within a tick, before its
    # statusword PDO (inhibit 10 ms) shows it, and the setter then waits for a state
    # that has gone (its timeout, seen on a loaded host).
    node.controlword = 0x0002
    deadline = time.monotonic() + 2
    while node.state != "SWITCH ON DISABLED" and time.monotonic() < deadline:
        period()
        time.sleep(0.01)
    assert node.state == "SWITCH ON DISABLED"
    fw.stop()
    s = fw.summary("vsafw")
    assert s["states"].split(",")[1] == "SWITCH_ON_DISABLED"
    assert abs(float(s["pos"].split(",")[1]) - (0.2 + 0.5)) < 0.01


def test_emcy_fault_and_fault_reset(network, spec, vsafw):
    fw = vsafw(spec, "--fault-flag", "2:1.5:0.5")
    t0 = time.monotonic()
    node = node402(network)
    boot(network, node)
    node.sdo[0x6060].raw = 8
    node.setup_402_state_machine()
    node.nmt.state = "OPERATIONAL"
    time.sleep(0.05)                 # the statusword TPDO (event) arrives on entering OPERATIONAL
    assert node.state == "SWITCH ON DISABLED"
    node.state = "OPERATION ENABLED"
    assert time.monotonic() - t0 < 1.4, "enabled before the injected fault"
    emcy = node.emcy.wait(0x5000, timeout=3.0)
    assert emcy is not None, "EMCY 0x5000 from the injected fault"
    assert emcy.register & 0x01                                   # generic error bit
    assert emcy.data[0] in (0, 1)                                 # the axis (manufacturer byte 0)
    deadline = time.monotonic() + 1
    while node.state != "FAULT" and time.monotonic() < deadline:
        time.sleep(0.01)
    assert node.state == "FAULT"
    assert node.sdo[0x603F].raw == 0x5000 and node.sdo[0x1001].raw & 0x01
    time.sleep(0.6)                                               # the cause goes away after 0.5 s
    # fault reset of both axes (the injected error faulted both): rising edge of bit 7;
    # BaseNode402 writes axis 1's controlword, the RPDO carries axis 2's beside it
    node.rpdo[2]["Controlword (axis 2)"].raw = 0x0000
    node.controlword = 0x0000
    node.rpdo[2]["Controlword (axis 2)"].raw = 0x0080
    node.controlword = 0x0080
    deadline = time.monotonic() + 1
    while node.state != "SWITCH ON DISABLED" and time.monotonic() < deadline:
        time.sleep(0.01)
    assert node.state == "SWITCH ON DISABLED"
    assert node.sdo[0x603F].raw == 0 and node.sdo[0x683F].raw == 0 and node.sdo[0x1001].raw == 0
    time.sleep(0.05)
    assert any(e.code == 0x0000 for e in node.emcy.log), "error reset EMCY"


def test_heartbeat_and_nmt_loss_seen_by_the_library(network, spec, vsafw):
    vsafw(spec, "--nmt-loss", "2:2.0", "--hb-loss", "3:2.0")
    t0 = time.monotonic()
    n2, n3 = node402(network, 2), node402(network, 3)
    for n in (n2, n3):
        boot(network, n)
    network.nmt.state = "OPERATIONAL"       # broadcast start
    time.sleep(0.3)
    assert n2.nmt.state == "OPERATIONAL" and n3.nmt.state == "OPERATIONAL"
    assert time.monotonic() - t0 < 1.8, "checked before the injected losses"
    time.sleep(2.3 - (time.monotonic() - t0))
    n2.nmt.wait_for_heartbeat(timeout=1.0)
    assert n2.nmt.state == "PRE-OPERATIONAL", "node 2 left OPERATIONAL by itself"
    with pytest.raises(Exception):
        n3.nmt.wait_for_heartbeat(timeout=0.5)                     # node 3's heartbeat is gone
