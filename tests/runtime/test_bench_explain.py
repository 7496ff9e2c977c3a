"""The loop bench's explanation of late wake-ups (tests/runtime/bench_loop.py):
that it can tell a late vsaexec alone from a stalled CPU, on made-up witnesses
and on a real run where vsaexec alone is stopped while its CPU's probe runs."""
import os
import signal
import subprocess
import tempfile
import time

import bench_loop
import paths
from conftest import BIN, BUILD

MS = 1_000_000


def probe_text(samples):
    return "due_ns,wake_ns\n" + "".join("%d,%d\n" % s for s in samples)


def overrun(due_ms, late_ms, prev_work_us=20):
    return {"wake_ns": int((due_ms + late_ms) * MS), "late_us": int(late_ms * 1000), "prev_work_us": prev_work_us,
            "missed": int(late_ms)}


def test_made_up_witnesses_name_each_cause():
    """A 2 ms late wake-up at 100 ms: the probe sample due at 100.5 ms woke at once
    (alone), woke with vsaexec (its CPU), and so did the other CPU's (shared); a
    long tick before it is vsaexec's own work."""
    on_time = bench_loop.Probe(probe_text([(k * MS, k * MS + 5000) for k in range(90, 110)]))
    held = bench_loop.Probe(probe_text([(k * MS, k * MS + 5000) for k in range(90, 100)] +
                                       [(int(100.5 * MS), 102 * MS + 10_000)] +
                                       [(k * MS, k * MS + 5000) for k in range(103, 110)]))
    o = overrun(100, 2)
    assert bench_loop.explain([o], on_time, on_time) == {"own work": 0, "shared": 0, "its CPU": 0, "alone": 1}
    assert bench_loop.explain([o], on_time, held) == {"own work": 0, "shared": 0, "its CPU": 1, "alone": 0}
    assert bench_loop.explain([o], held, held) == {"own work": 0, "shared": 1, "its CPU": 0, "alone": 0}
    assert bench_loop.explain([overrun(100, 2, 1500)], on_time, on_time)["own work"] == 1
    # a sample that woke 60 us before vsaexec did was served: not a held CPU
    early = bench_loop.Probe(probe_text([(int(100.5 * MS), 102 * MS - 60_000)]))
    assert bench_loop.explain([o], on_time, early)["alone"] == 1


def stopped_run():
    """One run of vsaexec (SCHED_FIFO 80) beside the probe (79) on CPU 0, vsaexec
    held by SIGSTOP for 30 ms at 1.2 s: (its latest wake-up, the probe's log)."""
    with tempfile.TemporaryDirectory() as d:
        csvp, table, tlog = (os.path.join(d, f) for f in ("p.csv", "t.bin", "overruns.csv"))
        paths.write_csv(csvp, "nominal")
        subprocess.run([str(BUILD / "obj" / "runtime_tests" / "mktable"), csvp, table], check=True,
                       capture_output=True)
        bus = "explain%d" % os.getpid()
        pr = subprocess.Popen([str(bench_loop.PROBE), "--cpu", "0", "--prio", "79", "--interval-us", "1000",
                               "--duration", "4"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        fw = subprocess.Popen([str(BIN / "vsafw"), "--can", "loop:" + bus, "--no-rt"], stdout=subprocess.PIPE,
                              text=True)
        time.sleep(0.3)
        ex = subprocess.Popen([str(BIN / "vsaexec"), "--table", table, "--can", "loop:" + bus, "--lcm", "none",
                               "--period", "2", "--duration", "2", "--quiet", "--prio", "80", "--cpu", "0",
                               "--overrun-periods", "100", "--watchdog-periods", "100", "--timing-log", tlog],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(1.2)
        ex.send_signal(signal.SIGSTOP)
        time.sleep(0.03)
        ex.send_signal(signal.SIGCONT)
        out, err = ex.communicate(timeout=30)
        fw.terminate()
        fw.communicate(timeout=10)
        pout, perr = pr.communicate(timeout=30)
        assert ex.returncode == 0 and pr.returncode == 0, err + perr
        import csv
        with open(tlog) as f:
            overruns = [{k: int(v) for k, v in r.items()} for r in csv.DictReader(f)]
    stall = max(overruns, key=lambda o: o["late_us"])
    assert stall["late_us"] >= 25_000, overruns
    return stall, pout


def test_vsaexec_stopped_alone_is_unexplained():
    """SIGSTOP holds vsaexec alone for 30 ms while the probe on its CPU runs on
    time: its late wake-up must come out unexplained. A stop that lands inside a
    tick's work instead of its sleep makes that tick long, which the classifier
    rightly calls own work: such a run does not pose the question and is run
    again (at most 4 runs). Skipped nowhere: the runtime tests run as root (RT)."""
    for _ in range(4):
        stall, pout = stopped_run()
        if stall["prev_work_us"] < bench_loop.TICK_US:
            break
    assert stall["prev_work_us"] < bench_loop.TICK_US, "in 4 runs the stop landed in a tick's work each time: %r" % stall
    same = bench_loop.Probe(pout)
    alone = []
    bench_loop.explain([stall], same, same, alone)
    assert [dict((k, a[k]) for k in stall) for a in alone] == [stall], "vsaexec stopped alone for 30 ms, classified as explained: %r" % stall
