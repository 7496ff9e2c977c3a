"""The runtime's threads and memory under sanitizers (the runtime's threads
also run under ThreadSanitizer in one test; memory errors under
ASan/UBSan): a sanitized vsaexec driven over LCM through start, period change,
hot swap (accepted and refused), malformed and stale control, hold, resume,
stop, against the ASan build of vsafw. Fails on any sanitizer report."""
import os
import subprocess

import pytest

from conftest import BUILD, RTCTL

HERE = os.path.dirname(os.path.abspath(__file__))
NETNS = "ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; "


@pytest.mark.parametrize("san", ["asan", "tsan"])
def test_runtime_under_sanitizer(tables, tmp_path, san):
    if subprocess.run(["unshare", "-n", "true"], capture_output=True).returncode != 0:
        pytest.skip("cannot create a network namespace here")
    exe = BUILD / san / "bin" / "vsaexec"
    fw = BUILD / "asan" / "bin" / "vsafw"
    args = [str(tmp_path), str(exe), str(fw), str(RTCTL), str(tables["nominal"]), str(tables["bump"]),
            str(tables["offset"])]
    env = dict(os.environ, TSAN_OPTIONS="halt_on_error=1 exitcode=66", ASAN_OPTIONS="detect_leaks=1")
    r = subprocess.run(["unshare", "-n", "sh", "-c", NETNS + "sh " + os.path.join(HERE, "san_scenario.sh") + " " +
                        " ".join(args)], capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, r.stderr
    st = dict(l.split("=") for l in (tmp_path / "steps.env").read_text().split())
    err = (tmp_path / "exec.err").read_text() + (tmp_path / "fw.err").read_text()
    assert "Sanitizer" not in err and "runtime error" not in err, err[-4000:]
    expect = {"run_rc": "0", "period_rc": "0", "swap_rc": "0", "swap_bad_rc": "1", "garbage_rc": "1",
              "stale_rc": "1", "hold_rc": "0", "resume_rc": "0", "rerun_rc": "0", "stop_rc": "0",
              "stopped_rc": "0", "exec_exit": "0", "fw_exit": "0"}
    got = {k: st.get(k) for k in expect}
    assert got == expect, (got, err[-3000:])
