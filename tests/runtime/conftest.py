"""Shared fixtures for the runtime tests (tests/runtime): paths of the binaries
built by `make` and helpers. Run through `make test-runtime`."""
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
BUILD = ROOT / "build"
BIN = BUILD / "bin"
DBC = ROOT / "executor" / "protocol" / "vsa.dbc"


@pytest.fixture(scope="session")
def dbc():
    import cantools
    return cantools.database.load_file(str(DBC))


SYNC_ID = 0x080
RPDO1_IDS = (0x201, 0x202, 0x203)   # targets of drives 1..3 (PROTOCOL.md "PDO plan")
TPDO1_IDS = (0x181, 0x182, 0x183)   # positions
TPDO2_IDS = (0x281, 0x282, 0x283)   # statuswords
OPERATION_ENABLED = (0x6F, 0x27)    # statusword mask, value (CiA 402)


def command_periods(db, frames):
    """The targets in force at each SYNC of a bus log [(t, id, data)], decoded with
    the DBC: [(n, pos[6], enabled, complete)] for every SYNC n (counted from the
    first one in the log) once every drive has had a target: a target received
    before SYNC n takes effect at it (CSP) and stays in force until the next one.
    pos in rad (channel order phi1..phi6: axis 1 of drives 1..3, then axis 2);
    enabled: every axis' last statusword (TPDO2) is Operation enabled; complete:
    each drive got exactly one new target since SYNC n - 1 (two mean the log lost
    a SYNC: the recording process is not real-time). numpy arrays."""
    import numpy as np
    out, cur, new, n, sw = [], {}, [], -1, {}
    for _t, fid, data in frames:
        if fid in RPDO1_IDS:
            d = db.decode_message(fid, data)
            cur[RPDO1_IDS.index(fid)] = (d["target_position_1"], d["target_position_2"])
            new.append(fid)
        elif fid in TPDO2_IDS:
            d = db.decode_message(fid, data)
            j = TPDO2_IDS.index(fid)
            sw[j], sw[j + 3] = d["statusword_1"], d["statusword_2"]
        elif fid == SYNC_ID:
            n += 1
            if len(cur) == 3:
                pos = [cur[j][0] for j in range(3)] + [cur[j][1] for j in range(3)]
                enabled = len(sw) == 6 and all((w & OPERATION_ENABLED[0]) == OPERATION_ENABLED[1] for w in sw.values())
                out.append((n, np.array(pos), enabled, sorted(new) == list(RPDO1_IDS)))
            new = []
    return out


# ---------------------------------------------------------------- loopback bus node
import select
import socket
import struct
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
# The one LCM log reader of the project lives with the HIL tests.
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent / "hil"))
VSAEXEC = BIN / "vsaexec"
VSAFW = BIN / "vsafw"
VSACAN = BIN / "vsacan"
MKTABLE = BUILD / "obj" / "runtime_tests" / "mktable"
RTCTL = BUILD / "obj" / "runtime_tests" / "rtctl"
CAN_ERR_FLAG = 0x20000000
_FRAME = struct.Struct("<IB3x8s")   # Linux struct can_frame, 16 bytes


class LoopNode:
    """A node on the user-space loopback bus loop:NAME (executor/can/can_loop.c),
    speaking the same datagrams (one struct can_frame each) from Python."""

    SLOTS = 16

    def __init__(self, bus):
        self.bus = bus
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        for slot in range(self.SLOTS):
            try:
                self.sock.bind(self._addr(slot))
                self.slot = slot
                break
            except OSError:
                continue
        else:
            raise RuntimeError("loop bus full")
        self.sock.setblocking(False)

    def _addr(self, slot):
        return ("\0vsacan/%s/%02d" % (self.bus, slot)).encode()

    def send(self, can_id, data=b""):
        pkt = _FRAME.pack(can_id, len(data), bytes(data).ljust(8, b"\0"))
        for s in range(self.SLOTS):
            if s == self.slot:
                continue
            for _attempt in range(200):
                try:
                    self.sock.sendto(pkt, self._addr(s))
                    break
                except (ConnectionRefusedError, FileNotFoundError):
                    break
                except BlockingIOError:
                    # the receiver's queue is full (net.unix.max_dgram_qlen frames, 10 by
                    # default): like a bus, wait for it to be read rather than lose the frame
                    time.sleep(0.0005)

    def recv(self, timeout=0.5):
        """One frame (can_id, data) or None after timeout seconds."""
        r, _, _ = select.select([self.sock], [], [], timeout)
        if not r:
            return None
        pkt = self.sock.recv(64)
        can_id, dlc, data = _FRAME.unpack(pkt[:16])
        return can_id, data[:dlc]

    def drain(self, duration):
        """All frames received within duration seconds, as (t_monotonic, id, data)."""
        out, end = [], time.monotonic() + duration
        while True:
            left = max(0.0, end - time.monotonic())
            f = self.recv(left)
            if f:
                out.append((time.monotonic(), f[0], f[1]))
            elif left <= 0:
                return out

    def close(self):
        self.sock.close()


def dump_command(bus):
    """vsacan dump of loop:NAME, at SCHED_FIFO 60 where permitted: a loop-bus node's
    queue holds 10 frames, and a recorder that falls behind loses frames that the
    tests would take for gaps on the bus (SYNC has no counter to show them)."""
    import shutil
    cmd = [str(VSACAN), "dump", "loop:" + bus]
    if shutil.which("chrt") and subprocess.run(["chrt", "-f", "60", "true"], capture_output=True).returncode == 0:
        cmd = ["chrt", "-f", "60"] + cmd
    return cmd


_bus_counter = [0]


def new_bus():
    _bus_counter[0] += 1
    return "t%d_%d" % (os.getpid(), _bus_counter[0])


def parse_summary(text, prog):
    """The last 'PROG: summary k=v ...' line as a dict of strings (hilcheck's parser); asserts there is one."""
    import hilcheck
    s = hilcheck.parse_summary(text, prog)
    assert s, "no summary line from %s in %r" % (prog, text[-2000:])
    return s


@pytest.fixture(scope="session")
def tables(tmp_path_factory):
    """Tables for the synthetic paths (paths.py), built with the project's writer."""
    import paths
    d = tmp_path_factory.mktemp("tables")
    out = {}
    for v in ("nominal", "crank", "bump", "offset"):
        csv = d / (v + ".csv")
        paths.write_csv(str(csv), v)
        binf = d / (v + ".bin")
        subprocess.run([str(MKTABLE), str(csv), str(binf)], check=True, capture_output=True)
        out[v] = binf
    good = out["nominal"].read_bytes()
    bad = bytearray(good)
    bad[len(bad) // 2] ^= 0x10
    (d / "corrupt.bin").write_bytes(bytes(bad))
    (d / "truncated.bin").write_bytes(good[: len(good) // 2])
    out["corrupt"] = d / "corrupt.bin"
    out["truncated"] = d / "truncated.bin"
    return out
