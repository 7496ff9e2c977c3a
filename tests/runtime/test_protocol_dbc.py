"""Our frame encoder/decoder (executor/core/protocol.c) against the DBC
(executor/protocol/vsa.dbc) decoded by a third-party implementation, cantools.
Spec: SYSTEM.md "CAN"; issue 6 "CAN protocol"."""
import math
import random

import pytest

from conftest import parse_frame, run_proto_tool

POS_SCALE = 2 * math.pi / 2 ** 22
TWO_PI = 2 * math.pi


def wrap(x):
    return (x + math.pi) % TWO_PI - math.pi


def angdiff(a, b):
    return abs(wrap(a - b))


def test_dbc_parses_and_lists_the_protocol(dbc):
    names = sorted(m.name for m in dbc.messages)
    assert names == sorted(["SYNC"] + [f"{k}_J{j}" for k in ("CMD", "FB", "HB") for j in (1, 2, 3)])
    for m in dbc.messages:
        assert not m.is_extended_frame
        assert m.frame_id < 0x800
        assert m.cycle_time, f"{m.name} has no GenMsgCycleTime"


def test_dbc_scales_match_the_header(dbc):
    hdr = (pathlib_root() / "executor" / "core" / "protocol.h").read_text()
    for m in dbc.messages:
        for s in m.signals:
            if s.name.startswith("pos_"):
                assert s.scale == pytest.approx(POS_SCALE, rel=1e-15)
                assert s.length == 22 and s.is_signed
    assert "1.4980281131690111e-06" in hdr
    # resolution requirement: better than 1e-5 rad (table tolerance 1e-4 rad)
    assert POS_SCALE < 1e-5


def pathlib_root():
    from conftest import ROOT
    return ROOT


@pytest.mark.parametrize("seed", range(3))
def test_command_frames_decode_with_cantools(dbc, seed):
    rng = random.Random(seed)
    cases = []
    for _ in range(400):
        j = rng.randrange(3)
        # positions over many turns (a crank joint accumulates k*2pi per cycle)
        p0 = rng.uniform(-200, 200)
        p1 = rng.uniform(-3.5, 3.5)
        v0 = rng.uniform(-10, 10)
        v1 = rng.uniform(-12, 12)   # partly beyond the range: saturates
        cases.append((j, p0, p1, v0, v1))
    out = run_proto_tool([f"enc_cmd {j} {p0!r} {p1!r} {v0!r} {v1!r}" for j, p0, p1, v0, v1 in cases])
    saturated = 0
    for (j, p0, p1, v0, v1), line in zip(cases, out):
        ident, data, rc = parse_frame(line)
        assert ident == 0x101 + j
        msg = dbc.get_message_by_frame_id(ident)
        assert len(data) == msg.length
        d = msg.decode(data, decode_choices=False)
        assert angdiff(d["pos_primary"], p0) <= POS_SCALE / 2 + 1e-12
        assert angdiff(d["pos_vsa"], p1) <= POS_SCALE / 2 + 1e-12
        for name, v in (("vel_primary", v0), ("vel_vsa", v1)):
            clamped = min(max(v, -10.24), 10.22)
            assert abs(d[name] - clamped) <= 0.01 + 1e-12
        def counts(v):
            return int(math.floor(abs(v) / 0.02 + 0.5)) * (1 if v >= 0 else -1)
        sat = any(not -512 <= counts(v) <= 511 for v in (v0, v1))
        saturated += sat
        assert rc == (1 if sat else 0)
    assert saturated > 0  # the saturation path was exercised


def test_feedback_frames_round_trip_both_ways(dbc):
    rng = random.Random(7)
    enc, cases = [], []
    for _ in range(300):
        j = rng.randrange(3)
        vals = dict(pos_primary=wrap(rng.uniform(-10, 10)), pos_vsa=wrap(rng.uniform(-3, 3)),
                    seq_echo=rng.randrange(256), state=rng.randrange(4))
        faults = rng.randrange(256)
        for b, n in enumerate(["fault_flag", "fault_pos_limit", "fault_speed_limit", "fault_following",
                               "fault_cmd_timeout", "fault_stale_cmd", "fault_bad_frame", "fault_reserved"]):
            vals[n] = (faults >> b) & 1
        cases.append((j, vals, faults))
        # cantools encodes, we decode
        data = dbc.get_message_by_name(f"FB_J{j+1}").encode(vals)
        enc.append(f"dec {0x181 + j:x} 8 {data.hex()}")
    out = run_proto_tool(enc)
    for (j, vals, faults), line in zip(cases, out):
        kind, rc, jj, p0, p1, seq, st, fl = line.split()
        assert kind == "fb" and int(rc) == 0 and int(jj) == j
        assert angdiff(float(p0), vals["pos_primary"]) <= POS_SCALE / 2 + 1e-12
        assert angdiff(float(p1), vals["pos_vsa"]) <= POS_SCALE / 2 + 1e-12
        assert (int(seq), int(st), int(fl)) == (vals["seq_echo"], vals["state"], faults)
    # and we encode, cantools decodes
    lines = [f"enc_fb {j} {v['pos_primary']!r} {v['pos_vsa']!r} {v['seq_echo']} {v['state']} {f}"
             for j, v, f in cases]
    for (j, vals, faults), line in zip(cases, run_proto_tool(lines)):
        ident, data, rc = parse_frame(line)
        assert rc == 0
        d = dbc.decode_message(ident, data, decode_choices=False)
        assert d["seq_echo"] == vals["seq_echo"] and d["state"] == vals["state"]
        assert d["fault_following"] == (faults >> 3) & 1
        assert angdiff(d["pos_primary"], vals["pos_primary"]) <= POS_SCALE / 2 + 1e-12


def test_sync_and_heartbeat(dbc):
    lines, cases = [], []
    for seq in (0, 1, 127, 128, 255):
        for req in ((0, 1, 2), (3, 3, 3), (1, 0, 3)):
            cases.append((seq, req))
            lines.append(f"enc_sync {seq} {req[0]} {req[1]} {req[2]}")
    for (seq, req), line in zip(cases, run_proto_tool(lines)):
        ident, data, rc = parse_frame(line)
        assert ident == 0x80 and rc == 0
        d = dbc.decode_message(ident, data, decode_choices=False)
        assert (d["seq"], d["req_j1"], d["req_j2"], d["req_j3"]) == (seq, *req)
    ident, data, rc = parse_frame(run_proto_tool(["enc_hb 2 3 200"])[0])
    assert ident == 0x703
    assert dbc.decode_message(ident, data, decode_choices=True)["state"] == "FAULT"
    # out-of-range request value is reported and encoded as NONE
    ident, data, rc = parse_frame(run_proto_tool(["enc_sync 5 7 0 0"])[0])
    assert rc == -4 and dbc.decode_message(ident, data)["req_j1"] == "NONE"


def test_decoder_rejects_wrong_dlc_ids_and_states():
    out = run_proto_tool(["dec 181 7 00000000000000",      # FB with DLC 7
                          "dec 184 8 0000000000000000",    # not one of our joints
                          "dec 182 8 000000000000f000",    # state 15 (bits 52..55)
                          "dec 101 8 0000000000000000",
                          "dec 80 1 05"])
    assert out[0].split()[:2] == ["fb", "-2"]
    assert out[1] == "unknown"
    assert out[2].split()[:2] == ["fb", "-4"]
    assert out[3].split()[:3] == ["cmd", "0", "0"]
    assert out[4].split()[:2] == ["sync", "-2"]


def test_non_finite_inputs_are_refused():
    out = run_proto_tool(["enc_cmd 0 nan 0 0 0", "enc_cmd 1 0 inf 0 0", "enc_cmd 3 0 0 0 0"])
    assert parse_frame(out[0])[2] == -3
    assert parse_frame(out[1])[2] == -3
    assert out[2].split()[-1] == "-1"


def test_unwrap_near_reference():
    rng = random.Random(3)
    cases = [(rng.uniform(-1000, 1000), rng.uniform(-3, 3)) for _ in range(200)]
    out = run_proto_tool([f"wrap {wrap(x + d)!r} {x!r}" for x, d in cases])
    for (x, d), line in zip(cases, out):
        w, u = map(float, line.split())
        assert -math.pi <= w < math.pi
        assert abs(u - (x + d)) < 1e-9   # the value nearest the reference, unwrapped


def bus_load_from_dbc(dbc, bitrate=1_000_000):
    """Worst case 55 + 10 n bits per standard frame, rates from GenMsgCycleTime."""
    bits_per_s = sum((55 + 10 * m.length) * 1000.0 / m.cycle_time for m in dbc.messages)
    return bits_per_s / bitrate


def test_bus_load_under_60_percent_and_matches_c(dbc):
    load = bus_load_from_dbc(dbc)
    assert load < 0.60
    c_load = float(run_proto_tool(["busload 500 10 1000000"])[0])
    assert c_load == pytest.approx(load, rel=1e-12)
    # and commands at the full loop rate would not fit: the rate choice matters
    assert float(run_proto_tool(["busload 1000 10 1000000"])[0]) > 0.60


def test_decoder_survives_random_frames(dbc):
    """Random IDs, lengths and payloads through the decoder (built with ASan+UBSan):
    never crashes, and whatever decodes as ours with the right DLC agrees with cantools."""
    rng = random.Random(11)
    ids = [0x080, 0x101, 0x102, 0x103, 0x181, 0x182, 0x183, 0x701, 0x702, 0x703, 0x100, 0x184, 0x7FF, 0x000]
    frames = []
    for _ in range(3000):
        fid = rng.choice(ids)
        dlc = rng.choice([0, 1, 2, 7, 8, 8, 8])
        data = bytes(rng.randrange(256) for _ in range(dlc))
        frames.append((fid, data))
    out = run_proto_tool(["dec %x %d %s" % (f, len(d), d.hex() or "-") for f, d in frames])
    checked = 0
    for (fid, data), line in zip(frames, out):
        parts = line.split()
        if parts[0] == "unknown":
            assert fid not in ids[:10]
            continue
        rc = int(parts[1])
        try:
            msg = dbc.get_message_by_frame_id(fid)
        except KeyError:
            pytest.fail("decoded an ID the DBC does not have: %x" % fid)
        if len(data) != msg.length:
            assert rc == -2
            continue
        d = msg.decode(data, decode_choices=False)
        if parts[0] == "fb" and rc == 0:
            assert angdiff(float(parts[3]), d["pos_primary"]) < 1e-12
            assert (int(parts[5]), int(parts[6])) == (d["seq_echo"], d["state"])
            checked += 1
        elif parts[0] == "cmd":
            assert rc == 0 and abs(float(parts[5]) - d["vel_primary"]) < 1e-12
            checked += 1
    assert checked > 300
