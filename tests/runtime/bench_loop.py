#!/usr/bin/env python3
"""Loop-timing bench (`make bench`): vsaexec at 1 kHz against vsafw on the
user-space loopback bus for BENCH_S seconds (default 30), side by side with
cyclictest (rt-tests) run the same way at the same time on the same machine
(SCHED_FIFO 80, 1 ms interval, mlockall). Reports wake-up latency percentiles of
both, vsaexec's period error percentiles, and the ratio of the 99th percentiles.
Writes build/bench/runtime_loop.json. The machine is shared and noisy: read the
ratio, not the absolute numbers."""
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


def hist_pct(hist, n, p):
    want, acc = max(1, int(p * n + 0.999999)), 0
    for us in sorted(hist):
        acc += hist[us]
        if acc >= want:
            return us
    return max(hist) if hist else 0


def main():
    dur = float(os.environ.get("BENCH_S", "30"))
    import paths
    with tempfile.TemporaryDirectory() as d:
        csv, table = os.path.join(d, "p.csv"), os.path.join(d, "t.bin")
        paths.write_csv(csv, "nominal")
        mk = ROOT / "build" / "obj" / "runtime_tests" / "mktable"
        subprocess.run([str(mk), csv, table], check=True, capture_output=True)
        bus = "bench%d" % os.getpid()
        fw = subprocess.Popen([str(BIN / "vsafw"), "--can", "loop:" + bus], stdout=subprocess.PIPE, text=True)
        time.sleep(0.3)
        ex = subprocess.Popen([str(BIN / "vsaexec"), "--table", table, "--can", "loop:" + bus, "--lcm", "none",
                               "--period", "2", "--duration", str(dur), "--quiet"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        ct = None
        if shutil.which("cyclictest"):
            ct = subprocess.Popen(["cyclictest", "-m", "-p", "80", "-i", "1000", "-D", str(int(dur)), "-q",
                                   "-h", "20000", "-t", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        out, err = ex.communicate(timeout=dur + 60)
        fw.terminate()
        fw.communicate(timeout=10)
        summ = [l for l in out.splitlines() if l.startswith("vsaexec: summary")]
        if not summ:
            print("bench: vsaexec failed:", err[-2000:])
            return 1
        s = dict(kv.split("=", 1) for kv in summ[-1].split()[2:])
        res = {"duration_s": dur, "vsaexec": {k: float(s[k]) for k in (
            "late_p50_us", "late_p99_us", "late_max_us", "period_err_p50_us", "period_err_p99_us",
            "period_err_max_us", "overruns", "ticks", "max_track_err")}}
        res["vsaexec"]["mode"] = s["mode"]
        if ct:
            cout, _ = ct.communicate(timeout=dur + 60)
            hist, overflow, mx = {}, 0, 0
            for line in cout.splitlines():
                if line and line[0].isdigit():
                    us, c = line.split()[:2]
                    if int(c):
                        hist[int(us)] = int(c)
                elif line.startswith("# Histogram Overflows:"):
                    overflow = int(line.split(":")[1].split()[0])
                elif line.startswith("# Max Latencies:"):
                    mx = int(line.split(":")[1].split()[0])
            if overflow:
                hist[20000] = hist.get(20000, 0) + overflow
            n = sum(hist.values())
            res["cyclictest"] = {"samples": n, "p50_us": hist_pct(hist, n, 0.5), "p99_us": hist_pct(hist, n, 0.99),
                                 "max_us": mx}
            c99 = max(res["cyclictest"]["p99_us"], 1)
            res["ratio_p99_vsaexec_over_cyclictest"] = res["vsaexec"]["late_p99_us"] / c99
        outd = ROOT / "build" / "bench"
        outd.mkdir(parents=True, exist_ok=True)
        (outd / "runtime_loop.json").write_text(json.dumps(res, indent=1))
        v = res["vsaexec"]
        print("runtime loop bench (%.0f s at 1 kHz, vsaexec vs vsafw on loop:, cyclictest alongside):" % dur)
        print("  vsaexec wake-up latency  p50 %5.0f us  p99 %5.0f us  max %6.0f us" % (
            v["late_p50_us"], v["late_p99_us"], v["late_max_us"]))
        print("  vsaexec period error     p50 %5.0f us  p99 %5.0f us  max %6.0f us  overruns %d of %d ticks" % (
            v["period_err_p50_us"], v["period_err_p99_us"], v["period_err_max_us"], v["overruns"], v["ticks"]))
        if ct:
            c = res["cyclictest"]
            print("  cyclictest latency       p50 %5.0f us  p99 %5.0f us  max %6.0f us  (%d samples)" % (
                c["p50_us"], c["p99_us"], c["max_us"], c["samples"]))
            print("  ratio of p99 (vsaexec / cyclictest): %.2f" % res["ratio_p99_vsaexec_over_cyclictest"])
        return 0


if __name__ == "__main__":
    sys.exit(main())
