#!/usr/bin/env python3
"""Loop-timing bench (`make bench`): vsaexec at 1 kHz against vsafw on the
user-space loopback bus, side by side with cyclictest (rt-tests) run the same way
at the same time on the same machine: SCHED_FIFO 80, 1 ms period, memory locked,
/dev/cpu_dma_latency held at 0, each pinned to one CPU. Two rounds of BENCH_S
seconds (default 20) with the CPUs swapped, so neither program keeps the quieter
CPU. Reports wake-up latency p50/p99/max of both, the ratio of the p99s per round
and over both, and explains every vsaexec overrun (a wake-up a whole tick late):

  own work   the tick before it worked longer than a tick (vsaexec's fault);
  shared     cyclictest, on the other CPU, woke late by at least half as much
             within 3 ms before to 1 ms after it (a stall of the machine: the
             hypervisor, the host kernel; not vsaexec's doing);
  its CPU    neither, but a second cyclictest on vsaexec's own CPU, at priority
             79 (below vsaexec, so vsaexec's ticks delay it by at most a tick's
             work, which is far below the threshold), woke late by at least half
             as much at the same time: that CPU stalled (the hypervisor took it,
             or an interrupt or kernel thread held it). The probe due during the
             stall runs only once vsaexec's late tick has slept, so its window
             ends 1 ms after that tick's end (--timing-log's work_us; a stall
             that goes on into the tick makes it long);
  alone      none of these: vsaexec alone woke late, unexplained.

cyclictest's samples are timed by their cycle number from its start, which is
found by aligning its late samples with vsaexec's (within 0..300 ms of its
launch). Writes build/bench/runtime_loop.json. The machine is shared and noisy:
read the ratios, not the absolute numbers."""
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

TICK_US = 1000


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


class Probe:
    """A cyclictest's late samples, timed from its start, which is found by
    aligning them with vsaexec's overruns (0..300 ms after its launch).

    cyclictest keeps an absolute schedule but skips the periods a late wake-up
    missed, without a sample (rt-tests' timerthread: `while (now > next) next +=
    interval`), so sample i is due at due(i-1) + interval * (1 + lat(i-1) // interval)
    after the first, not at i intervals."""

    def __init__(self, lat, launch_ns, overruns):
        self.spikes, due = [], 0
        for c in range(max(lat) + 1 if lat else 0):
            v = lat.get(c, 0)
            if v >= TICK_US // 2:
                self.spikes.append((due, v))   # (us after the first sample was due, latency us)
            due += TICK_US * (1 + v // TICK_US)
        cand = [o for o in overruns if o["prev_work_us"] < TICK_US]
        best, best_off = -1, 0
        for off_us in range(0, 300_000, 500):
            self.start = launch_ns + off_us * 1000
            n = sum(self.late_with(o) for o in cand)
            if n > best:
                best, best_off = n, off_us
        self.start, self.offset_ms = launch_ns + best_off * 1000, best_off / 1000.0

    def late_with(self, o, after_work=False):
        """True if this probe woke late by at least half of o's lateness, within 3 ms before
        to 1 ms after it (with after_work: 1 ms after the end of o's tick)."""
        t, need = o["wake_ns"], o["late_us"] // 2
        end = t + 1_000_000 + (o["work_us"] * 1000 if after_work else 0)
        for due_us, v in self.spikes:
            ts = self.start + (due_us + v) * 1000   # when that sample woke
            if t - 3_000_000 <= ts <= end and v >= need:
                return True
        return False


def explain(overruns, other, same):
    """Classify each vsaexec overrun (late wake-up) by the module docstring's causes."""
    counts = {"own work": 0, "shared": 0, "its CPU": 0, "alone": 0}
    for o in overruns:
        if o["prev_work_us"] >= TICK_US:
            counts["own work"] += 1
        elif other.late_with(o):
            counts["shared"] += 1
        elif same.late_with(o, after_work=True):
            counts["its CPU"] += 1
        else:
            counts["alone"] += 1
    return counts


def one_round(dur, table, exec_cpu, ct_cpu, tmp):
    bus = "bench%d_%d" % (os.getpid(), exec_cpu)
    tlog = os.path.join(tmp, "overruns_%d.csv" % exec_cpu)
    fw = subprocess.Popen([str(BIN / "vsafw"), "--can", "loop:" + bus, "--no-rt"], stdout=subprocess.PIPE, text=True)
    time.sleep(0.3)
    ex = subprocess.Popen([str(BIN / "vsaexec"), "--table", table, "--can", "loop:" + bus, "--lcm", "none",
                           "--period", "2", "--duration", str(dur), "--quiet", "--prio", "80",
                           "--cpu", str(exec_cpu), "--timing-log", tlog],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    def cyclictest(prio, cpu):
        return time.monotonic_ns(), subprocess.Popen(
            ["cyclictest", "-m", "-p", str(prio), "-i", "1000", "-D", str(int(dur)), "-q", "-v", "-t", "1",
             "-a", str(cpu)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ct_launch, ct = cyclictest(80, ct_cpu)        # the comparison, run as vsaexec is
    pr_launch, pr = cyclictest(79, exec_cpu)      # the probe of vsaexec's own CPU
    out, err = ex.communicate(timeout=dur + 60)
    cout, _ = ct.communicate(timeout=dur + 60)
    pout, _ = pr.communicate(timeout=dur + 60)
    fw.terminate()
    fw.communicate(timeout=10)
    summ = [l for l in out.splitlines() if l.startswith("vsaexec: summary")]
    if not summ:
        raise RuntimeError("vsaexec failed: " + err[-2000:])
    s = dict(kv.split("=", 1) for kv in summ[-1].split()[2:])
    with open(tlog) as f:
        overruns = [{k: int(v) for k, v in r.items()} for r in csv.DictReader(f)]
    ct_lat = parse_cyclictest(cout)
    other = Probe(ct_lat, ct_launch, overruns)
    same = Probe(parse_cyclictest(pout), pr_launch, overruns)
    counts = explain(overruns, other, same)
    cs = sorted(ct_lat.values())
    r = {"exec_cpu": exec_cpu, "cyclictest_cpu": ct_cpu,
         "vsaexec": {k: float(s[k]) for k in ("late_p50_us", "late_p99_us", "late_max_us", "overruns",
                                              "overrun_events", "ticks", "work_max_us")},
         "cyclictest": {"samples": len(cs), "p50_us": pct(cs, 0.5), "p99_us": pct(cs, 0.99),
                        "max_us": cs[-1] if cs else 0},
         "overrun_causes": counts, "overruns_logged": len(overruns),
         "cyclictest_start_offset_ms": other.offset_ms, "probe_start_offset_ms": same.offset_ms}
    r["ratio_p99"] = r["vsaexec"]["late_p99_us"] / max(r["cyclictest"]["p99_us"], 1)
    return r


def main():
    dur = float(os.environ.get("BENCH_S", "20"))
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
        pairs = [(0, 1 % ncpu), (1 % ncpu, 0)]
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
    print("runtime loop bench (2 rounds of %.0f s at 1 kHz, vsaexec vs vsafw on loop:, cyclictest alongside on the "
          "other CPU, both SCHED_FIFO 80, mlockall, DMA latency 0):" % dur)
    for r in rounds:
        v, c = r["vsaexec"], r["cyclictest"]
        print("  vsaexec on CPU %d: wake-up late p50 %4.0f  p99 %5.0f  max %6.0f us; %d overruns (%d late wake-ups) "
              "in %d ticks; longest tick %.0f us" % (r["exec_cpu"], v["late_p50_us"], v["late_p99_us"],
                                                     v["late_max_us"], v["overruns"], v["overrun_events"],
                                                     v["ticks"], v["work_max_us"]))
        print("  cyclictest CPU %d: latency      p50 %4.0f  p99 %5.0f  max %6.0f us (%d samples)   p99 ratio %.2f" % (
            r["cyclictest_cpu"], c["p50_us"], c["p99_us"], c["max_us"], c["samples"], r["ratio_p99"]))
    print("  ratio of p99 (vsaexec / cyclictest), both rounds: %.2f" % res["ratio_p99_over_rounds"])
    print("  late wake-ups explained: own work %d, both CPUs stalled (cyclictest late too) %d, vsaexec's CPU "
          "stalled (the probe on it late too) %d, unexplained %d" % (causes["own work"], causes["shared"],
                                                                      causes["its CPU"], causes["alone"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
