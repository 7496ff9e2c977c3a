"""python-canopen (an independent CANopen stack we did not write) against vsaexec,
our master: every NMT, SYNC, SDO, PDO and heartbeat frame vsaexec sends is valid
for the library (built the same way by the library, or accepted by the library's
own SDO server, PDO maps and NMT state machine), and every SDO write targets an
object the EDS has, with its access type, size and a value its limits allow. The
bus is recorded by vsacan dump at SCHED_FIFO where permitted (a Python listener
on the loop bus lost frames of the start's SDO bursts: a loop-bus node's queue
holds 10 frames) and the recording is judged by the library. Then
the library as a device on the bus: a LocalNode from the EDS is node 3, served
by the library's SDO server; vsaexec configures and starts it, and names its
EMCY and its heartbeat loss. Spec: CiA 301, CiA 402-2; PROTOCOL.md "Start-up".
The bus comes from VSA_CAN_BUS (busfactory.py): loop:NAME here, vcan0 in the VM."""
import math
import os
import struct
import subprocess
import sys
import threading
import time

import pytest

from conftest import BIN, EDS, ROOT, Proc, make_bus

VSAEXEC = BIN / "vsaexec"
MASTER_IDS = {0x000, 0x080} | {b + n for b in (0x200, 0x300, 0x400, 0x600) for n in (1, 2, 3)} | {0x77F}


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    sys.path.insert(0, str(ROOT / "tests" / "runtime"))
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
        self.f = tempfile.TemporaryFile(mode="w+")
        cmd = [str(BIN / "vsacan"), "dump", spec]
        if shutil.which("chrt") and subprocess.run(["chrt", "-f", "60", "true"], capture_output=True).returncode == 0:
            cmd = ["chrt", "-f", "60"] + cmd
        self.p = subprocess.Popen(cmd, stdout=self.f, text=True)
        time.sleep(0.2)

    def stop(self):
        time.sleep(0.1)
        self.p.terminate()
        self.p.wait(timeout=10)
        self.f.seek(0)
        out = []
        for line in self.f.read().splitlines():
            t, _iface, frame = line.split()
            fid, data = frame.split("#")
            if len(fid) == 3:
                out.append((float(t.strip("()")), int(fid, 16), bytes.fromhex(data)))
        return out


def vsaexec(spec, table, *args):
    return Proc([VSAEXEC, "--table", table, "--can", spec, "--lcm", "none", "--no-rt", "--watchdog-ms", "400",
                 "--drive-timeout-ms", "400", "--follow-window", "1.0", *args])


def test_every_frame_vsaexec_sends_is_valid_for_python_canopen(spec, vsafw, table):
    import canopen
    from canopen.nmt import NMT_STATES, NmtMaster
    from canopen.objectdictionary import datatypes
    from canopen.profiles.p402 import State402
    rec = Recorder(spec)
    fw = vsafw(spec)
    ex = vsaexec(spec, table, "--period", "0.5", "--cycles", "1")
    out, err = ex.p.communicate(timeout=60)
    assert ex.p.returncode == 0, out + err
    time.sleep(0.1)
    fw.stop()
    frames = rec.stop()   # in the order the bus delivered them
    mine = [f for f in frames if f[1] in MASTER_IDS]
    assert not [f for f in frames if f[1] == 0x0FF], "the master sends no EMCY"

    # NMT and SYNC: byte for byte what the library sends for the same service
    lib = []

    class Capture(canopen.Network):
        def send_message(self, can_id, data, remote=False):
            lib.append((can_id, bytes(data)))
    cap = Capture()
    for _t, fid, data in mine:
        if fid == 0x000:
            assert len(data) == 2 and data[0] in canopen.nmt.COMMAND_TO_STATE and data[1] in (1, 2, 3), data.hex()
            m = NmtMaster(data[1])
            m.network = cap
            m.send_command(data[0])
            assert lib[-1] == (0, data)
    cap.sync.transmit()
    assert all((fid, data) == lib[-1] for _t, fid, data in mine if fid == 0x080), "SYNC as the library's: no counter"
    # our heartbeat: a state the library knows, every 100 ms (plus one at each node's start)
    hb = [(t, data) for t, fid, data in mine if fid == 0x77F]
    watch = NmtMaster(127)
    for _t, data in hb:
        assert len(data) == 1
        watch.on_heartbeat(0x77F, data, 0)
        assert watch.state in NMT_STATES.values()
    assert hb[0][1] == b"\x00", "the master's boot-up"
    op = [t for t, data in hb if data == b"\x05"]
    gaps = [b - a for a, b in zip(op, op[1:])]
    assert len(op) >= 10 and sorted(gaps)[len(gaps) // 2] == pytest.approx(0.1, abs=0.02)

    # SDO: every request through a shadow of each drive, the library's SDO server on the
    # EDS (object, access, size) plus the EDS limits; its answers must equal vsafw's
    shadows, answers = {}, {}
    writes = []
    for n in (1, 2, 3):
        sh = canopen.LocalNode(n, str(EDS))
        sh.associate_network(canopen.Network())     # a network without a bus: the shadow is off the bus
        sh.nmt.start_heartbeat = lambda ms: None    # and sends no heartbeat of its own
        answers[n] = []
        sh.sdo.send_response = (lambda n_: lambda resp: answers[n_].append(bytes(resp)))(n)

        def limits(index, subindex, od, data, n_=n):
            if od.data_type in datatypes.INTEGER_TYPES:
                v = od.decode_raw(data)
                writes.append((n_, index, subindex, v))
                if od.min is not None and v < od.min:
                    raise canopen.SdoAbortedError(0x06090032)
                if od.max is not None and v > od.max:
                    raise canopen.SdoAbortedError(0x06090031)
        sh.add_write_callback(limits)
        shadows[n] = sh
    # each request with vsafw's answer to it, matched by kind and object: on the loop bus a
    # receiver may see the master's next request before the answer that prompted it; no
    # answer: vsafw missed the request, and vsaexec sent it again after its SDO timeout
    def key(d, request):
        kind = {0x20: "w", 0x40: "r"}.get(d[0] & 0xE0) if request else {0x60: "w", 0x40: "r"}.get(d[0] & 0xE0)
        return kind, d[1] | d[2] << 8, d[3]
    pairs = {}
    for n in (1, 2, 3):
        reqs = [d for _t, fid, d in frames if fid == 0x600 + n]
        ans = [d for _t, fid, d in frames if fid == 0x580 + n]
        assert all(len(d) == 8 for d in reqs + ans)
        pairs[n], j = [], 0
        for r in reqs:
            if j < len(ans) and key(ans[j], False) == key(r, True):
                pairs[n].append((r, ans[j]))
                j += 1
            else:
                pairs[n].append((r, None))
        assert j == len(ans), "every answer of vsafw belongs to a request"
    for n in (1, 2, 3):
        for req, fw_answer in pairs[n]:
            shadows[n].sdo.on_request(0x600 + n, req, 0)
            if fw_answer is not None:
                assert answers[n][-1] == fw_answer, "the library's server answers as vsafw does"
        aborts = [a for a in answers[n] if a[0] == 0x80]
        assert not aborts, ["0x%04X:%02X abort 0x%08X" % struct.unpack("<xHBI", a) for a in aborts]
    resent = sum(1 for n in (1, 2, 3) for _r, a in pairs[n] if a is None)
    print("SDO: %d requests to each drive, %d writes; every one accepted by python-canopen's server "
          "(%d sent again)" % (len(pairs[1]), len(writes) // 3, resent))
    distinct = {(n, i, s) for n, i, s, _v in writes}
    assert len(distinct) == 3 * 57, "every entry the start sequence writes (co_master.c build_steps)"
    assert sum(len(pairs[n]) for n in (1, 2, 3)) - resent == 3 * 133
    od = canopen.import_od(str(EDS), node_id=1)
    for n, index, sub, v in writes:
        var = od[index] if isinstance(od[index], canopen.objectdictionary.ODVariable) else od[index][sub]
        assert var.writable and var.access_type in ("rw", "wo", "rww", "rwr"), (hex(index), sub)

    # PDOs: decoded with the mapping each shadow holds after vsaexec's configuration
    cws = set()
    for n in (1, 2, 3):
        shadows[n].rpdo.read()
    n_pdo = 0
    for _t, fid, data in mine:
        if not (0x201 <= fid <= 0x203 or 0x301 <= fid <= 0x303 or 0x401 <= fid <= 0x403):
            continue
        maps = [m for m in shadows[fid & 0x7F].rpdo.values() if m.enabled and m.cob_id == fid]
        assert len(maps) == 1, "an RPDO the drive is configured to receive: 0x%03X" % fid
        m = maps[0]
        assert len(data) * 8 == sum(len(v.od) for v in m.map)
        m.on_message(fid, data, 0)
        vals = [v.raw for v in m.map]
        if 0x301 <= fid <= 0x303:
            cws |= set(vals)
        n_pdo += 1
    assert cws <= set(State402.CW_CODE_COMMANDS), "controlwords the library's CiA 402 knows: %r" % cws
    assert {0x06, 0x07, 0x0F} <= cws
    assert not [f for f in mine if 0x401 <= f[1] <= 0x403], "no velocity offset at 500 Hz"
    print("PDO: %d RPDOs decoded by the library with the configured maps; controlwords %s"
          % (n_pdo, sorted(hex(c) for c in cws)))
    assert n_pdo > 1000


def test_python_canopen_localnode_is_configured_started_and_watched(spec, vsafw, network, table):
    """Node 3 is python-canopen's LocalNode on the EDS (the library's SDO server, NMT
    slave, heartbeat producer and EMCY producer); vsafw simulates nodes 1 and 2."""
    import canopen
    local = canopen.LocalNode(3, str(EDS))
    network.add_node(local)
    aborts = []
    orig_abort = local.sdo.abort
    local.sdo.abort = lambda code=0x08000000: (aborts.append((local.sdo._index, local.sdo._subindex, code)),
                                                orig_abort(code))[1]

    def on_nmt(can_id, data, ts):   # the library's slave takes the state; a reset sends the boot-up
        cs, node = data[0], data[1]
        if node in (0, 3) and cs in (0x81, 0x82):
            local.nmt.send_command(cs)
            local.nmt.send_command(0x80)   # INITIALISING -> PRE-OPERATIONAL, heartbeat (0x1017)
    network.subscribe(0, on_nmt)
    vsafw(spec, "--joints", "1,2")
    ex = vsaexec(spec, table, "--wait-start", "--duration", "4")
    t0 = time.monotonic()
    while local.nmt.state != "OPERATIONAL" and time.monotonic() - t0 < 5:
        time.sleep(0.02)
    assert local.nmt.state == "OPERATIONAL", "vsaexec started the library's node"
    time.sleep(0.5)
    local.emcy.send(0x4210, 0x09)                     # temperature, error register generic|temperature
    time.sleep(0.5)
    local.nmt.stop_heartbeat()
    out, err = ex.p.communicate(timeout=30)
    assert "3 drives configured (68 objects each, written and read back) and OPERATIONAL" in err, err
    assert not aborts, aborts
    assert local.sdo[0x6060].raw == 8 and local.sdo[0x6860].raw == 8
    assert local.sdo[0x1016][1].raw == (127 << 16) | 400
    assert local.sdo[0x60C2][1].raw == 2 and local.sdo[0x60C2][2].raw == -3
    assert local.sdo[0x1400][1].raw == 0x203 and local.sdo[0x1800][1].raw == 0x183
    assert "node 3 (joint 3): EMCY 0x4210 TEMPERATURE_DEVICE, error register 0x09 GENERIC|TEMPERATURE" in err
    assert "node 3 (joint 3): heartbeat lost" in err
    s = dict(kv.split("=", 1) for kv in [l for l in out.splitlines() if l.startswith("vsaexec: summary")][-1].split()[2:])
    assert s["end"] == "duration_not_run"
    assert s["nodes"].split(",")[2].startswith("3:OPERATIONAL:0x4210:0x18"), s["nodes"]   # NODE_F_EMCY|HEARTBEAT
