"""vsaexec over LCM, in a private network namespace with only loopback
(ENVIRONMENT.md): state publishing, control messages accepted and rejected
(malformed, unknown, out of range, wrong target, stale run id), hot swap, hold
and resume (also after a drive's EMCY: FAULT_RESET, then RESUME's ramp), the
drives' NMT and CiA 402 states and the EMCY by name in the state, recorded with
lcm-logger and the log decoded with the project's types. Spec: SYSTEM.md "LCM";
executor/linux/README.md "LCM" (run id, --name, TTL 0)."""
import os
import shutil
import subprocess
import sys

import pytest

import hilcheck
import lcmlog
from conftest import BIN, BUILD, RTCTL, command_periods

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, str(BUILD / "lcmgen" / "python"))
MODE = {n: i for i, n in enumerate(["INIT", "WAIT_FEEDBACK", "READY", "RAMP_IN", "RUN", "STOPPING", "STOPPED",
                                    "HOLD", "FAULT"])}
NETNS = "ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; "


@pytest.fixture(scope="module")
def out(tables, tmp_path_factory):
    if shutil.which("unshare") is None or shutil.which("lcm-logger") is None:
        pytest.skip("needs unshare and lcm-logger")
    if subprocess.run(["unshare", "-n", "true"], capture_output=True).returncode != 0:
        pytest.skip("cannot create a network namespace here (needs root or user namespaces)")
    d = tmp_path_factory.mktemp("lcm")
    args = [str(d), str(BIN), str(RTCTL), str(tables["nominal"]), str(tables["bump"]), str(tables["offset"]),
            str(tables["corrupt"])]
    cmd = NETNS + "sh " + os.path.join(HERE, "lcm_scenario.sh") + " " + " ".join(args)
    r = subprocess.run(["unshare", "-n", "sh", "-c", cmd], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return d


def steps(d):
    res = {}
    for line in (d / "steps.env").read_text().splitlines():
        if "=" in line:
            k, v = line.split("=", 1)
            res[k] = int(v)
    return res


def text(d, n):
    return (d / (n + ".txt")).read_text()


def decoded(d):
    from vsa import can_command_t, can_feedback_t, control_reply_t, control_t, exec_state_t
    types = {"state": exec_state_t, "cmd": can_command_t, "fb": can_feedback_t,
             "control": control_t, "control_reply": control_reply_t}
    msgs, undecodable = {}, []
    for _num, ts, ch, data in lcmlog.events(str(d / "lcm.log")):
        name, _, kind = ch.partition(".")
        if ch == "LCM_SELF_TEST":   # liblcm's own udpm self test
            continue
        try:
            m = types[kind].decode(data)
        except Exception:
            undecodable.append(ch)
            continue
        msgs.setdefault(ch, []).append((ts, m))
    return msgs, undecodable


def test_control_messages_accepted_and_rejected(out):
    st = steps(out)
    expect = {"run": 0, "period_ok": 0, "period_short": 1, "stale_id": 1, "wrong_target": 1, "unknown": 1,
              "garbage": 1, "swap_ok": 0, "swapped": 0, "swap_offset": 1, "swap_corrupt": 1, "hold": 0,
              "held": 0, "resume": 0, "rerun": 0, "stop": 0, "stopped": 0}
    got = {k: st.get(k + "_rc") for k in expect}
    assert got == expect, {k: text(out, k) for k in expect if got[k] != expect[k]}
    assert "stale or wrong run_id" in text(out, "stale_id")
    assert "wrong target" in text(out, "wrong_target")
    assert "unknown command" in text(out, "unknown")
    assert "malformed" in text(out, "garbage") and "command=-1" in text(out, "garbage")
    assert "too short" in text(out, "period_short")
    assert "not continuous" in text(out, "swap_offset")
    assert "refused" in text(out, "swap_corrupt")
    final = dict(kv.split("=", 1) for kv in text(out, "final").split()[1:] if "=" in kv)
    assert int(final["ctrl_rejected"]) == 7 and int(final["ctrl_accepted"]) == 5, final
    assert int(final["table_swaps"]) == 1 and int(final["table_swaps_refused"]) == 2, final
    before = dict(kv.split("=", 1) for kv in text(out, "before").split()[1:] if "=" in kv)
    assert before["table_crc"] != final["table_crc"], "the swapped-in table runs"
    assert st["execA_exit"] == 0, (out / "execA.err").read_text()


def test_log_decodes_and_shows_the_run(out):
    msgs, undecodable = decoded(out)
    assert undecodable == ["rt1.control"], "only the deliberately malformed control message: %r" % undecodable
    for ch in ("rt1.state", "rt1.cmd", "rt1.fb", "rt1.control", "rt1.control_reply"):
        assert ch in msgs, sorted(msgs)
    states = [m for _t, m in msgs["rt1.state"]]
    run_ids = {m.run_id for m in states}
    assert len(run_ids) >= 2   # two executor processes (scenarios A and B), one run id each
    a = [m for m in states if m.run_id == states[0].run_id]
    modes = [m.mode for m in a]
    seq = [x for i, x in enumerate(modes) if i == 0 or modes[i - 1] != x]
    # (WAIT_FEEDBACK lasts about one command period: a 50 Hz state stream rarely shows it)
    want = [MODE[n] for n in ("RAMP_IN", "RUN", "HOLD", "RAMP_IN", "RUN", "STOPPING", "STOPPED")]
    it = iter(seq)
    assert all(w in it for w in want), seq   # in this order
    assert {round(m.period_target_s, 6) for m in a} >= {0.5, 0.7}
    held = [m for m in a if m.mode == MODE["HOLD"]]
    assert held and all(m.fault_bits & 512 for m in held), "an operator hold is reported as HOLD_REQUEST"
    run = [m for m in a if m.mode == MODE["RUN"] and m.cycle >= 1]
    assert max(max(abs(e) for e in m.track_err) for m in run) < 0.05
    # the drives while running: OPERATIONAL, every axis Operation enabled, no EMCY
    assert all(list(m.nmt_state) == [5, 5, 5] and list(m.axis_state) == [4] * 6 for m in run)
    assert all(list(m.node_id) == [1, 2, 3] and list(m.emcy_name) == ["NO_ERROR"] * 3 for m in run)
    assert all((m.statusword[0] & 0x6F) == 0x27 for m in run)
    assert all(m.name == "rt1" for m in a)
    replies = [m for _t, m in msgs["rt1.control_reply"] if m.run_id == states[0].run_id]
    assert sum(1 for r in replies if not r.accepted) == 7
    # the command messages carry what went on the bus
    cmds = [m for _t, m in msgs["rt1.cmd"]]
    assert any(m.enable == 0b010101 for m in cmds), "ENABLE requested for all joints"


def test_fault_reset_then_resume_after_a_drive_fault(out):
    st = steps(out)
    assert st["b_hold_rc"] == 0, text(out, "b_hold")
    assert "fault_bits=0x8002" in text(out, "b_hold"), "JOINT_FAULT | EMCY"
    assert st["b_resume_early_rc"] == 1 and "FAULT_RESET" in text(out, "b_resume_early"), \
        "RESUME refused while a fault is latched: " + text(out, "b_resume_early")
    assert st["b_reset_early_rc"] == 1, "FAULT_RESET refused while the drive's cause persists: " + text(out, "b_reset_early")
    assert st["b_reset_rc"] == 0, text(out, "b_reset")
    # the reset moves nothing: still HOLD, no fault latched
    assert "mode=HOLD" in text(out, "b_reset_state") and "fault_bits=0x0" in text(out, "b_reset_state"), \
        text(out, "b_reset_state")
    assert st["b_resume_rc"] == 0, text(out, "b_resume")
    assert st["b_rerun_rc"] == 0 and "fault_bits=0x0" in text(out, "b_rerun")
    err = (out / "execB.err").read_text()
    assert "node 2 (joint 2): EMCY 0x5000 DEVICE_HARDWARE" in err and "EMCY 0x0000 NO_ERROR" in err


def test_the_state_names_the_emcy_and_the_drive_states(out):
    """Scenario B in the log: while held, joint 2's drive is named with its EMCY code and
    name and its axes in Fault; after the resume its error is reset."""
    msgs, _ = decoded(out)
    states = [m for _t, m in msgs["rt1.state"]]
    b_id = next(m.run_id for m in states if m.fault_bits & 32768)
    b = [m for m in states if m.run_id == b_id]
    held = [m for m in b if m.mode == MODE["HOLD"] and m.fault_bits & 32768]
    assert held, "EMCY (32768) published while held"
    m = held[-1]
    assert m.emcy_code[1] == 0x5000 and m.emcy_name[1] == "DEVICE_HARDWARE" and m.emcy_register[1] & 1
    assert m.joint_faults[1] & 16 and m.joint_state[1] == 3     # NODE_F_EMCY, FAULT
    assert any(x.axis_state[1] == 7 and x.axis_state[4] == 7 for x in held), "both axes of drive 2 in Fault"
    assert m.emcy_code[0] == 0 and m.joint_faults[0] == 0
    after = [x for x in b if x.mode == MODE["RUN"] and x.utime > m.utime]
    assert after and after[-1].emcy_code[1] == 0 and after[-1].emcy_name[1] == "NO_ERROR"


def test_bus_off_freezes_then_one_fault_reset_and_resume(out, dbc):
    """Scenario F: bus-off freezes the set-point (HOLD, CAN_BUS 0x10); while frozen the
    drives are sent the targets they have, and the core's held set-point mirrors their
    measured positions (executor/linux/README.md "The bus fails"); one FAULT_RESET
    clears the fault (the bus works again), RESUME ramps from where the drives stand
    and runs. On the bus no target moves by more than vmax x 2 ms between SYNCs,
    through the freeze, the reset and the resume's ramp."""
    import numpy as np
    st = steps(out)
    assert st["f_run_rc"] == 0 and st["f_busoff_rc"] == 0, st
    assert st["f_hold_rc"] == 0, text(out, "f_hold")
    held = dict(kv.split("=", 1) for kv in text(out, "f_held").split()[1:] if "=" in kv)
    assert int(held["fault_bits"], 0) & 16 and held["mode"] == "HOLD", held
    assert st["f_reset_rc"] == 0, text(out, "f_reset")
    assert "fault_bits=0x0" in text(out, "f_reset_state"), "one FAULT_RESET clears CAN_BUS: " + text(out, "f_reset_state")
    assert st["f_resume_rc"] == 0, text(out, "f_resume")
    assert st["f_rerun_rc"] == 0 and st["f_cycle_rc"] == 0, text(out, "f_rerun") + text(out, "f_cycle")
    assert "fault_bits=0x0" in text(out, "f_cycle"), text(out, "f_cycle")
    per = [p for p in command_periods(dbc, hilcheck.read_candump(str(out / "busF.log"))[0]) if p[3]]
    steps_ = [np.abs(p1 - p0).max() for (s0, p0, _e0, _c0), (s1, p1, _e1, _c1) in zip(per, per[1:]) if s1 - s0 == 1]
    msgs, _ = decoded(out)
    states = [m for _t, m in msgs["rt1.state"]]
    f_id = next(m.run_id for m in states if m.fault_bits & 16)
    frozen = [m for m in states if m.run_id == f_id and m.mode == MODE["HOLD"] and m.fault_bits & 16]
    mirror = max(abs(m.cmd_pos[c] - m.meas_pos[c]) for m in frozen for c in range(6))
    print("scenario F: %d command periods, max target step %.4g rad (bound %.4g); %d frozen states, held set-point "
          "within %.3g rad of the measurement" % (len(per), max(steps_), 10.0 * 0.002 * 1.001, len(frozen), mirror))
    assert len(per) > 500 and max(steps_) <= 10.0 * 0.002 * 1.001
    assert frozen and mirror <= 1.5 * hilcheck.RAD_PER_COUNT


def test_ttl_above_zero_is_warned_about(out):
    t = text(out, "execC")
    assert "WARNING" in t and "ttl=1" in t


def test_period_change_and_swap_without_a_jump_on_the_bus(out, dbc):
    """The bus of scenario A (period 0.5 -> 0.7 s, hot swap, hold, resume, stop),
    decoded with cantools: consecutive targets never move a channel by more than
    vmax * 2 ms, whatever the loop's timing (a stall slips the phase), and the speed
    they imply (their difference over the command period; no velocity offset goes
    on the bus at 500 Hz) changes by a bounded step, also into HOLD (a quick stop),
    except around a late wake-up (the SYNC that follows it comes late, so the step
    per SYNC is short there and back after it: two outliers per late wake-up)."""
    import numpy as np
    per = [p for p in command_periods(dbc, hilcheck.read_candump(str(out / "busA.log"))[0]) if p[3]]
    assert len(per) > 1000
    dpos, dvel, vel = [], [], []
    for (s0, p0, _e0, _c0), (s1, p1, _e1, _c1) in zip(per, per[1:]):
        if s1 - s0 != 1:
            vel.append(None)
            continue
        dpos.append(np.abs(p1 - p0).max())
        vel.append((p1 - p0) / 0.002)
    for v0, v1 in zip(vel, vel[1:]):
        if v0 is None or v1 is None:
            continue
        if np.any(np.abs(v1) > 1e-2) or np.all(np.abs(v0) <= 1e-2):   # not the step into HOLD
            dvel.append(np.abs(v1 - v0).max())
    final = dict(kv.split("=", 1) for kv in text(out, "final").split()[1:] if "=" in kv)
    over = int(final["overruns"])   # ticks missed: at least one per late wake-up
    big_pos = sum(1 for x in dpos if x > 10.0 * 0.002 * 1.001)
    big_vel = sum(1 for x in dvel if x > 0.5)
    print("scenario A bus: %d command periods, max position step %.4g rad, max speed step %.4g rad/s, "
          "overruns %d" % (len(per), max(dpos), max(dvel), over))
    assert big_pos == 0
    assert big_vel <= 2 * over


def test_start_is_answered_with_the_joint_that_was_not_ready(out):
    """A drive in fault from power-up: the START over LCM is not answered 'ok' when the core
    takes it, but once WAIT_FEEDBACK gives up, refused with the joint named (--start-timeout)."""
    st = steps(out)
    assert st["e_ready_rc"] == 0, text(out, "e_ready")
    assert st["e_start_rc"] == 1, text(out, "e_start")
    assert "joint(s) 2 not ready" in text(out, "e_start") and "1 s" in text(out, "e_start"), text(out, "e_start")
    assert "mode=READY" in text(out, "e_after") and "fault_bits=0x" in text(out, "e_after")
    assert "start refused: joint(s) 2 not ready" in (out / "execE.err").read_text()


def test_wait_start_waits_for_an_lcm_start(out):
    st = steps(out)
    assert st["d_ready_rc"] == 0 and "mode=READY" in text(out, "d_still_ready")
    assert st["d_start_rc"] == 0 and st["d_run_rc"] == 0
    assert st["d_start_again_rc"] == 1 and "not allowed" in text(out, "d_start_again")
    assert st["execD_exit"] == 0
