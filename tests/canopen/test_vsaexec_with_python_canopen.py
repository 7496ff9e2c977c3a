"""python-canopen (an independent CANopen stack we did not write) against vsaexec,
our master.

1. A run against vsafw, the bus recorded by vsacan dump (at SCHED_FIFO where
   permitted) and judged by the library: every NMT, SYNC and heartbeat frame of
   vsaexec is what the library sends for the same service, every SDO request one
   the library's SDO server takes, every RPDO decodes with the mapping the
   library reads back from the drives by SDO after the run, every controlword
   one the library's CiA 402 knows.
2. The library as the drives: three LocalNodes on the EDS, served live by the
   library's SDO server with the EDS's limits, are configured and started by
   vsaexec: every SDO write targets an object the EDS has, with its access type,
   size and a value its limits allow, and reads back as written; node 3's EMCY
   and its heartbeat loss are named by vsaexec.

The judgement of the SDO configuration is live (2): a recorder on the loop bus
can lose frames of the start's SDO bursts (a loop-bus node's queue holds 10
frames), a live server cannot without vsaexec noticing. Spec: CiA 301,
CiA 402-2; PROTOCOL.md "Start-up". The bus comes from VSA_CAN_BUS
(busfactory.py): loop:NAME here, vcan0 in the VM."""
import math
import os
import re
import struct
import subprocess
import sys
import threading
import time

import pytest

from conftest import BIN, EDS, ROOT, Proc, make_bus
import hilcheck  # tests/hil, put on the path by conftest: the candump log reader

sys.path.insert(0, str(ROOT / "tests" / "runtime"))   # paths (the test tables), margins
from margins import STALL_MARGINS  # noqa: E402

VSAEXEC = BIN / "vsaexec"
MASTER_IDS = {0x000, 0x080} | {b + n for b in (0x200, 0x300, 0x400, 0x600) for n in (1, 2, 3)} | {0x77F}


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    import paths
    d = tmp_path_factory.mktemp("co_tables")
    paths.write_csv(str(d / "nominal.csv"), "nominal")
    subprocess.run([str(ROOT / "build" / "obj" / "runtime_tests" / "mktable"), str(d / "nominal.csv"),
                    str(d / "nominal.bin")], check=True, capture_output=True)
    return d / "nominal.bin"


class Recorder:
    """Every frame on the bus, recorded by vsacan dump (candump -L format)."""

    def __init__(self, spec):
        import shutil
        import tempfile
        # in memory where there is a tmpfs: a write to a disk file can stall the recorder
        self.f = tempfile.TemporaryFile(mode="w+", dir="/dev/shm" if os.path.isdir("/dev/shm") else None)
        cmd = [str(BIN / "vsacan"), "dump", spec]
        if shutil.which("chrt") and subprocess.run(["chrt", "-f", "60", "true"], capture_output=True).returncode == 0:
            cmd = ["chrt", "-f", "60"] + cmd
        self.e = tempfile.TemporaryFile(mode="w+")
        self.p = subprocess.Popen(cmd, stdout=self.f, stderr=self.e, text=True)
        time.sleep(0.2)

    def slot(self):
        """The recorder's slot on a loop bus (vsacan dump says it on stderr), or None."""
        self.e.seek(0)
        m = re.search(r"slot (\d+)", self.e.read())
        return int(m.group(1)) if m else None

    def stop(self):
        time.sleep(0.1)
        self.p.terminate()
        self.p.wait(timeout=10)
        self.f.seek(0)
        frames, _dropped = hilcheck.parse_candump(self.f.read(), "vsacan dump")
        return [f for f in frames if f.cob <= 0x7FF]   # the 11-bit CANopen frames: no extended, no error frames


def vsaexec(spec, table, *args):
    # margins against host stalls (tests/runtime/margins.py): these checks are about the
    # frames, not the watchdogs
    return Proc([VSAEXEC, "--table", table, "--can", spec, "--lcm", "none", "--no-rt", *STALL_MARGINS, *args])


def test_every_frame_vsaexec_sends_is_valid_for_python_canopen(spec, vsafw, network, table):
    import canopen
    from canopen.nmt import NMT_STATES, NmtMaster
    from canopen.profiles.p402 import State402
    rec = Recorder(spec)
    fw = vsafw(spec)
    ex = vsaexec(spec, table, "--period", "0.5", "--cycles", "1")
    out, err = ex.p.communicate(timeout=60)
    assert ex.p.returncode == 0, out + err
    frames = rec.stop()   # in the order the bus delivered them
    mine = [f for f in frames if f[1] in MASTER_IDS]
    # On the loop bus a node's queue holds 10 frames: when the recorder falls that
    # far behind (its CPU taken from it: the machine is shared) the executor cannot
    # hand it a frame and counts it for the recorder's slot (peer_lost_slots). The
    # recording is then short by that many of the executor's frames, and a check of
    # one particular frame on it holds only when none was lost.
    slots = hilcheck.parse_summary(out + err, "vsaexec")["peer_lost_slots"]
    per_slot = dict(map(int, kv.split(":")) for kv in slots.split(",")) if slots != "none" else {}
    lost = per_slot.get(rec.slot(), 0)
    if lost:
        print("recording: the executor lost %d of its frames for the recorder (its queue full)" % lost)
    assert not [f for f in frames if f[1] == 0x0FF], "the master sends no EMCY"

    # NMT and SYNC: byte for byte what the library sends for the same service
    lib = []

    class Capture(canopen.Network):
        def send_message(self, can_id, data, remote=False):
            lib.append((can_id, bytes(data)))
    cap = Capture()
    nmts = [(fid, data) for _t, fid, data in mine if fid == 0x000]
    for fid, data in nmts:
        assert len(data) == 2 and data[0] in canopen.nmt.COMMAND_TO_STATE and data[1] in (1, 2, 3), data.hex()
        m = NmtMaster(data[1])
        m.network = cap
        m.send_command(data[0])
        assert lib[-1] == (0, data)
    cmds = {d[0] for _f, d in nmts}
    assert cmds <= {0x82, 0x01, 0x80}, "reset communication, start (and at exit, pre-operational)"
    assert {0x82, 0x01} <= cmds or lost > 0, "no reset communication or start on the recording"
    cap.sync.transmit()
    syncs = [(fid, data) for _t, fid, data in mine if fid == 0x080]
    assert syncs and all(x == lib[-1] for x in syncs), "SYNC as the library's: no counter"
    # our heartbeat: a state the library knows, every 100 ms (plus one at each node's start)
    hb = [(t, data) for t, fid, data in mine if fid == 0x77F]
    watch = NmtMaster(127)
    for _t, data in hb:
        assert len(data) == 1
        watch.on_heartbeat(0x77F, data, 0)
        assert watch.state in NMT_STATES.values()
    assert hb[0][1] == b"\x00" or lost > 0, "the master's boot-up"
    op = [t for t, data in hb if data == b"\x05"]
    gaps = [b - a for a, b in zip(op, op[1:])]
    assert len(op) >= 10 and sorted(gaps)[len(gaps) // 2] == pytest.approx(0.1, abs=0.02)

    # SDO: each recorded request through the library's SDO server on the EDS (object,
    # access, size; test 2 also checks values and read-backs live)
    answers = []
    shadow = {}
    for n in (1, 2, 3):
        sh = canopen.LocalNode(n, str(EDS))
        sh.associate_network(canopen.Network())     # a network without a bus: the shadow is off the bus
        sh.nmt.start_heartbeat = lambda ms: None    # and sends no heartbeat of its own
        sh.sdo.send_response = lambda resp: answers.append(bytes(resp))
        shadow[n] = sh
    reqs = [(fid, data) for _t, fid, data in mine if 0x601 <= fid <= 0x603]
    for fid, data in reqs:
        assert len(data) == 8
        shadow[fid - 0x600].sdo.on_request(fid, data, 0)
    aborts = [a for a in answers if a[0] == 0x80]
    assert not aborts, ["0x%04X:%02X abort 0x%08X" % struct.unpack("<xHBI", a) for a in aborts]
    # 68 steps per node: 65 writes and their reads, 3 checked reads (and any retry);
    # the recording holds every request but those lost for the recorder
    print("SDO: %d requests on the recording (the executor lost %d frames for the recorder: its queue full), every "
          "one taken by python-canopen's server" % (len(reqs), lost))
    assert len(reqs) + lost >= 3 * 133, "SDO requests missing from the recording, more than the executor lost for it"

    # PDOs: decoded with the mapping the library reads from each drive after the run
    # (vsafw still holds vsaexec's configuration, PRE-OPERATIONAL)
    maps = {}
    for n in (1, 2, 3):
        node = canopen.RemoteNode(n, str(EDS))
        network.add_node(node)
        node.rpdo.read()
        maps[n] = [m for m in node.rpdo.values() if m.enabled]
        assert sorted(m.cob_id for m in maps[n]) == [0x200 + n, 0x300 + n]
    fw.stop()
    # vsaexec's NMT at exit: sent to every drive (on the recording), and taken. Its
    # shutdown is a burst (per drive an RPDO1 and the NMT command), and a drive
    # simulator 10 frames behind on the loop bus loses what comes next, counted for
    # its slot: only then may a drive have missed it.
    fs = fw.summary("vsafw")
    lost_fw = per_slot.get(int(fs["slot"]), 0) if "slot" in fs else 0
    preop = {d[1] for _f, d in nmts if d[0] == 0x80}
    assert preop == {1, 2, 3} or lost > 0, "vsaexec's NMT pre-operational at exit to nodes %s only" % sorted(preop)
    assert fs["nmt"] == "PRE-OPERATIONAL,PRE-OPERATIONAL,PRE-OPERATIONAL" or lost_fw > 0, \
        "a drive missed vsaexec's NMT at exit (nmt %s), though the executor lost no frame for it" % fs["nmt"]
    if lost_fw:
        print("NMT at exit: drives %s; the executor lost %d frames for the drive simulator" % (fs["nmt"], lost_fw))
    cws, n_pdo = set(), 0
    for _t, fid, data in mine:
        if not (0x201 <= fid <= 0x203 or 0x301 <= fid <= 0x303 or 0x401 <= fid <= 0x403):
            continue
        m = [m for m in maps[fid & 0x7F] if m.cob_id == fid]
        assert len(m) == 1, "an RPDO the drive is configured to receive: 0x%03X" % fid
        m = m[0]
        assert len(data) * 8 == sum(len(v.od) for v in m.map)
        m.on_message(fid, data, 0)
        vals = [v.raw for v in m.map]
        if 0x301 <= fid <= 0x303:
            cws |= set(vals)
        n_pdo += 1
    assert cws <= set(State402.CW_CODE_COMMANDS), "controlwords the library's CiA 402 knows: %r" % cws
    assert {0x06, 0x07, 0x0F} <= cws
    print("PDO: %d RPDOs decoded by the library with the mappings it read from the drives; controlwords %s"
          % (n_pdo, sorted(hex(c) for c in cws)))
    assert n_pdo > 1000


def local_drive(network, n):
    """python-canopen's LocalNode on the EDS as node n: the library's SDO server
    (objects, access, sizes) with the EDS's limits, its NMT slave (a reset sends
    the boot-up), heartbeat producer (0x1017) and EMCY producer. Returns the node
    and the lists of its writes and aborts."""
    import canopen
    from canopen.objectdictionary import datatypes
    local = canopen.LocalNode(n, str(EDS))
    network.add_node(local)
    writes, aborts = [], []

    def limits(index, subindex, od, data):
        if od.data_type in datatypes.INTEGER_TYPES:
            v = od.decode_raw(data)
            writes.append((index, subindex, v, od))
            if od.min is not None and v < od.min:
                raise canopen.SdoAbortedError(0x06090032)
            if od.max is not None and v > od.max:
                raise canopen.SdoAbortedError(0x06090031)
    local.add_write_callback(limits)
    orig_abort = local.sdo.abort
    local.sdo.abort = lambda code=0x08000000: (aborts.append((local.sdo._index, local.sdo._subindex, code)),
                                                orig_abort(code))[1]

    def on_nmt(can_id, data, ts):   # the library's slave takes the state; a reset sends the boot-up
        cs, node = data[0], data[1]
        if node in (0, n) and cs in (0x81, 0x82):
            local.nmt.send_command(cs)
            local.nmt.send_command(0x80)   # INITIALISING -> PRE-OPERATIONAL, heartbeat (0x1017)
    network.subscribe(0, on_nmt)
    return local, writes, aborts


def test_python_canopen_localnodes_are_configured_started_and_watched(spec, network, table):
    """Nodes 1, 2, 3 are python-canopen LocalNodes (no CiA 402 motion: vsaexec waits for a
    START that does not come); vsaexec configures and starts them, node 3's EMCY and the
    loss of its heartbeat are named."""
    import canopen
    drives = {n: local_drive(network, n) for n in (1, 2, 3)}
    local = drives[3][0]
    ex = vsaexec(spec, table, "--wait-start", "--duration", "4")
    t0 = time.monotonic()
    while any(d[0].nmt.state != "OPERATIONAL" for d in drives.values()) and time.monotonic() - t0 < 5:
        time.sleep(0.02)
    assert all(d[0].nmt.state == "OPERATIONAL" for d in drives.values()), "vsaexec started the library's nodes"
    time.sleep(0.5)
    local.emcy.send(0x4210, 0x09)                     # temperature, error register generic|temperature
    time.sleep(0.5)
    local.nmt.stop_heartbeat()
    out, err = ex.p.communicate(timeout=30)
    assert "3 drives configured (68 objects each, written and read back) and OPERATIONAL" in err, err
    od = canopen.import_od(str(EDS), node_id=1)
    for n, (node, writes, aborts) in drives.items():
        assert not aborts, (n, aborts)
        assert len(writes) == 65, (n, len(writes))
        for index, sub, v, var in writes:   # the library's server took them: in the EDS, writable, of its size
            assert var.writable and var.access_type in ("rw", "wo", "rww", "rwr"), (hex(index), sub)
            assert var.min is None or v >= var.min
            assert var.max is None or v <= var.max
        assert node.sdo[0x6060].raw == 8 and node.sdo[0x6860].raw == 8
        assert node.sdo[0x1016][1].raw == (127 << 16) | 400
        assert node.sdo[0x60C2][1].raw == 2 and node.sdo[0x60C2][2].raw == -3
        assert node.sdo[0x1400][1].raw == 0x200 + n and node.sdo[0x1800][1].raw == 0x180 + n
        assert node.sdo[0x1402][1].raw & 0x80000000, "no velocity offset at 500 Hz"
        assert node.sdo[0x6092][1].raw == 2 ** 20 and node.sdo[0x6091][1].raw == 1
    assert len({(i, s) for i, s, _v, _o in drives[1][1]}) == 57, "every entry the start sequence writes"
    assert od[0x6065].max is None and od[0x605E].max == 2, "(the EDS has the limits the check applies)"
    print("python-canopen's servers took all %d writes of each node; every value within the EDS" % len(drives[1][1]))
    assert "node 3 (joint 3): EMCY 0x4210 TEMPERATURE_DEVICE, error register 0x09 GENERIC|TEMPERATURE" in err
    assert "node 3 (joint 3): heartbeat lost" in err
    ex.out, ex.err = out, err
    s = ex.summary("vsaexec")
    assert s["end"] == "duration_not_run"
    assert s["nodes"].split(",")[2].startswith("3:OPERATIONAL:0x4210:0x18"), s["nodes"]   # NODE_F_EMCY|HEARTBEAT
