"""Reader for LCM log files (lcm-logger's format: per event a big-endian header
sync 0xEDA1DA01, int64 event number, int64 timestamp us, int32 channel length,
int32 data length, then channel and data), decoding with the lcm-gen Python
types in build/lcmgen/python."""
import struct

SYNC = 0xEDA1DA01


def events(path):
    with open(path, "rb") as f:
        buf = f.read()
    i = 0
    while i + 28 <= len(buf):
        sync, num, ts, clen, dlen = struct.unpack_from(">IqqII", buf, i)
        assert sync == SYNC, "bad sync at byte %d" % i
        i += 28
        ch = buf[i:i + clen].decode()
        i += clen
        data = buf[i:i + dlen]
        i += dlen
        yield ts, ch, data
