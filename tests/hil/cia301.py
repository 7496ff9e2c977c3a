"""Reads a CANopen bus as `candump -L` recorded it, with no CANopen library: the
HIL tests' own reading of CiA 301 (CANopen application layer, version 4.2),
independent of the stacks under test (python-canopen, the executor).

  read_log(path)               -> ([Frame], dropped)   frames in the bus's order, candump -d's drop count
  parse_log(text, where)       -> ([Frame], dropped)   the same of a log's text
  function(cob_id)             -> (name, node_id)       the predefined connection set (CiA 301 7.3.5)
  sdo_transfers(frames, node)  -> [Transfer]            SDO transfers, checked frame by frame (7.2.4.3)
  heartbeat_state(frame)       -> NMT state             (7.2.8.3.2.1)

Anything that breaks the protocol raises ProtocolError naming the frame's time.
Block transfers are not decoded (they raise): nothing here uses them.
"""
import re
import struct
from collections import namedtuple

Frame = namedtuple("Frame", "t cob data")

# One frame per line: "(1797297558.487249) vcan0 72A#00" (vsacan dump names its
# interface loop:NAME); an extended (29-bit) frame, which no CANopen node takes
# (the harness's markers), has 8 digits and its cob carries CAN_EFF_FLAG; an error
# frame has 8 digits with CAN_ERR_FLAG set; drops as candump -d reports them.
_LINE = re.compile(r"^\((\d+\.\d+)\) \S+ ([0-9A-Fa-f]{3}|[0-9A-Fa-f]{8})#([0-9A-Fa-f]*)$")
CAN_EFF_FLAG = 0x80000000
CAN_ERR_FLAG = 0x20000000
_DROP = re.compile(r"^DROPCOUNT: dropped \d+ CAN frames? on '\w+' socket \(total drops (\d+)\)$")

# Predefined connection set (CiA 301 Table 71): function code base -> name.
_BY_NODE = [(0x080, "EMCY"), (0x180, "TPDO1"), (0x200, "RPDO1"), (0x280, "TPDO2"), (0x300, "RPDO2"),
            (0x380, "TPDO3"), (0x400, "RPDO3"), (0x480, "TPDO4"), (0x500, "RPDO4"),
            (0x580, "SDO_TX"), (0x600, "SDO_RX"), (0x700, "NMT_EC")]
_BROADCAST = {0x000: "NMT", 0x080: "SYNC", 0x100: "TIME"}

# NMT command specifiers (7.2.8.3.1) and heartbeat states (7.2.8.3.2.1)
NMT_START, NMT_STOP, NMT_PREOP, NMT_RESET_NODE, NMT_RESET_COMM = 0x01, 0x02, 0x80, 0x81, 0x82
BOOTUP, STOPPED, OPERATIONAL, PREOP = 0x00, 0x04, 0x05, 0x7F


class ProtocolError(AssertionError):
    pass


def parse_log(text, where="candump log"):
    """Frames of a candump -L (or vsacan dump) log's text, in the log's order, and
    the drops candump -d reported (the last total); any other line raises
    ProtocolError naming where and the line.

    In the harness's VM the log's order is the one order every receiver gets
    (vm/init steers all of vcan0's frames through one CPU); without that, vcan on
    two CPUs hands frames to receivers in different orders. The kernel's
    timestamps (each receiver sees the same one for a frame, so they name it)
    can disagree with the order by a little: a frame is stamped before it is
    queued."""
    frames, dropped = [], 0
    for n, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line:
            continue
        m = _LINE.match(line)
        if m:
            cob = int(m.group(2), 16)
            if len(m.group(2)) == 8 and not cob & CAN_ERR_FLAG:
                cob |= CAN_EFF_FLAG
            frames.append(Frame(float(m.group(1)), cob, bytes.fromhex(m.group(3))))
            continue
        m = _DROP.match(line)
        if m:
            dropped = int(m.group(1))
            continue
        raise ProtocolError("%s:%d: not a candump -L line: %r" % (where, n, line))
    return frames, dropped


def read_log(path):
    """parse_log() of the file at path."""
    with open(path) as f:
        return parse_log(f.read(), path)


def function(cob):
    """(name, node id) of an 11-bit COB-ID in the predefined connection set; node id
    None for the broadcast objects, name None for an ID outside the set."""
    if cob in _BROADCAST:
        return _BROADCAST[cob], None
    for base, name in _BY_NODE:
        if base < cob <= base + 0x7F:
            return name, cob - base
    return None, None


def heartbeat_state(frame):
    """The NMT state a heartbeat (or boot-up) frame reports; its one byte's bit 7 is
    the node guarding toggle, which a heartbeat leaves 0."""
    if len(frame.data) != 1 or frame.data[0] & 0x80:
        raise ProtocolError("t=%.6f: heartbeat of %s" % (frame.t, frame.data.hex()))
    return frame.data[0]


class Transfer:
    """One SDO transfer: direction "download" (client writes) or "upload"; mode
    "expedited" or "segmented"; the object (index, sub); the data; the size the
    initiate frame indicated (None when it did not); the command bytes of the
    initiate request and response; the number of segments; the abort code if any;
    the times of its first and last frame."""

    def __init__(self, direction, t, index, sub, request_cs):
        self.direction, self.t, self.index, self.sub, self.request_cs = direction, t, index, sub, request_cs
        self.mode, self.response_cs, self.size, self.data = None, None, None, b""
        self.segments, self.abort, self.t_end = 0, None, t

    def __repr__(self):
        return "<%s %s 0x%04X:%02X %s%s>" % (self.direction, self.mode, self.index, self.sub, self.data.hex(),
                                             " abort 0x%08X" % self.abort if self.abort is not None else "")


def _reserved_zero(frame, lo, what):
    if any(frame.data[lo:]):
        raise ProtocolError("t=%.6f: %s: reserved bytes %d..7 not 0: %s" % (frame.t, what, lo, frame.data.hex()))


def _pairs(frames, node):
    """Requests (0x600 + node) each with the one response (0x580 + node) that follows
    it before the next request; a client's abort with None (it is not answered)."""
    rx, tx = 0x600 + node, 0x580 + node
    pairs, req = [], None
    for f in frames:
        if f.cob not in (rx, tx):
            continue
        if len(f.data) != 8:
            raise ProtocolError("t=%.6f: SDO frame 0x%03X with %d bytes, not 8" % (f.t, f.cob, len(f.data)))
        if f.cob == rx:
            if req is not None:
                raise ProtocolError("t=%.6f: SDO request without a response before the next" % req.t)
            if f.data[0] == 0x80:
                pairs.append((f, None))
            else:
                req = f
        else:
            if req is None:
                raise ProtocolError("t=%.6f: SDO response without a request" % f.t)
            pairs.append((req, f))
            req = None
    if req is not None:
        raise ProtocolError("t=%.6f: SDO request never answered" % req.t)
    return pairs


def _mux(frame):
    return struct.unpack_from("<HB", frame.data, 1)


def sdo_transfers(frames, node):
    """The SDO transfers between a client and server `node`, in order, every frame
    checked against CiA 301 7.2.4.3 (command specifiers, toggle bit, sizes,
    multiplexer echoed, reserved bits and bytes 0)."""
    out, cur, toggle = [], None, 0
    for req, res in _pairs(frames, node):
        rcs = req.data[0]
        ccs = rcs >> 5
        if res is None or res.data[0] == 0x80:            # aborted, by the client or the server
            by = req if res is None else res
            t = cur or Transfer({1: "download", 2: "upload"}.get(ccs, "?"), req.t, *_mux(req), request_cs=rcs)
            t.abort, t.t_end = struct.unpack_from("<I", by.data, 4)[0], by.t
            out.append(t)
            cur = None
            continue
        scs = res.data[0]
        if ccs in (1, 2):                                  # initiate download / upload
            if cur is not None:
                raise ProtocolError("t=%.6f: new transfer before the last one ended" % req.t)
            index, sub = _mux(req)
            if rcs & 0x10:
                raise ProtocolError("t=%.6f: reserved bit 4 set in 0x%02X" % (req.t, rcs))
            if _mux(res) != (index, sub):
                raise ProtocolError("t=%.6f: response for 0x%04X:%02X, request 0x%04X:%02X"
                                    % ((res.t,) + _mux(res) + (index, sub)))
            cur = Transfer("download" if ccs == 1 else "upload", req.t, index, sub, rcs)
            cur.response_cs, toggle = scs, 0
            init = req if ccs == 1 else res
            if ccs == 1 and scs != 0x60:
                raise ProtocolError("t=%.6f: initiate download answered 0x%02X" % (res.t, scs))
            if ccs == 1:
                _reserved_zero(res, 4, "initiate download response")
            else:
                if rcs != 0x40:
                    raise ProtocolError("t=%.6f: initiate upload request 0x%02X" % (req.t, rcs))
                _reserved_zero(req, 4, "initiate upload request")
                if scs >> 5 != 2 or scs & 0x10:
                    raise ProtocolError("t=%.6f: initiate upload answered 0x%02X" % (res.t, scs))
            ics = init.data[0]
            e, s, n = ics & 0x02, ics & 0x01, (ics >> 2) & 0x03
            if e:
                cur.mode = "expedited"
                cur.size = 4 - n if s else None
                cur.data = init.data[4:8 - n] if s else init.data[4:8]
                cur.t_end = res.t
                out.append(cur)
                cur = None
            else:
                if n:
                    raise ProtocolError("t=%.6f: n=%d without e" % (init.t, n))
                cur.mode = "segmented"
                cur.size = struct.unpack_from("<I", init.data, 4)[0] if s else None
            continue
        if cur is None or cur.mode != "segmented":
            raise ProtocolError("t=%.6f: segment 0x%02X outside a segmented transfer" % (req.t, rcs))
        if cur.direction == "download":
            if ccs != 0:
                raise ProtocolError("t=%.6f: download segment request 0x%02X" % (req.t, rcs))
            seg, ack = req, scs
            if ack != (0x20 | toggle << 4):
                raise ProtocolError("t=%.6f: download segment answered 0x%02X, toggle %d" % (res.t, ack, toggle))
            _reserved_zero(res, 1, "download segment response")
        else:
            if rcs != (0x60 | toggle << 4):
                raise ProtocolError("t=%.6f: upload segment request 0x%02X, toggle %d" % (req.t, rcs, toggle))
            _reserved_zero(req, 1, "upload segment request")
            if scs >> 5 != 0:
                raise ProtocolError("t=%.6f: upload segment answered 0x%02X" % (res.t, scs))
            seg = res
        cs = seg.data[0]
        if (cs >> 4) & 1 != toggle:
            raise ProtocolError("t=%.6f: toggle bit %d, expected %d" % (seg.t, (cs >> 4) & 1, toggle))
        n, c = (cs >> 1) & 0x07, cs & 0x01
        cur.data += seg.data[1:8 - n]
        cur.segments += 1
        toggle ^= 1
        if c:
            if cur.size is not None and cur.size != len(cur.data):
                raise ProtocolError("t=%.6f: %d bytes moved, %d indicated" % (seg.t, len(cur.data), cur.size))
            cur.t_end = res.t
            out.append(cur)
            cur = None
        elif n:
            raise ProtocolError("t=%.6f: n=%d in a segment that is not the last" % (seg.t, n))
    if cur is not None:
        raise ProtocolError("t=%.6f: transfer of 0x%04X:%02X never ended" % (cur.t, cur.index, cur.sub))
    return out
