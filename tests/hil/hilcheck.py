"""Host-side readers for the HIL artifacts: candump logs decoded with cantools
against the project's DBC (executor/protocol/vsa.dbc) into the CANopen traffic
of PROTOCOL.md (SYNCs numbered, the targets in force at each SYNC, positions,
statuswords, EMCY, heartbeats, NMT, SDO), step results, hilctl state lines,
path samples of a table."""
import collections
import math
import os
import re

import numpy as np

import cia301

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DBC = os.path.join(REPO, "executor", "protocol", "vsa.dbc")

# PROTOCOL.md "PDO plan", drives of joints 1..3 at node ids 1..3, the master 127
ID_NMT = 0x000
ID_SYNC = 0x080
ID_EMCY = (0x081, 0x082, 0x083)
ID_TPDO1 = (0x181, 0x182, 0x183)     # position actual 0x6064/0x6864
ID_TPDO2 = (0x281, 0x282, 0x283)     # statusword 0x6041/0x6841
ID_RPDO1 = (0x201, 0x202, 0x203)     # target position 0x607A/0x687A
ID_RPDO2 = (0x301, 0x302, 0x303)     # controlword 0x6040/0x6840
ID_RPDO3 = (0x401, 0x402, 0x403)     # velocity offset 0x60B1/0x68B1
ID_SDO_RESP = (0x581, 0x582, 0x583)
ID_SDO_REQ = (0x601, 0x602, 0x603)
ID_HB = (0x701, 0x702, 0x703)
ID_HB_MASTER = 0x77F
CAN_ERR_FLAG = cia301.CAN_ERR_FLAG
CAN_EFF_FLAG = cia301.CAN_EFF_FLAG   # an extended (29-bit) frame: candump -L prints 8 digits
# The harness's own frames are extended (29-bit) frames: CANopen (CiA 301) uses
# 11-bit identifiers only, so they are no CANopen identifier, and no node of the
# bus receives them (executor/can filters standard frames only).
ID_MARK_END = CAN_EFF_FLAG | 0x1FFFFFFF   # vm/hilmark's end marker
ID_MARK = CAN_EFF_FLAG | 0x1FFFFFFE       # scenarios.sh mark: where a step happened (one code byte)
NMT_COMMANDS = (cia301.NMT_START, cia301.NMT_STOP, cia301.NMT_PREOP, cia301.NMT_RESET_NODE,
                cia301.NMT_RESET_COMM)
NMT_STATES = (cia301.BOOTUP, cia301.STOPPED, cia301.OPERATIONAL, cia301.PREOP)
# CiA 402 statusword (mask, value)
SW_OPERATION_ENABLED = (0x6F, 0x27)
SW_FAULT = (0x4F, 0x08)
SW_SWITCH_ON_DISABLED = (0x4F, 0x40)
RAD_PER_COUNT = 2 * math.pi / 2 ** 20   # executor/core/vsa_units.h


def parse_candump(text, where="candump log"):
    """Returns (frames, dropped) of a candump -L (or vsacan dump) log: frames as
    (time_s, can_id, data_bytes) in log order (cia301.Frame), dropped the total
    candump -d reported. Any other line is an error (cia301.ProtocolError)."""
    return cia301.parse_log(text, where)


def read_candump(path):
    """parse_candump() of the file at path."""
    return cia301.read_log(path)


def load_dbc():
    import cantools
    return cantools.database.load_file(DBC)


def channel(joint, axis):
    """Executor channel (0..5, phi1..phi6) of axis 0/1 of joint 0..2's drive (PROTOCOL.md "Device model")."""
    return joint + 3 * axis


def sw_is(word, what):
    """True when the statusword is in the CiA 402 state `what` (SW_* mask, value)."""
    return (word & what[0]) == what[1]


# The targets in force at SYNC n (CSP: the last RPDO1 of each drive before SYNC n),
# with the velocity offsets (RPDO3, where mapped) sent beside them.
class Period(collections.namedtuple("Period", "n t pos vel enabled new")):
    """new: the drives (0..2) with a new RPDO1 since the previous SYNC."""

    @property
    def complete(self):
        return len(self.new) == 3


class Bus:
    """The CANopen traffic of one candump log, decoded with the DBC. SYNCs are
    numbered from the first in the log (n = 0, 1, ...; SYNC carries no counter);
    every other frame belongs to the last SYNC before it (n = -1 before the
    first), as a drive's TPDO1 belongs to the SYNC it answers (PROTOCOL.md
    "Timing"). Lists of records, all in log order (with RPS in the VM, the bus's
    one order: README "One order of frames"):

      periods      Period per SYNC once every drive had a target: pos/vel numpy
                   arrays of 6 channels (rad, rad/s; vel None without RPDO3),
                   enabled[6] (the axis' last statusword Operation enabled),
                   new (the drives with a new RPDO1 since SYNC n-1; complete:
                   all three)
      sync_t       the time of SYNC n
      tpdo1[j]     (n, t, [pos axis 1, pos axis 2]) of joint j's drive
      sw[c]        (n, t, statusword) per channel
      emcy         (n, t, joint, error_code, error_register, axis)
      hb[j]        (n, t, NMT state) of joint j's drive; hb_master likewise
      nmt          (n, t, command, node)
      cw[c]        (n, t, controlword) per channel
      sdo_req, sdo_resp  (n, t, joint, data)
      errors       (n, t, can_id) error frames
      marks        {code: (n, t)} of the harness's marker frames (ID_MARK)
      other        (n, t, can_id, data) frames the profile does not have

    Every standard (11-bit) frame is CANopen: one of the profile's (DBC, with its
    length; SDO with 8 bytes; NMT commands and heartbeat states CiA 301 has), or
    it is in `other`; a frame on a profile identifier with any other payload
    raises. The harness's markers are extended frames (ID_MARK, ID_MARK_END).
    """

    def __init__(self, frames, db=None):
        db = db or load_dbc()
        msgs = {m.frame_id: m for m in db.messages}
        self.frames = frames
        self.sync_t, self.periods = [], []
        self.tpdo1 = [[] for _ in range(3)]
        self.hb = [[] for _ in range(3)]
        self.sw = [[] for _ in range(6)]
        self.cw = [[] for _ in range(6)]
        self.emcy, self.nmt, self.hb_master, self.errors, self.other = [], [], [], [], []
        self.marks = {}
        self.sdo_req, self.sdo_resp = [], []
        n = -1
        tgt, vel, new = {}, {}, set()
        last_sw = {}
        for t, fid, data in frames:
            if fid & CAN_ERR_FLAG:
                self.errors.append((n, t, fid))
                continue
            if fid == ID_SYNC:
                if data:
                    raise AssertionError("SYNC with %d data bytes: SYNC carries no counter" % len(data))
                n += 1
                self.sync_t.append(t)
                if len(tgt) == 3:
                    pos = np.array([tgt[j][a] for a in (0, 1) for j in range(3)])
                    v = np.array([vel[j][a] for a in (0, 1) for j in range(3)]) if len(vel) == 3 else None
                    en = [c in last_sw and sw_is(last_sw[c], SW_OPERATION_ENABLED) for c in range(6)]
                    self.periods.append(Period(n, t, pos, v, en, frozenset(new)))
                new = set()
                continue
            if fid & CAN_EFF_FLAG:
                if fid == ID_MARK and len(data) == 1:
                    self.marks[data[0]] = (n, t)
                elif fid != ID_MARK_END:
                    self.other.append((n, t, fid, data))
                continue
            m = msgs.get(fid)
            if m is None:
                if 0x581 <= fid <= 0x583 or 0x601 <= fid <= 0x603:
                    if len(data) != 8:
                        raise AssertionError("t=%.6f: SDO 0x%03X with %d bytes (CiA 301: 8)" % (t, fid, len(data)))
                    (self.sdo_resp if fid < 0x600 else self.sdo_req).append((n, t, (fid & 0x7F) - 1, data))
                else:
                    self.other.append((n, t, fid, data))
                continue
            if len(data) != m.length:
                raise AssertionError("t=%.6f: 0x%03X (%s) with %d bytes, not its %d: not the profile's payload"
                                     % (t, fid, m.name, len(data), m.length))
            s = m.decode(data, decode_choices=False, scaling=True)
            if fid in ID_RPDO1:
                j = ID_RPDO1.index(fid)
                tgt[j] = (s["target_position_1"], s["target_position_2"])
                new.add(j)
            elif fid in ID_RPDO3:
                vel[ID_RPDO3.index(fid)] = (s["velocity_offset_1"], s["velocity_offset_2"])
            elif fid in ID_TPDO1:
                self.tpdo1[ID_TPDO1.index(fid)].append((n, t, [s["position_actual_1"], s["position_actual_2"]]))
            elif fid in ID_TPDO2:
                j = ID_TPDO2.index(fid)
                for a in (0, 1):
                    c = channel(j, a)
                    last_sw[c] = int(s["statusword_%d" % (a + 1)])
                    self.sw[c].append((n, t, last_sw[c]))
            elif fid in ID_RPDO2:
                j = ID_RPDO2.index(fid)
                for a in (0, 1):
                    self.cw[channel(j, a)].append((n, t, int(s["controlword_%d" % (a + 1)])))
            elif fid in ID_EMCY:
                self.emcy.append((n, t, ID_EMCY.index(fid), int(s["error_code"]), int(s["error_register"]),
                                  int(s["axis"])))
            elif fid in ID_HB or fid == ID_HB_MASTER:
                st = int(s["nmt_state"])
                if st not in NMT_STATES:
                    raise AssertionError("t=%.6f: heartbeat 0x%03X with state 0x%02X" % (t, fid, st))
                (self.hb_master if fid == ID_HB_MASTER else self.hb[ID_HB.index(fid)]).append((n, t, st))
            elif fid == ID_NMT:
                if int(s["command"]) not in NMT_COMMANDS:
                    raise AssertionError("t=%.6f: NMT command 0x%02X" % (t, int(s["command"])))
                self.nmt.append((n, t, int(s["command"]), int(s["node"])))

    def sync_n_at(self, t):
        """The number of the last SYNC at or before time t (-1 before the first)."""
        import bisect
        return bisect.bisect_right(self.sync_t, t) - 1

    def period(self, n):
        """The Period of SYNC n, or None."""
        i = n - self.periods[0].n if self.periods else -1
        if 0 <= i < len(self.periods) and self.periods[i].n == n:
            return self.periods[i]
        return next((p for p in self.periods if p.n == n), None)


def read_steps(d):
    """steps.env of a scenario directory as {name: int or float}."""
    out = {}
    with open(os.path.join(d, "steps.env")) as f:
        for line in f:
            k, _, v = line.strip().partition("=")
            if k:
                out[k] = float(v) if "." in v else int(v)
    return out


STATE_KV = re.compile(r'(\w+)=("[^"]*"|\S+)')


def parse_state_line(text):
    """The last `state ...` line hilctl printed, as a dict (numbers converted)."""
    lines = [l for l in text.splitlines() if l.startswith("state ")]
    if not lines:
        return None
    d = {}
    for k, v in STATE_KV.findall(lines[-1]):
        if v.startswith('"'):
            d[k] = v[1:-1]
            continue
        try:
            d[k] = int(v, 0)
        except ValueError:
            try:
                d[k] = float(v)
            except ValueError:
                d[k] = v
    return d


def parse_summary(text, prog):
    """The last 'PROG: summary k=v ...' line of a log as a dict of strings, or None."""
    lines = [l for l in text.splitlines() if l.startswith(prog + ": summary ")]
    if not lines:
        return None
    return dict(kv.split("=", 1) for kv in lines[-1].split()[2:] if "=" in kv)


def read_path_csv(path):
    """(u list, phi rows, dphi rows or None) of a CSV with columns t (or u), ...,
    phi1..phi6 (and dphi1..dphi6, as `vsatable dump --csv` writes them)."""
    with open(path) as f:
        header = f.readline().strip().split(",")
        rows = [[float(x) for x in line.split(",")] for line in f if line.strip()]
    tcol = header.index("t") if "t" in header else header.index("u")
    pcols = [header.index("phi%d" % k) for k in range(1, 7)]
    dcols = [header.index("dphi%d" % k) for k in range(1, 7)] if "dphi1" in header else None
    return ([r[tcol] for r in rows], [[r[c] for c in pcols] for r in rows],
            [[r[c] for c in dcols] for r in rows] if dcols else None)


class PathSampler:
    """phi(u) of a table from its own dense samples (`vsatable dump --csv`),
    absolute: a channel with winding k adds 2*pi*k per cycle, phi(u + m) =
    phi(u) + 2*pi*k*m. For comparing the commands on the bus with the table."""

    def __init__(self, u, phi, windings=(0,) * 6):
        self.u = np.asarray(u, dtype=float)
        self.phi = np.asarray(phi, dtype=float)
        self.w = np.asarray(windings, dtype=float)
        if self.u[-1] < 1.0 - 1e-12:  # close the cycle: phi(1) = phi(0) + 2 pi k
            self.u = np.append(self.u, 1.0)
            self.phi = np.vstack([self.phi, self.phi[0] + 2 * np.pi * self.w])
        self._grid = None

    @classmethod
    def from_dump(cls, path, windings=(0,) * 6):
        u, phi, _d = read_path_csv(path)
        return cls(u, phi, windings)

    def __call__(self, uq):
        uq = np.asarray(uq, dtype=float)
        m = np.floor(uq)
        f = uq - m
        base = np.stack([np.interp(f, self.u, self.phi[:, k]) for k in range(6)], axis=-1)
        return base + 2 * np.pi * np.multiply.outer(m, self.w)

    def nearest_phase(self, pos, channels=range(6), grid=4000):
        """The phase u in [0, 1) whose path point is nearest pos on the given
        channels (absolute positions, less whole cycles of the winding channels);
        returns (u, max abs difference over those channels)."""
        ch = list(channels)
        pos = np.asarray(pos, dtype=float)
        # a winding channel's cycle count: taken out by comparing modulo its turn per cycle
        if self._grid is None:
            ug = np.arange(grid) / grid
            self._grid = (ug, self(ug))
        ug, p = self._grid

        def dist(pp):
            d = pp[:, ch] - pos[ch]
            for i, c in enumerate(ch):
                if self.w[c]:
                    span = 2 * np.pi * self.w[c]
                    d[:, i] = (d[:, i] + span / 2) % span - span / 2
            return np.abs(d).max(axis=1)
        d = dist(p)
        i = int(d.argmin())
        uf = ug[i] + np.linspace(-1.0 / grid, 1.0 / grid, 201)
        df = dist(self(uf))
        j = int(df.argmin())
        return float(uf[j] % 1.0), float(df[j])
