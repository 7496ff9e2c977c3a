#!/usr/bin/env python3
"""Loop-timing bench (`make bench`): vsaexec at 1 kHz against vsafw on the
user-space loopback bus, side by side with cyclictest (rt-tests) run the same way
at the same time on the same machine: SCHED_FIFO 80, 1 ms period, memory locked,
/dev/cpu_dma_latency held at 0, each pinned to one CPU. BENCH_ROUNDS rounds
(default 4) of BENCH_S seconds (default 10) with the CPUs swapped after each, so
neither program keeps the quieter CPU, nor the quieter stretch of a machine whose
load changes by the minute. Reports wake-up latency p50/p99/max of both, the
ratio of the p99s per round and over all (mean p99 over mean p99), and explains every vsaexec overrun (a wake-up a whole tick late,
due at d, awake at w).

The witnesses: a probe on each CPU (tests/runtime/wake_probe.c, a 1 ms periodic
thread as cyclictest's, SCHED_FIFO 79: below vsaexec and cyclictest, so neither
is disturbed), which records the due and wake-up time of every sample. A CPU is
*held* at time t when a probe sample due before t woke after it: the CPU did not
serve the timer wake-ups it owed (the hypervisor took it, or an interrupt or a
kernel thread held it). Since the probe's period is one tick and the overrun at
least a tick long, a sample of it fell due within [d, w], or an earlier one was
still waiting (the probe skips the periods a late sample missed); on a CPU that
served its timers that sample woke at once, while vsaexec still waited.

  own work   the tick before it worked longer than a tick (vsaexec's fault);
  shared     vsaexec's CPU was held at w (its probe's last sample due by
             w - 50 us woke only at w - 50 us or later: vsaexec, of higher
             priority, ran first) and the other CPU was held at w or halfway
             through [d, w]: a stall of the machine;
  its CPU    vsaexec's CPU held at w, the other one not: that CPU stalled;
  alone      none of these: vsaexec alone woke late, unexplained.

Writes build/bench/runtime_loop.json. The machine is shared and noisy: read the
ratios, not the absolute numbers."""
import bisect
import csv
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = ROOT / "build" / "bin"
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
sys.path.insert(0, str(ROOT / "tests" / "hil"))
import hilcheck  # noqa: E402  (the summary line's parser)

TICK_US = 1000
PROBE = ROOT / "build" / "obj" / "runtime_tests" / "wake_probe"


def pct(sorted_vals, p):
    if not sorted_vals:
        return 0
    k = max(0, min(len(sorted_vals) - 1, int(p * len(sorted_vals) + 0.999999) - 1))
    return sorted_vals[k]


def parse_cyclictest(text):
    """{cycle: latency us} from cyclictest -v ('thread: cycle: latency' lines; a cycle may be missing)."""
    lat = {}
    for line in text.splitlines():
        parts = line.replace(":", " ").split()
        if len(parts) == 3 and all(p.isdigit() for p in parts):
            lat[int(parts[1])] = int(parts[2])
    return lat


HOLD_SLACK_NS = 50_000   # clock reads and the order of two wake-ups from one interrupt


class Probe:
    """One wake_probe's samples: (due ns, wake ns), due ascending."""

    def __init__(self, text):
        rows = [line.split(",") for line in text.splitlines()[1:] if line.strip()]
        self.due = [int(d) for d, _w in rows]
        self.wake = [int(w) for _d, w in rows]

    def around(self, t0, t1):
        """[(due - t0 us, latency us)] of the samples due within [t0 - 3 ms, t1 + 3 ms], and the
        one before (which may still have been waiting)."""
        i = max(bisect.bisect_left(self.due, t0 - 3_000_000) - 1, 0)
        j = bisect.bisect_right(self.due, t1 + 3_000_000)
        return [((self.due[k] - t0) // 1000, (self.wake[k] - self.due[k]) // 1000) for k in range(i, j)]

    def held(self, t):
        """True if the last sample due by t - HOLD_SLACK_NS woke at t - HOLD_SLACK_NS or later
        (the probe skips the periods a late sample missed, so one sample spans a stall)."""
        lim = t - HOLD_SLACK_NS
        k = bisect.bisect_right(self.due, lim) - 1
        return k >= 0 and self.wake[k] >= lim


def explain(overruns, other, same, unexplained=None):
    """Classify each vsaexec overrun (late wake-up) by the module docstring's causes;
    the unexplained ones are appended to `unexplained` when given."""
    counts = {"own work": 0, "shared": 0, "its CPU": 0, "alone": 0}
    for o in overruns:
        w = o["wake_ns"]
        d = w - o["late_us"] * 1000
        if o["prev_work_us"] >= TICK_US:
            counts["own work"] += 1
        elif same.held(w):
            shared = other.held(w) or other.held((d + w) // 2)
            counts["shared" if shared else "its CPU"] += 1
        else:
            counts["alone"] += 1
            if unexplained is not None:   # with the witnesses' samples around it, for a reader
                unexplained.append(dict(o, same_cpu=same.around(d, w), other_cpu=other.around(d, w)))
    return counts


def one_round(dur, table, exec_cpu, ct_cpu, tmp):
    bus = "bench%d_%d" % (os.getpid(), exec_cpu)
    tlog = os.path.join(tmp, "overruns_%d.csv" % exec_cpu)

    def probe(cpu):
        return subprocess.Popen([str(PROBE), "--cpu", str(cpu), "--prio", "79", "--interval-us", str(TICK_US),
                                 "--duration", str(dur + 3)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
    probes = [probe(exec_cpu), probe(ct_cpu)]      # witnesses from before vsaexec starts to after it ends
    fw = subprocess.Popen([str(BIN / "vsafw"), "--can", "loop:" + bus, "--no-rt"], stdout=subprocess.PIPE, text=True)
    time.sleep(0.3)
    ex = subprocess.Popen([str(BIN / "vsaexec"), "--table", table, "--can", "loop:" + bus, "--lcm", "none",
                           "--period", "2", "--duration", str(dur), "--quiet", "--prio", "80",
                           "--cpu", str(exec_cpu), "--timing-log", tlog],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ct = subprocess.Popen(["cyclictest", "-m", "-p", "80", "-i", "1000", "-D", str(int(dur)), "-q", "-v", "-t", "1",
                           "-a", str(ct_cpu)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = ex.communicate(timeout=dur + 60)
    cout, _ = ct.communicate(timeout=dur + 60)
    pouts = []
    for pr in probes:
        pout, perr = pr.communicate(timeout=dur + 60)
        if pr.returncode:
            raise RuntimeError("wake_probe failed: " + perr)
        pouts.append(pout)
    fw.terminate()
    fw.communicate(timeout=10)
    s = hilcheck.parse_summary(out, "vsaexec")
    if not s:
        raise RuntimeError("vsaexec failed: " + err[-2000:])
    with open(tlog) as f:
        overruns = [{k: int(v) for k, v in r.items()} for r in csv.DictReader(f)]
    ct_lat = parse_cyclictest(cout)
    same, other = Probe(pouts[0]), Probe(pouts[1])
    alone = []
    counts = explain(overruns, other, same, alone)
    cs = sorted(ct_lat.values())
    r = {"exec_cpu": exec_cpu, "cyclictest_cpu": ct_cpu,
         "vsaexec": {k: float(s[k]) for k in ("late_p50_us", "late_p99_us", "late_max_us", "overruns",
                                              "overrun_events", "ticks", "work_max_us")},
         "cyclictest": {"samples": len(cs), "p50_us": pct(cs, 0.5), "p99_us": pct(cs, 0.99),
                        "max_us": cs[-1] if cs else 0},
         "overrun_causes": counts, "overruns_logged": len(overruns), "unexplained": alone}
    r["ratio_p99"] = r["vsaexec"]["late_p99_us"] / max(r["cyclictest"]["p99_us"], 1)
    return r


def main():
    dur = float(os.environ.get("BENCH_S", "10"))
    n_rounds = max(2, int(os.environ.get("BENCH_ROUNDS", "4")))
    if not shutil.which("cyclictest"):
        print("bench: cyclictest (rt-tests) is missing: run make deps")
        return 1
    import paths
    with tempfile.TemporaryDirectory() as d:
        csvp, table = os.path.join(d, "p.csv"), os.path.join(d, "t.bin")
        paths.write_csv(csvp, "nominal")
        mk = ROOT / "build" / "obj" / "runtime_tests" / "mktable"
        subprocess.run([str(mk), csvp, table], check=True, capture_output=True)
        ncpu = os.cpu_count() or 1
        pairs = [(0, 1 % ncpu) if k % 2 == 0 else (1 % ncpu, 0) for k in range(n_rounds)]
        rounds = [one_round(dur, table, a, b, d) for a, b in pairs]
    v99 = sorted(r["vsaexec"]["late_p99_us"] for r in rounds)
    c99 = sorted(r["cyclictest"]["p99_us"] for r in rounds)
    res = {"duration_s_per_round": dur, "rounds": rounds,
           "ratio_p99_over_rounds": (sum(v99) / len(v99)) / max(sum(c99) / len(c99), 1)}
    causes = {k: sum(r["overrun_causes"][k] for r in rounds) for k in rounds[0]["overrun_causes"]}
    res["overrun_causes"] = causes
    outd = ROOT / "build" / "bench"
    outd.mkdir(parents=True, exist_ok=True)
    (outd / "runtime_loop.json").write_text(json.dumps(res, indent=1))
    print("runtime loop bench (%d rounds of %.0f s at 1 kHz, vsaexec vs vsafw on loop:, cyclictest alongside on the "
          "other CPU, both SCHED_FIFO 80, mlockall, DMA latency 0):" % (len(rounds), dur))
    for r in rounds:
        v, c = r["vsaexec"], r["cyclictest"]
        print("  vsaexec on CPU %d: wake-up late p50 %4.0f  p99 %5.0f  max %6.0f us; %d overruns (%d late wake-ups) "
              "in %d ticks; longest tick %.0f us" % (r["exec_cpu"], v["late_p50_us"], v["late_p99_us"],
                                                     v["late_max_us"], v["overruns"], v["overrun_events"],
                                                     v["ticks"], v["work_max_us"]))
        print("  cyclictest CPU %d: latency      p50 %4.0f  p99 %5.0f  max %6.0f us (%d samples)   p99 ratio %.2f" % (
            r["cyclictest_cpu"], c["p50_us"], c["p99_us"], c["max_us"], c["samples"], r["ratio_p99"]))
    print("  ratio of p99 (vsaexec / cyclictest), all rounds: %.2f" % res["ratio_p99_over_rounds"])
    print("  late wake-ups explained: own work %d, both CPUs held (the machine stalled) %d, vsaexec's CPU "
          "held %d, unexplained %d" % (causes["own work"], causes["shared"],
                                                                      causes["its CPU"], causes["alone"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
