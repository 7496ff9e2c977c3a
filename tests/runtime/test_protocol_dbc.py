"""The frames vsaexec sends and reads, encoded and decoded by the CANopen master
(executor/canopen/co_master.c, through co_tool.c built with ASan+UBSan), against
the DBC (executor/protocol/vsa.dbc) decoded by a third-party implementation,
cantools, both ways; the CiA 402 controlwords against python-canopen's
transition table (another independent implementation); refusals of frames
CANopen or our PDO plan does not allow; random frames. PROTOCOL.md "PDO plan",
"State machine"."""
import math
import random
import subprocess

import pytest

from conftest import BUILD

CO_TOOL = BUILD / "obj" / "runtime_tests" / "co_tool"
RAD_PER_COUNT = 2 * math.pi / 2 ** 20
STATES = ["NOT READY TO SWITCH ON", "SWITCH ON DISABLED", "READY TO SWITCH ON", "SWITCHED ON", "OPERATION ENABLED",
          "QUICK STOP ACTIVE", "FAULT REACTION ACTIVE", "FAULT"]
WANT = {"DISABLED": 0, "ENABLED": 1, "QUICK_STOP": 2}


def tool(lines):
    """Feed commands to co_tool, return its answer lines (one per command)."""
    out = subprocess.run([str(CO_TOOL)], input="\n".join(lines) + "\n", capture_output=True, text=True, check=True,
                         timeout=60).stdout
    res = out.splitlines()
    assert len(res) == len(lines), out[-500:]
    return res


def frames_of(line):
    """[(id, bytes)] of a co_tool frame line ("ID#HEX ..." or "-")."""
    if line == "-":
        return []
    return [(int(f.split("#")[0], 16), bytes.fromhex(f.split("#")[1])) for f in line.split()]


def test_dbc_lists_the_canopen_traffic(dbc):
    names = sorted(m.name for m in dbc.messages)
    want = ["NMT", "SYNC", "HB_EXEC"] + ["%s_D%d" % (k, n) for k in ("TPDO1", "TPDO2", "RPDO1", "RPDO2", "RPDO3",
                                                                      "EMCY", "HB") for n in (1, 2, 3)]
    assert names == sorted(want)
    for m in dbc.messages:
        assert not m.is_extended_frame and m.frame_id < 0x800


@pytest.mark.parametrize("seed", range(2))
def test_targets_decode_with_cantools(dbc, seed):
    """RPDO1 (and RPDO3) of each node: the counts vsaexec sends are cantools' values
    in rad at 2 pi / 2^20 per count, absolute, multi-turn, negative, at the int32 ends."""
    rng = random.Random(seed)
    cases = [(rng.randrange(3), rng.randrange(-2 ** 31, 2 ** 31), rng.randrange(-2 ** 31, 2 ** 31),
              rng.randrange(-2 ** 24, 2 ** 24), rng.randrange(-2 ** 24, 2 ** 24), rng.randrange(2)) for _ in range(300)]
    cases += [(0, 2 ** 31 - 1, -2 ** 31, 0, 0, 1), (2, 3 * 2 ** 20 + 12345, -7 * 2 ** 20, 1, -1, 0)]
    out = tool(["targets %d %d %d %d %d %d" % c for c in cases])
    for (k, p1, p2, v1, v2, vo), line in zip(cases, out):
        fr = frames_of(line)
        assert [f[0] for f in fr] == ([0x201 + k, 0x401 + k] if vo else [0x201 + k])
        d = dbc.get_message_by_frame_id(fr[0][0]).decode(fr[0][1])
        assert len(fr[0][1]) == 8
        assert d["target_position_1"] == pytest.approx(p1 * RAD_PER_COUNT, abs=1e-9)
        assert d["target_position_2"] == pytest.approx(p2 * RAD_PER_COUNT, abs=1e-9)
        if vo:
            dv = dbc.get_message_by_frame_id(fr[1][0]).decode(fr[1][1])
            assert dv["velocity_offset_1"] == pytest.approx(v1 * RAD_PER_COUNT, abs=1e-9)
            assert dv["velocity_offset_2"] == pytest.approx(v2 * RAD_PER_COUNT, abs=1e-9)


def test_positions_and_statuswords_encoded_by_cantools_decode(dbc):
    rng = random.Random(5)
    lines, cases = [], []
    for _ in range(200):
        n = rng.randrange(1, 4)
        p = (rng.uniform(-12867, 12867), rng.uniform(-12867, 12867))
        data = dbc.get_message_by_name("TPDO1_D%d" % n).encode({"position_actual_1": p[0], "position_actual_2": p[1]})
        cases.append(("pos", n, p))
        lines.append("dec %03X %s" % (0x180 + n, data.hex()))
    for n in (1, 2, 3):
        for sw in (0x0000, 0x0240, 0x0231, 0x0233, 0x1237, 0x0217, 0x021F, 0x0208, 0x0250, 0x2A37):
            sw2 = sw ^ 0x0200
            data = dbc.get_message_by_name("TPDO2_D%d" % n).encode({"statusword_1": sw, "statusword_2": sw2})
            cases.append(("sw", n, (sw, sw2)))
            lines.append("dec %03X %s" % (0x280 + n, data.hex()))
    import canopen.profiles.p402 as p402

    def state_of(sw):   # python-canopen's statusword masks
        for name, (mask, val) in p402.State402.SW_MASK.items():
            if sw & mask == val:
                return name
        return "UNKNOWN"
    for (kind, n, v), line in zip(cases, tool(lines)):
        parts = line.split()
        assert int(parts[1]) == n - 1
        if kind == "pos":
            assert parts[0] == "position" and parts[4] == "1"   # the SYNC it belongs to
            for a in (0, 1):
                assert abs(int(parts[2 + a]) * RAD_PER_COUNT - v[a]) <= RAD_PER_COUNT / 2 + 1e-9
        else:
            assert parts[0] == "status" and (int(parts[2]), int(parts[3])) == v
            for a in (0, 1):
                s = int(parts[4 + a])
                assert (STATES[s] if s < len(STATES) else "UNKNOWN") == state_of(v[a]), hex(v[a])


def test_controlwords_follow_the_cia402_transitions_of_python_canopen(dbc):
    """For every state and wanted state, the controlword the sequencer sends is the one
    python-canopen's transition table gives for the next legal transition toward it;
    Fault is left only with the reset request (0x80, transition 15), never by an enable."""
    import canopen.profiles.p402 as p402
    T = p402.State402.TRANSITIONTABLE
    toward_enabled = {"SWITCH ON DISABLED": "READY TO SWITCH ON", "READY TO SWITCH ON": "SWITCHED ON",
                      "SWITCHED ON": "OPERATION ENABLED", "QUICK STOP ACTIVE": "OPERATION ENABLED"}
    toward_disabled = {"SWITCH ON DISABLED": "READY TO SWITCH ON", "SWITCHED ON": "READY TO SWITCH ON",
                       "OPERATION ENABLED": "READY TO SWITCH ON", "QUICK STOP ACTIVE": "SWITCH ON DISABLED"}
    lines, cases = [], []
    for s, name in enumerate(STATES):
        for want in ("ENABLED", "DISABLED", "QUICK_STOP"):
            for reset in (0, 1):
                cases.append((name, want, reset))
                lines.append("cw 1 %d %d %d %d" % (s, s, WANT[want], reset))
    for (name, want, reset), line in zip(cases, tool(lines)):
        fr = frames_of(line)
        assert len(fr) == 1 and fr[0][0] == 0x302 and len(fr[0][1]) == 4
        d = dbc.get_message_by_frame_id(0x302).decode(fr[0][1])
        cw = d["controlword_1"]
        assert d["controlword_2"] == cw
        if name == "FAULT":
            assert cw == (T[("FAULT", "SWITCH ON DISABLED")] if reset else 0x0000), (name, want, reset)
        elif name in ("FAULT REACTION ACTIVE", "NOT READY TO SWITCH ON"):
            assert cw == 0x0000   # nothing to command: wait
        elif want == "ENABLED":
            nxt = toward_enabled.get(name)
            assert cw == (T[(name, nxt)] if nxt else p402.State402.CW_OPERATION_ENABLED), (name, hex(cw))
        elif want == "QUICK_STOP" and name == "OPERATION ENABLED":
            assert cw == T[("OPERATION ENABLED", "QUICK STOP ACTIVE")]
        elif want == "QUICK_STOP" and name == "QUICK STOP ACTIVE":
            assert cw == p402.State402.CW_QUICK_STOP   # stay
        else:
            nxt = toward_disabled.get(name)
            assert cw == (T[(name, nxt)] if nxt else p402.State402.CW_SHUTDOWN), (name, want, hex(cw))
        assert not (cw & 0x80) or (name == "FAULT" and reset), "a fault reset only when asked for"


def test_emcy_heartbeat_nmt_and_sync(dbc):
    codes = [0x0000, 0x5000, 0x8611, 0x8130, 0x8250, 0x4210, 0x8100, 0xFF01, 0x2310]
    lines = []
    for n, code in zip([1, 2, 3] * 3, codes):
        data = dbc.get_message_by_name("EMCY_D%d" % n).encode(
            {"error_code": code, "error_register": 0x81, "axis": n % 2, "manufacturer": 0})
        lines.append("dec %03X %s" % (0x80 + n, data.hex()))
    names = {0x0000: "NO_ERROR", 0x5000: "DEVICE_HARDWARE", 0x8611: "FOLLOWING_ERROR", 0x8130: "HEARTBEAT_ERROR",
             0x8250: "RPDO_TIMEOUT", 0x4210: "TEMPERATURE_DEVICE", 0x8100: "COMMUNICATION", 0xFF01: "DEVICE_SPECIFIC",
             0x2310: "CONTINUOUS_OVER_CURRENT"}
    for n, code, line in zip([1, 2, 3] * 3, codes, tool(lines)):
        kind, k, c, reg, axis, name = line.split()
        assert (kind, int(k), int(c), int(reg), int(axis), name) == ("emcy", n - 1, code, 0x81, n % 2, names[code])
    for n in (1, 2, 3):
        for st in (0, 4, 5, 127):
            data = dbc.get_message_by_name("HB_D%d" % n).encode({"nmt_state": st})
            assert len(data) == 1
            assert tool(["dec %03X %s" % (0x700 + n, data.hex())])[0] == "hb %d %d" % (n - 1, st)
    out = tool(["sync", "nmt 1 0", "nmt 130 2", "nmt 128 1", "hb"])
    assert frames_of(out[0]) == [(0x080, b"")]
    assert dbc.get_message_by_name("SYNC").length == 0
    for line, (cs, node) in zip(out[1:4], [(1, 1), (130, 3), (128, 2)]):
        fid, data = frames_of(line)[0]
        d = dbc.decode_message(fid, data, decode_choices=False)
        assert fid == 0 and (d["command"], d["node"]) == (cs, node)
    fid, data = frames_of(out[4])[0]
    assert fid == 0x77F and dbc.decode_message(fid, data, decode_choices=False)["nmt_state"] == 5


def test_frames_the_plan_does_not_allow_are_refused():
    out = tool(["dec 181 00000000000000",        # TPDO1 with 7 bytes
                "dec 282 000000",                # TPDO2 with 3
                "dec 083 0000000000",            # EMCY with 5
                "dec 701 0505",                  # heartbeat with 2
                "dec 702 03",                    # heartbeat with a state CANopen does not define
                "dec 583 00000000000000",        # SDO with 7
                "dec 184 0000000000000000",      # TPDO1 of a node we do not drive
                "dec 080 -",                     # a SYNC we did not send: another master
                "dec 000 0100",                  # an NMT command: another master
                "dec 201 0000000000000000",      # an RPDO1 to our node 1: another master
                "dec 381 00000000000000"])       # TPDO3 (disabled by our configuration)
    assert out == ["bad", "bad", "bad", "bad", "bad", "bad", "foreign", "other_master", "other_master",
                   "other_master", "foreign"]


def test_random_frames_decode_as_cantools_says(dbc):
    """Random identifiers around ours, lengths and payloads through the decoder (ASan+UBSan):
    never crashes; what it takes as positions or statuswords agrees with cantools."""
    rng = random.Random(11)
    ids = [0x000, 0x080, 0x081, 0x082, 0x083, 0x181, 0x182, 0x183, 0x281, 0x282, 0x283, 0x201, 0x301, 0x581,
           0x701, 0x702, 0x703, 0x77F, 0x184, 0x7FF, 0x481]
    frames = []
    for _ in range(3000):
        fid = rng.choice(ids)
        dlc = rng.choice([0, 1, 2, 4, 7, 8, 8, 8])
        frames.append((fid, bytes(rng.randrange(256) for _ in range(dlc))))
    out = tool(["dec %03X %s" % (f, d.hex() or "-") for f, d in frames])
    checked = 0
    for (fid, data), line in zip(frames, out):
        parts = line.split()
        if parts[0] == "position":
            d = dbc.get_message_by_frame_id(fid).decode(data)
            assert len(data) == 8
            assert abs(int(parts[2]) * RAD_PER_COUNT - d["position_actual_1"]) < 1e-9
            checked += 1
        elif parts[0] == "status":
            d = dbc.get_message_by_frame_id(fid).decode(data)
            assert (int(parts[2]), int(parts[3])) == (d["statusword_1"], d["statusword_2"])
            checked += 1
        elif parts[0] == "bad":
            known = {m.frame_id: m for m in dbc.messages}
            if fid in known:   # (SDO answers are not in the DBC: CiA 301 says 8 bytes)
                assert len(data) != known[fid].length or 0x701 <= fid <= 0x703, (hex(fid), data.hex())
            else:
                assert 0x581 <= fid <= 0x5FF and len(data) != 8
    assert checked > 300
