"""Host-side readers for the HIL artifacts: candump logs decoded with cantools
against the project's DBC, step results, hilctl state lines, path samples."""
import math
import os
import re

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DBC = os.path.join(REPO, "executor", "protocol", "vsa.dbc")

# candump -L, and vsacan dump (its interface is loop:NAME on the user-space bus)
LOG_LINE = re.compile(r"^\((\d+\.\d+)\) (\S+) ([0-9A-Fa-f]{3,8})#([0-9A-Fa-f]*)$")
DROP_LINE = re.compile(r"DROPCOUNT: dropped \d+ CAN frames? on '\w+' socket \(total drops (\d+)\)")

ID_SYNC = 0x080
ID_CMD = (0x101, 0x102, 0x103)
ID_FB = (0x181, 0x182, 0x183)
ID_HB = (0x701, 0x702, 0x703)


def parse_candump(text, where="candump log"):
    """Returns (frames, dropped) of a candump -L (or vsacan dump) log: frames as
    (time_s, can_id, data_bytes) in log order, dropped the total candump -d
    reported. Any other line is an error."""
    frames, dropped = [], 0
    for line in text.splitlines():
        line = line.strip()
        if not line:
            continue
        m = LOG_LINE.match(line)
        if m:
            frames.append((float(m.group(1)), int(m.group(3), 16), bytes.fromhex(m.group(4))))
            continue
        m = DROP_LINE.match(line)
        if m:
            dropped = int(m.group(1))
            continue
        raise AssertionError("%s: unexpected line %r" % (where, line))
    return frames, dropped


def read_candump(path):
    """parse_candump() of the file at path."""
    with open(path) as f:
        return parse_candump(f.read(), path)


def load_dbc():
    import cantools
    return cantools.database.load_file(DBC)


def decode_frames(db, frames):
    """[(t, id, name, {signal: value})] for frames the DBC knows; raises on a frame
    with one of our IDs that does not decode."""
    out = []
    ids = {m.frame_id: m for m in db.messages}
    for t, fid, data in frames:
        m = ids.get(fid)
        if m is None:
            continue
        out.append((t, fid, m.name, m.decode(data, decode_choices=False, scaling=True)))
    return out


def command_periods(decoded):
    """Groups CMD frames by the SYNC that follows them (PROTOCOL.md "Timing": 3 CMD
    then SYNC). Returns [(t, seq, [6 positions], [6 speeds], req)] for each SYNC
    preceded by all three CMD frames since the previous SYNC."""
    out, cur = [], {}
    for t, fid, name, sig in decoded:
        if fid in ID_CMD:
            cur[ID_CMD.index(fid)] = sig
        elif fid == ID_SYNC:
            if len(cur) == 3:
                pos = [cur[j]["pos_primary"] for j in range(3)] + [cur[j]["pos_vsa"] for j in range(3)]
                vel = [cur[j]["vel_primary"] for j in range(3)] + [cur[j]["vel_vsa"] for j in range(3)]
                req = (sig["req_j1"], sig["req_j2"], sig["req_j3"])
                out.append((t, int(sig["seq"]), pos, vel, req))
            cur = {}
    return out


def wrap(x):
    """To [-pi, pi), as the protocol sends angles."""
    return (x + math.pi) % (2 * math.pi) - math.pi


def read_steps(d):
    """steps.env of a scenario directory as {name: int}."""
    out = {}
    with open(os.path.join(d, "steps.env")) as f:
        for line in f:
            k, _, v = line.strip().partition("=")
            if k:
                out[k] = int(v)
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


def read_path_csv(path):
    """(u list, phi rows) of a CSV with columns t (or u), ..., phi1..phi6."""
    with open(path) as f:
        header = f.readline().strip().split(",")
        rows = [[float(x) for x in line.split(",")] for line in f if line.strip()]
    tcol = header.index("t") if "t" in header else header.index("u")
    pcols = [header.index("phi%d" % k) for k in range(1, 7)]
    return [r[tcol] for r in rows], [[r[c] for c in pcols] for r in rows]


class PathSampler:
    """phi(u), periodic, by linear interpolation of dense samples (the table's
    own dump), for comparing commands with the table."""

    def __init__(self, u, phi):
        import numpy as np
        self.u = np.asarray(u, dtype=float)
        self.phi = np.asarray(phi, dtype=float)
        if self.u[-1] < 1.0 - 1e-12:  # close the cycle: phi(1) = phi(0) (+ windings)
            self.u = np.append(self.u, 1.0)
            self.phi = np.vstack([self.phi, self.phi[0]])

    def __call__(self, uq):
        import numpy as np
        uq = np.mod(np.asarray(uq, dtype=float), 1.0)
        return np.stack([np.interp(uq, self.u, self.phi[:, k]) for k in range(6)], axis=-1)

    def nearest_phase(self, pos, grid=4000):
        """The phase whose wrapped path point is nearest pos (6 wrapped angles);
        returns (u, max abs channel difference)."""
        import numpy as np
        if getattr(self, "_grid", None) is None or len(self._grid[0]) != grid:
            ug = np.arange(grid) / grid
            self._grid = (ug, self(ug))
        ug, p = self._grid
        d = np.abs((p - np.asarray(pos) + np.pi) % (2 * np.pi) - np.pi).max(axis=1)
        i = int(d.argmin())
        # refine around the best grid point
        uf = ug[i] + np.linspace(-1.0 / grid, 1.0 / grid, 201)
        pf = self(uf)
        df = np.abs((pf - np.asarray(pos) + np.pi) % (2 * np.pi) - np.pi).max(axis=1)
        j = int(df.argmin())
        return float(uf[j] % 1.0), float(df[j])
