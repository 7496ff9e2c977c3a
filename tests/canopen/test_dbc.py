"""The DBC (executor/protocol/vsa.dbc, read by cantools) against the EDS
(read by python-canopen) and the bus load computed in C
(executor/canopen/co_busload.c): same identifiers, lengths, units and
transmission kinds, the same worst-case load; and the frames vsafw really
sends decode with the DBC. PROTOCOL.md "PDO plan", "Bus load"."""
import math
import subprocess
import time

import pytest

from conftest import EDS, ROOT, make_bus

DBC = ROOT / "executor" / "protocol" / "vsa.dbc"
TOOL = ROOT / "build" / "obj" / "canopen_tests" / "busload_tool"


@pytest.fixture(scope="module")
def dbc():
    import cantools
    return cantools.database.load_file(str(DBC))


def attr(m, name):
    a = m.dbc.attributes.get(name)
    return a.value if a else None


def dbc_load(db, bitrate=1_000_000):
    """55 + 10 n bits per frame; Cyclic at GenMsgCycleTime, OnChange at most every
    GenMsgDelayTime, NotUsed not counted."""
    bits = 0.0
    for m in db.messages:
        kind = attr(m, "GenMsgSendType")
        if kind == "Cyclic":
            bits += (55 + 10 * m.length) * 1000.0 / m.cycle_time
        elif kind == "OnChange":
            bits += (55 + 10 * m.length) * 1000.0 / attr(m, "GenMsgDelayTime")
        else:
            assert kind == "NotUsed", (m.name, kind)
    return bits / bitrate


def c_load(*args):
    out = subprocess.run([str(TOOL), *map(str, args)], capture_output=True, text=True, check=True).stdout.split()
    return float(out[0]), int(out[1])


def test_dbc_load_equals_the_c_figure_and_stays_under_60_percent(dbc):
    load = dbc_load(dbc)
    c, max_rate = c_load(3, 2, 500, 0, 0)
    print("worst-case bus load at 500 Hz: DBC %.4f, C %.4f; highest rate at 60 %%: %d Hz" % (load, c, max_rate))
    assert c == pytest.approx(load, rel=1e-12)
    assert load <= 0.60
    assert max_rate >= 500
    # the choices the plan rejects at 500 Hz, and the rate each allows (PROTOCOL.md)
    assert c_load(3, 2, 500, 1, 0)[0] > 0.60 and c_load(3, 2, 250, 1, 0)[0] <= 0.60   # velocity offset
    assert c_load(3, 2, 500, 0, 1)[0] > 0.60                                            # statusword every SYNC
    assert c_load(6, 1, 500, 0, 0)[0] > 0.60                                            # six single-axis drives


def test_dbc_identifiers_and_layout_follow_the_eds(dbc):
    import canopen
    for n in (1, 2, 3):
        od = canopen.import_od(str(EDS), node_id=n)
        for name, comm, mapping in (("TPDO1", 0x1800, 0x1A00), ("TPDO2", 0x1801, 0x1A01),
                                    ("RPDO1", 0x1400, 0x1600), ("RPDO2", 0x1401, 0x1601), ("RPDO3", 0x1402, 0x1602)):
            m = dbc.get_message_by_name("%s_D%d" % (name, n))
            assert m.frame_id == od[comm][1].default & 0x7FF, name
            nobj = od[mapping][0].default
            bits = sum(od[mapping][k].default & 0xFF for k in range(1, nobj + 1))
            assert m.length * 8 == bits, name
            tt = od[comm][2].default
            kind = attr(m, "GenMsgSendType")
            if od[comm][1].default & 0x80000000:
                assert kind == "NotUsed", name
            elif tt <= 240:
                assert kind == "Cyclic" and m.cycle_time == 2, name
            else:
                assert kind == "OnChange", name
                if comm >= 0x1800:
                    assert attr(m, "GenMsgDelayTime") * 10 == od[comm][3].default, name   # inhibit, 100 us units
        assert dbc.get_message_by_name("EMCY_D%d" % n).frame_id == od[0x1014].default
    # positions in counts of 2^-20 turn, shown in rad
    s = dbc.get_message_by_name("TPDO1_D1").get_signal_by_name("position_actual_1")
    assert s.is_signed and s.length == 32 and s.scale == pytest.approx(2 * math.pi / 2 ** 20, rel=1e-15)


def test_vsafw_traffic_decodes_with_the_dbc(dbc, spec, vsafw, network):
    """Drive 2 started and synced by python-canopen: every frame on the bus with an
    ID the DBC names decodes, and the TPDO1 positions are vsafw's --init in rad."""
    import can
    vsafw(spec, "--init", "0.5,-1.25,7.0,0,0.25,0")
    frames = []

    class Recorder(can.Listener):
        def on_message_received(self, msg):
            frames.append((msg.arbitration_id, bytes(msg.data)))
    network.notifier.add_listener(Recorder())
    network.nmt.state = "RESET COMMUNICATION"
    time.sleep(0.3)
    for n in (1, 2, 3):
        network.send_message(0x600 + n, bytes([0x2B, 0x17, 0x10, 0, 100, 0, 0, 0]))   # 0x1017 = 100 ms
    time.sleep(0.1)
    network.nmt.state = "OPERATIONAL"
    time.sleep(0.1)
    for _ in range(20):
        network.sync.transmit()
        time.sleep(0.01)
    time.sleep(0.2)
    known = {m.frame_id: m for m in dbc.messages}
    seen = set()
    for fid, data in frames:
        if fid in known:
            d = known[fid].decode(data)
            seen.add(known[fid].name)
            if known[fid].name == "TPDO1_D3":
                assert d["position_actual_1"] == pytest.approx(7.0, abs=1e-5)
                assert d["position_actual_2"] == pytest.approx(0.0, abs=1e-5)
            if known[fid].name == "TPDO1_D2":
                assert d["position_actual_1"] == pytest.approx(-1.25, abs=1e-5)
    assert {"TPDO1_D1", "TPDO1_D2", "TPDO1_D3", "TPDO2_D1", "HB_D1", "HB_D2", "HB_D3"} <= seen, seen


def test_vsaexec_bus_load_is_the_dbc_figure(dbc):
    """`vsaexec --bus-load` prints the worst-case load of the plan it runs (co_busload):
    the DBC's figure at the default 500 Hz."""
    import re
    from conftest import BIN
    out = subprocess.run([str(BIN / "vsaexec"), "--bus-load"], capture_output=True, text=True, check=True).stdout
    m = re.search(r"total (\d+) bit/s = ([\d.]+) %; highest command rate at 60 %: (\d+) Hz", out)
    assert m, out
    assert int(m.group(1)) == round(dbc_load(dbc) * 1_000_000)
    assert float(m.group(2)) == pytest.approx(100 * dbc_load(dbc), abs=0.005)
    assert int(m.group(3)) == c_load(3, 2, 500, 0, 0)[1]
