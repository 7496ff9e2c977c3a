#!/usr/bin/env python3
"""make soak: vsaexec against vsafw for SOAK_S seconds (default 600) at 1 kHz on the
host, then a summary a person can read. Not part of `make test`.

Transport: the user-space loopback bus `loop:NAME` (executor/linux/README.md), because
this build machine's kernel has no SocketCAN; the real SocketCAN path is covered by
tests/hil on vcan. Everything runs in a private network namespace (`unshare -n`)
with loopback and a multicast route only, so the executor's LCM state can be
received here (a small built-in LCM receiver, stamped with CLOCK_MONOTONIC) without
leaving the host. Without a namespace it runs with `--lcm none` and checks what the
exit summary alone allows.

Checks (exit status 1 when one fails):
  exit      vsaexec exit 0, end=cycles_done, mode STOPPED, no faults
  cycles    --cycles N: cycles == N, phase == 0 at the end (standing on the boundary);
            every RUN state satisfies tick - slipped == T0 + (cycle + phase) * period * rate
            within half a tick (every cycle exactly period*rate core steps; a stall
            slips the phase by the ticks it missed, counted in slipped_ticks,
            executor/core/vsa_exec.h "Overrun policy")
  drift     tick/rate - CLOCK_MONOTONIC constant between the first and the last
            minute (< SOAK_DRIFT_MS, default 5 ms): the loop's schedule keeps its
            grid; elapsed process time minus ticks/rate between 0 and 3 s (start-up,
            the drives' configuration by SDO and shut-down only)
  rss       VmRSS of vsaexec sampled every SOAK_SAMPLE_S (2 s): after the first 30 s,
            max - first < SOAK_RSS_KB (default 1024 kB)
Reported, not failed (noisy shared VM): overruns with late/period-error percentiles
and their likely causes per minute (CPU steal, host load, involuntary context
switches, scheduling policy); tracking error first vs last minute (a warning only).

usage: soak.py [--duration S] [--period S] [--rate HZ] [--table FILE|synthetic] [--out DIR]
"""
import argparse
import json
import math
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BUILD = ROOT / "build"
sys.path.insert(0, str(ROOT / "tests" / "hil"))
import hilcheck  # noqa: E402  (the summary line's parser)
BIN = BUILD / "bin"
LCM_GROUP, LCM_PORT = "239.255.76.67", 7667
NAME = "soak"


def env_f(name, default):
    v = os.environ.get(name)
    return float(v) if v not in (None, "") else default


def socketcan_note():
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        s.close()
        return True, "SocketCAN is available in this kernel, the soak still uses loop: (vcan is tests/hil's job)"
    except (OSError, AttributeError) as e:
        return False, "this kernel has no SocketCAN (socket(PF_CAN, SOCK_RAW, CAN_RAW): %s)" % e


# ---------------------------------------------------------------- LCM receiver
class StateReceiver(threading.Thread):
    """Receives NAME.state (LCM udpm short messages, 'LC02') and keeps, per message,
    CLOCK_MONOTONIC at receipt and the fields the checks need."""

    def __init__(self):
        super().__init__(daemon=True)
        sys.path.insert(0, str(BUILD / "lcmgen" / "python"))
        from vsa.exec_state_t import exec_state_t  # noqa: E402
        self.T = exec_state_t
        self.rows = []
        self.bad = 0
        self.stop = False
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if hasattr(socket, "SO_REUSEPORT"):
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
        s.bind(("", LCM_PORT))
        mreq = struct.pack("4s4s", socket.inet_aton(LCM_GROUP), socket.inet_aton("0.0.0.0"))
        s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, mreq)
        s.settimeout(0.2)
        self.sock = s

    def run(self):
        chan = (NAME + ".state").encode()
        while not self.stop:
            try:
                pkt = self.sock.recv(65536)
            except socket.timeout:
                continue
            t = time.monotonic()
            if len(pkt) < 9 or struct.unpack_from(">I", pkt)[0] != 0x4C433032:
                continue
            z = pkt.find(b"\0", 8)
            if z < 0 or pkt[8:z] != chan:
                continue
            try:
                m = self.T.decode(pkt[z + 1:])
            except Exception:
                self.bad += 1
                continue
            self.rows.append((t, m.tick, m.mode, m.cycle, m.phase, max(abs(e) for e in m.track_err),
                              m.overruns, m.max_late_us, m.fault_bits, m.rate_hz, m.period_s, m.slipped_ticks))


# ---------------------------------------------------------------- /proc sampling
def proc_status(pid):
    out = {}
    try:
        with open("/proc/%d/status" % pid) as f:
            for line in f:
                k, _, v = line.partition(":")
                if k in ("VmRSS", "VmHWM", "VmLck", "voluntary_ctxt_switches", "nonvoluntary_ctxt_switches"):
                    out[k] = int(v.split()[0])
    except OSError:
        pass
    return out


def cpu_times():
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    # user nice system idle iowait irq softirq steal
    v += [0] * (8 - len(v))
    return {"busy": v[0] + v[1] + v[2] + v[5] + v[6], "idle": v[3] + v[4], "steal": v[7]}


def sched_policy(pid):
    try:
        with open("/proc/%d/stat" % pid) as f:
            fields = f.read().rsplit(")", 1)[1].split()
        pol = int(fields[38])  # field 41 (policy), counted from after the comm
        prio = int(fields[37])  # field 40 rt_priority
        return {0: "SCHED_OTHER", 1: "SCHED_FIFO", 2: "SCHED_RR"}.get(pol, str(pol)) + \
            ("(%d)" % prio if pol in (1, 2) else "")
    except (OSError, IndexError, ValueError):
        return "?"


def other_rt_tasks(exclude):
    """SCHED_FIFO/RR user processes other than ours present (e.g. concurrent tests)."""
    n, names = 0, set()
    for d in os.listdir("/proc"):
        if not d.isdigit() or int(d) in exclude:
            continue
        try:
            with open("/proc/%s/stat" % d) as f:
                raw = f.read()
        except OSError:
            continue
        comm = raw[raw.find("(") + 1:raw.rfind(")")]
        fl = raw.rsplit(")", 1)[1].split()
        try:
            if int(fl[38]) in (1, 2) and int(fl[6]) & 0x00200000 == 0:  # not a kernel thread (PF_KTHREAD)
                n += 1
                names.add(comm)
        except (IndexError, ValueError):
            pass
    return n, names


def pct(vals, q):
    if not vals:
        return float("nan")
    s = sorted(vals)
    return s[min(len(s) - 1, int(q * len(s)))]


# ---------------------------------------------------------------- the run
def make_table(arg, out):
    if arg != "synthetic":
        return Path(arg)
    csv, tab = out / "path.csv", out / "table.bin"
    subprocess.run([sys.executable, str(ROOT / "tests/hil/make_path.py"), str(csv)], check=True)
    subprocess.run([str(BIN / "vsatable"), "build", "--csv", str(csv), "--out", str(tab)], check=True,
                   stdout=subprocess.DEVNULL)
    return tab


def inner(a):
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    has_can, can_note = socketcan_note()
    lcm_ok = False
    if a.netns:
        cmd = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo"
        lcm_ok = subprocess.run(["sh", "-c", cmd], capture_output=True).returncode == 0
    rx = None
    if lcm_ok:
        try:
            rx = StateReceiver()
        except (OSError, ImportError) as e:
            print("soak: no LCM receiver (%s): checks from the exit summary only" % e)
            lcm_ok = False
    table = make_table(a.table, out)
    rate, period = a.rate, a.period
    tpc = period * rate  # ticks per cycle
    n_cycles = max(1, int(math.ceil(a.duration / period - 1e-9)))
    bus = "soak%d" % os.getpid()
    print("soak: transport loop:%s (user-space loopback; %s)" % (bus, can_note))
    print("soak: table %s, period %g s, loop %g Hz, %d cycles (%.0f s in RUN), LCM %s"
          % (table, period, rate, n_cycles, n_cycles * period,
             "in a private net namespace" if lcm_ok else "off (--lcm none)"), flush=True)

    fw_out = open(out / "vsafw.out", "w")
    fw_err = open(out / "vsafw.err", "w")
    fw = subprocess.Popen([str(BIN / "vsafw"), "--can", "loop:" + bus,
                           "--duration", str(int(n_cycles * period + 120))], stdout=fw_out, stderr=fw_err)
    time.sleep(0.3)
    if rx:
        rx.start()
    ex_cmd = [str(BIN / "vsaexec"), "--table", str(table), "--can", "loop:" + bus, "--rate", "%g" % rate,
              "--period", "%g" % period, "--cycles", str(n_cycles), "--name", NAME,
              # the margins a shared host needs (soak/README.md): a stall shorter than the
              # watchdog only slips the phase, and the drives' RPDO deadline (how long they
              # accept no targets) and the following windows follow suit
              "--watchdog-ms", "%g" % a.watchdog_ms,
              "--overrun-periods", "%d" % max(1, round(a.watchdog_ms * 1e-3 * 500)),
              "--drive-timeout-ms", "%g" % a.fw_sync_ms,
              "--following-window", "%g" % a.follow_rad, "--drive-follow-window", "%g" % a.follow_rad]
    if not lcm_ok:
        ex_cmd += ["--lcm", "none"]
    ex_out = open(out / "vsaexec.out", "w")
    ex_err = open(out / "vsaexec.err", "w")
    (out / "command.txt").write_text(" ".join(ex_cmd) + "\n")
    t_start = time.monotonic()
    ex = subprocess.Popen(ex_cmd, stdout=ex_out, stderr=ex_err)
    samples = []
    limit = t_start + n_cycles * period + 120
    next_print = t_start + 60
    policy = None
    rt_names = set()
    while True:
        try:
            ex.wait(timeout=a.sample_s)
            break
        except subprocess.TimeoutExpired:
            pass
        now = time.monotonic()
        st = proc_status(ex.pid)
        if policy is None and now - t_start > 3:
            policy = sched_policy(ex.pid)
        with open("/proc/loadavg") as f:
            load1 = float(f.read().split()[0])
        last = rx.rows[-1] if rx and rx.rows else None
        nrt, rtn = other_rt_tasks({ex.pid, fw.pid})
        rt_names.update(rtn)
        samples.append({"t": now - t_start, **st, **cpu_times(), "load1": load1, "other_rt": nrt,
                        "overruns": last[6] if last else None, "cycle": last[3] if last else None})
        if now >= next_print:
            print("soak: %4.0f s  cycle %s  overruns %s  VmRSS %s kB" % (now - t_start, samples[-1]["cycle"],
                  samples[-1]["overruns"], st.get("VmRSS")), flush=True)
            next_print += 60
        if now > limit:
            print("soak: vsaexec still running %.0f s after the planned end: killed" % (now - limit + 120))
            ex.kill()
    t_end = time.monotonic()
    rc = ex.returncode
    fw.send_signal(signal.SIGTERM)
    try:
        fw.wait(timeout=5)
    except subprocess.TimeoutExpired:
        fw.kill()
        fw.wait()
    if rx:
        time.sleep(0.2)
        rx.stop = True
        rx.join(1)
    for f in (fw_out, fw_err, ex_out, ex_err):
        f.close()
    ex_text = (out / "vsaexec.out").read_text()
    s = hilcheck.parse_summary(ex_text, "vsaexec") or {}
    fs = hilcheck.parse_summary((out / "vsafw.out").read_text(), "vsafw") or {}
    return report(a, out, rc, s, fs, rx.rows if rx else None, samples, t_end - t_start, n_cycles, tpc,
                  bus, can_note, policy, table, rt_names)


# ---------------------------------------------------------------- analysis + summary
def report(a, out, rc, s, fs, rows, samples, elapsed, n_cycles, tpc, bus, can_note, policy, table, rt_names):
    checks = []  # (name, ok, text)
    lines = []
    P = lines.append
    rate, period = a.rate, a.period
    g = lambda k, d="?": s.get(k, d)  # noqa: E731

    P("=" * 78)
    P("SOAK SUMMARY  vsaexec vs vsafw, %.0f s planned (%d cycles of %g s at %g Hz)" % (n_cycles * period, n_cycles,
      period, rate))
    P("  transport  loop:%s, the user-space loopback bus: %s" % (bus, can_note))
    P("  table      %s" % table)
    P("  timeouts   executor watchdog and overrun bound %g ms (default 4 command periods = 8 ms), the drives'"
      " RPDO deadline %g ms (default 50), following windows %g rad (default: derived, and 0.3 at the drive):"
      " widened so a host stall (tens of ms on this shared VM) does not end the soak in a quick stop;"
      " the fault reactions are the fault matrix's job" % (a.watchdog_ms, a.fw_sync_ms, a.follow_rad))
    P("  vsaexec    exit %s, end=%s, mode=%s, faults=%s (%s), scheduling %s"
      % (rc, g("end"), g("mode"), g("faults"), g("core_faults"), policy or "?"))
    ok = rc == 0 and g("end") == "cycles_done" and g("mode") == "STOPPED" and g("faults") == "0x0"
    checks.append(("exit", ok, "vsaexec exit %s end=%s mode=%s faults=%s" % (rc, g("end"), g("mode"), g("faults"))))
    if not ok:
        try:
            ev = [x for x in (out / "vsaexec.err").read_text().splitlines() if x.startswith("vsaexec: ")][-6:]
        except OSError:
            ev = []
        for x in ev:
            P("             | " + x)
    if rows and len(rows) > 1:
        jumps = [(rows[i][6] - rows[i - 1][6], rows[i][1], rows[i][0] - rows[0][0], rows[i][7])
                 for i in range(1, len(rows))]
        j = max(jumps)
        if j[0] > 0:
            P("  worst      %d ticks missed between two state messages, at tick %d (%.0f s after the first state),"
              " max late then %d us" % j)

    # ---- cycle count exact to the tick
    P("")
    P("Cycle count")
    try:
        ticks, cycles, phase = int(s["ticks"]), int(s["cycles"]), float(s["phase"])
    except (KeyError, ValueError):
        ticks, cycles, phase = -1, -1, float("nan")
    P("  reported   ticks=%d cycles=%d phase=%s cycles_equiv=%s (asked --cycles %d)"
      % (ticks, cycles, g("phase"), g("cycles_equiv"), n_cycles))
    ok_end = cycles == n_cycles and phase == 0.0
    run = [r for r in rows if r[2] == 4] if rows else []
    spread_txt = "no LCM state: tick/phase relation not checked"
    ok_lin = True
    t0 = None
    if run:
        # RUN begins with the phase speed ramping up to nominal (soft start); from then on
        # every state must satisfy tick = T0 + (cycle + phase) * period * rate.
        offs = [r[1] - r[11] - (r[3] + r[4]) * tpc for r in run]
        t0 = sorted(offs[len(offs) // 2:])[len(offs[len(offs) // 2:]) // 2]
        k0 = next(i for i, o in enumerate(offs) if abs(o - t0) <= 1e-3)
        steady = run[k0:]
        spread = max(abs(o - t0) for o in offs[k0:])
        ok_lin = spread <= 0.5 and len(steady) > len(run) // 2
        last = run[-1]
        d_ticks = (last[1] - last[11]) - (steady[0][1] - steady[0][11])
        d_cyc = (last[3] + last[4]) - (steady[0][3] + steady[0][4])
        spread_txt = ("%d of %d RUN states (after the phase-speed soft start, from tick %d) satisfy "
                      "tick - slipped = T0 + (cycle+phase)*%g with T0 = %.1f within %.3g tick (slipped %d ticks "
                      "in all)" % (len(steady), len(run), steady[0][1], tpc, t0, spread, last[11]))
        P("  RUN        entered at tick %d (after wait-for-feedback and the ramp onto the path); soft start "
          "until tick %d; last RUN state tick %d cycle %d phase %.5f" % (run[0][1], steady[0][1], last[1],
                                                                         last[3], last[4]))
        P("  by steps   steady RUN: %d core steps / (period*rate %g) = %.5f cycles; reported cycle+phase advanced "
          "%.5f: difference %.3g tick" % (d_ticks, tpc, d_ticks / tpc, d_cyc, d_ticks - d_cyc * tpc))
        P("             whole run: (ticks %d - T0 %.1f) / %g = %.4f cycles = %d reported + the stop onto the "
          "boundary (%d ticks STOPPING, slower than nominal)" % (ticks, t0, tpc, (ticks - t0) / tpc, cycles,
                                                                 ticks - last[1]))
    P("  " + spread_txt)
    ok = ok_end and ok_lin
    P("  => %s: %s" % ("EXACT" if ok else "NOT EXACT",
                       "ended standing at u=0 on boundary %d" % cycles if ok_end else
                       "ended at cycles=%d phase=%s, expected %d and 0" % (cycles, g("phase"), n_cycles)))
    checks.append(("cycles", ok, "cycles=%d/%d phase=%s; %s" % (cycles, n_cycles, g("phase"), spread_txt)))

    # ---- phase drift against CLOCK_MONOTONIC
    P("")
    P("Phase drift (executor ticks vs CLOCK_MONOTONIC)")
    slipped = int(g("slipped_ticks", "-1"))
    lag = elapsed - ticks / rate
    ok_proc = -0.002 <= lag <= 3.0
    P("  process    elapsed %.3f s (spawn to exit) - ticks/rate %.3f s = %.3f s (start-up and shut-down)"
      % (elapsed, ticks / rate, lag))
    ok_drift = True
    drift_ms = None
    if run and run[-1][0] - run[0][0] > 20:
        win = min(60.0, (run[-1][0] - run[0][0]) / 3)
        first = [r[1] / rate - r[0] for r in run if r[0] - run[0][0] <= win]
        lastw = [r[1] / rate - r[0] for r in run if run[-1][0] - r[0] <= win]
        # receive latency only makes tick/rate - t smaller: the max is the least delayed sample
        drift_ms = (max(lastw) - max(first)) * 1000
        ok_drift = abs(drift_ms) < a.drift_ms
        P("  LCM        tick/rate - t_monotonic(receipt), least-delayed sample of the first %.0f s vs the last "
          "%.0f s of RUN: drift %+.3f ms over %.0f s (bound %g ms; %d states)"
          % (win, win, drift_ms, run[-1][0] - run[0][0], a.drift_ms, len(run)))
    else:
        P("  LCM        no state messages: drift from the process times only")
    P("  slipped    %d ticks (the phase behind the clock after stalls; the largest one stall %s ticks)"
      % (slipped, g("max_slip")))
    ok = ok_proc and ok_drift and slipped >= 0
    P("  final      phase %s at the end (%s)" % (g("phase"), "on the boundary" if ok_end else
                                                  "not on the boundary: the run did not end with cycles_done"))
    P("  => %s" % ("NO DRIFT" if ok else "DRIFT"))
    checks.append(("drift", ok, "lag %.3f s, drift %s ms, slipped %d ticks, final phase %s"
                   % (lag, "%.3f" % drift_ms if drift_ms is not None else "n/a", slipped, g("phase"))))

    # ---- resident memory
    P("")
    P("Resident memory (VmRSS of vsaexec every %g s)" % a.sample_s)
    after = [x for x in samples if x["t"] >= 30 and "VmRSS" in x]
    if after:
        rss = [x["VmRSS"] for x in after]
        growth = max(rss) - rss[0]
        slope = 0.0
        if len(after) > 2:
            tt = [x["t"] for x in after]
            mt, mr = sum(tt) / len(tt), sum(rss) / len(rss)
            den = sum((t - mt) ** 2 for t in tt)
            slope = sum((t - mt) * (r - mr) for t, r in zip(tt, rss)) / den * 60 if den else 0.0
        ok = growth < a.rss_kb
        P("  after 30 s first %d kB, last %d kB, min %d kB, max %d kB (%d samples); growth max-first %d kB "
          "(bound %d kB), trend %+.2f kB/min; VmHWM %s kB, VmLck %s kB"
          % (rss[0], rss[-1], min(rss), max(rss), len(rss), growth, a.rss_kb, slope,
             after[-1].get("VmHWM"), after[-1].get("VmLck")))
        P("  => %s" % ("FLAT" if ok else "GROWING"))
        checks.append(("rss", ok, "first %d last %d max %d kB, growth %d kB" % (rss[0], rss[-1], max(rss), growth)))
    else:
        P("  no samples after 30 s (run too short)")
        checks.append(("rss", False, "no samples after 30 s"))

    # ---- overruns and their causes
    P("")
    P("Overruns (reported, not failed: shared noisy VM)")
    P("  overruns=%s slipped=%s  wake-up late p50/p99/max = %s/%s/%s us  period error p50/p99/max = %s/%s/%s us"
      % (g("overruns"), g("slipped_ticks"), g("late_p50_us"), g("late_p99_us"), g("late_max_us"),
         g("period_err_p50_us"), g("period_err_p99_us"), g("period_err_max_us")))
    try:
        ov = int(g("overruns", "0"))
        P("  = %.4f %% of %d ticks; scheduling %s; CPUs %d" % (100.0 * ov / max(1, ticks), ticks, policy,
                                                          os.cpu_count() or 0))
    except ValueError:
        pass
    minutes = []
    for m in range(int(elapsed // 60) + 1):
        w = [x for x in samples if m * 60 <= x["t"] < (m + 1) * 60]
        if len(w) < 2:
            continue
        prev = [x for x in samples if x["t"] < m * 60]
        a0 = prev[-1] if prev else w[0]
        b0 = w[-1]
        tot = (b0["busy"] + b0["idle"] + b0["steal"]) - (a0["busy"] + a0["idle"] + a0["steal"])
        steal = 100.0 * (b0["steal"] - a0["steal"]) / tot if tot else 0.0
        busy = 100.0 * (b0["busy"] - a0["busy"]) / tot if tot else 0.0
        ovm = (b0["overruns"] - a0["overruns"]) if b0["overruns"] is not None and a0["overruns"] is not None else None
        nvcs = b0.get("nonvoluntary_ctxt_switches", 0) - a0.get("nonvoluntary_ctxt_switches", 0)
        minutes.append((m, ovm, steal, busy, max(x["load1"] for x in w), nvcs, max(x["other_rt"] for x in w)))
    if minutes:
        P("  per minute:  min  overruns  cpu-steal%  cpu-busy%  load1  other-RT-tasks  vsaexec-involuntary-ctxsw")
        for m, ovm, steal, busy, load1, nvcs, nrt in minutes:
            P("              %3d  %8s  %10.2f  %9.1f  %5.2f  %14d  %d" % (m, "?" if ovm is None else ovm, steal,
                                                                         busy, load1, nrt, nvcs))
        if all(x[1] is not None for x in minutes):
            by = {"other real-time tasks on the host": 0, "hypervisor steal >= 1 %": 0,
                  "host busy > 50 % (kernel, irq, vCPU scheduling)": 0, "unattributed (host < 50 % busy, no steal)": 0}
            for m, ovm, steal, busy, load1, nvcs, nrt in minutes:
                if not ovm:
                    continue
                key = ("other real-time tasks on the host" if nrt else "hypervisor steal >= 1 %" if steal >= 1.0
                       else "host busy > 50 % (kernel, irq, vCPU scheduling)" if busy > 50
                       else "unattributed (host < 50 % busy, no steal)")
                by[key] += ovm
            P("  likely causes (overruns by the minute's condition): " +
              ", ".join("%s %d" % (k, v) for k, v in by.items()))
        if rt_names:
            P("  other SCHED_FIFO/RR tasks seen: %s" % ", ".join(sorted(rt_names)))
    P("  (a late wake-up steps the core once: the phase slips by the ticks it missed, so no target"
      " step follows a stall; one longer than --overrun-periods would quick-stop with OVERRUN)")

    # ---- tracking error
    P("")
    P("Tracking error (max |cmd - meas| over the 6 channels, rad)")
    P("  exit summary max_track_err (RUN after the first cycle) = %s" % g("max_track_err"))
    if run and t0 is not None:
        settled = [r for r in run if r[1] >= t0 + tpc]
        if settled and settled[-1][0] - settled[0][0] > 20:
            win = min(60.0, (settled[-1][0] - settled[0][0]) / 3)
            f = [r[5] for r in settled if r[0] - settled[0][0] <= win]
            lw = [r[5] for r in settled if settled[-1][0] - r[0] <= win]
            P("  first %.0f s of RUN (after cycle 1): max %.5f p99 %.5f p50 %.5f (%d states)"
              % (win, max(f), pct(f, 0.99), pct(f, 0.5), len(f)))
            P("  last  %.0f s of RUN:                 max %.5f p99 %.5f p50 %.5f (%d states)"
              % (win, max(lw), pct(lw, 0.99), pct(lw, 0.5), len(lw)))
            stable = pct(lw, 0.99) <= 1.5 * pct(f, 0.99) + 0.001
            P("  => %s (last-minute p99 %s 1.5 x first + 1 mrad; a warning only)"
              % ("STABLE" if stable else "WARNING: GREW", "<=" if stable else ">"))
            if max(lw) > 1.5 * max(f) + 0.002:
                k = max(range(len(settled)), key=lambda i: settled[i][5] if settled[-1][0] - settled[i][0] <= win
                        else -1)
                near = [settled[i][6] - settled[i - 1][6] for i in range(max(1, k - 10), min(len(settled), k + 3))]
                P("  note: the last minute's max %.5f rad (at tick %d) %s" % (
                    max(lw), settled[k][1], "follows a stall of %d missed ticks just before it" % max(near)
                    if near and max(near) > 5 else "is not next to a stall"))
    else:
        P("  no LCM state: first vs last minute not compared")

    # ---- firmware simulator
    P("")
    P("Drive simulator: syncs=%s stale_syncs=%s rpdos=%s tpdos=%s fb_dropped=%s sdo_requests=%s tx_fail=%s "
      "errors=%s (states at exit: %s / %s, NMT %s)"
      % tuple(fs.get(k, "?") for k in ("syncs", "stale_syncs", "rpdos", "tpdos", "fb_dropped", "sdo_requests",
                                       "tx_fail", "errors", "states", "states2", "nmt")))
    P("CAN (executor): can_tx=%s can_tx_fail=%s can_rx=%s rx_stale=%s rx_bad=%s rx_foreign=%s err_frames=%s "
      "bus_load=%s" % tuple(g(k) for k in ("can_tx", "can_tx_fail", "can_rx", "rx_stale", "rx_bad", "rx_foreign",
                                             "err_frames", "bus_load")))
    if rows is not None:
        P("LCM: %d state messages received (50 Hz)" % len(rows))

    P("")
    failed = [c for c in checks if not c[1]]
    for name, ok, text in checks:
        P("  %-6s %s  %s" % (name, "ok  " if ok else "FAIL", text))
    P("SOAK %s (%d checks, %d failed); details in %s" % ("PASSED" if not failed else "FAILED", len(checks),
                                                         len(failed), out))
    P("=" * 78)
    text = "\n".join(lines)
    print(text)
    (out / "summary.txt").write_text(text + "\n")
    (out / "summary.json").write_text(json.dumps({
        "vsaexec_rc": rc, "vsaexec": s, "vsafw": fs, "elapsed_s": elapsed, "cycles_asked": n_cycles,
        "checks": [{"name": n, "ok": o, "text": t} for n, o, t in checks],
        "minutes": [dict(zip(("minute", "overruns", "steal_pct", "busy_pct", "load1", "nonvol_ctxsw", "other_rt"), m))
                    for m in minutes]}, indent=1) + "\n")
    if rows:
        with open(out / "states.csv", "w") as f:
            f.write("t_mono,tick,mode,cycle,phase,max_abs_track_err,overruns,max_late_us,fault_bits,rate_hz,period_s\n")
            for r in rows:
                f.write(",".join(str(v) for v in r) + "\n")
    with open(out / "samples.csv", "w") as f:
        keys = ["t", "VmRSS", "VmHWM", "nonvoluntary_ctxt_switches", "steal", "busy", "idle", "load1", "other_rt",
                "overruns", "cycle"]
        f.write(",".join(keys) + "\n")
        for x in samples:
            f.write(",".join(str(x.get(k, "")) for k in keys) + "\n")
    return 0 if not failed else 1


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=env_f("SOAK_S", 600.0), help="seconds in RUN (SOAK_S)")
    ap.add_argument("--period", type=float, default=env_f("SOAK_PERIOD", 2.0))
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--table", default=os.environ.get("SOAK_TABLE") or str(BUILD / "demo/crank_gamma2/table.bin"),
                    help="table file, or 'synthetic' (tests/hil/make_path.py + vsatable build)")
    ap.add_argument("--out", default=str(BUILD / "soak"))
    ap.add_argument("--sample-s", type=float, default=env_f("SOAK_SAMPLE_S", 2.0))
    ap.add_argument("--rss-kb", type=int, default=int(env_f("SOAK_RSS_KB", 1024)))
    ap.add_argument("--drift-ms", type=float, default=env_f("SOAK_DRIFT_MS", 5.0))
    ap.add_argument("--watchdog-ms", type=float, default=env_f("SOAK_WATCHDOG_MS", 200.0),
                    help="vsaexec --watchdog-ms and --overrun-periods in ms (SOAK_WATCHDOG_MS, default 200; "
                         "vsaexec's own default 4 command periods, 8 ms)")
    ap.add_argument("--follow-rad", type=float, default=env_f("SOAK_FOLLOW_RAD", 0.5),
                    help="vsaexec --following-window and --drive-follow-window, rad (SOAK_FOLLOW_RAD, default 0.5; "
                         "a stalled simulator lags its targets)")
    ap.add_argument("--fw-sync-ms", type=float, default=env_f("SOAK_FW_SYNC_MS", 200.0),
                    help="the drives' RPDO deadline, vsaexec --drive-timeout-ms (SOAK_FW_SYNC_MS, default 200; "
                         "vsaexec's own 50)")
    ap.add_argument("--inner", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--netns", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.inner:
        sys.exit(inner(a))
    if a.duration <= 0 or a.period <= 0:
        ap.error("duration and period must be positive")
    unshare = ["unshare", "-n"] if os.geteuid() == 0 else ["unshare", "-rn"]
    try:
        can_ns = subprocess.run(unshare + ["true"], capture_output=True).returncode == 0
    except FileNotFoundError:
        can_ns = False
    args = [sys.executable, os.path.abspath(__file__), "--inner"] + sys.argv[1:]
    if can_ns:
        sys.exit(subprocess.run(unshare + args + ["--netns"]).returncode)
    print("soak: cannot create a network namespace (unshare -n): running without LCM")
    sys.exit(subprocess.run(args).returncode)


if __name__ == "__main__":
    main()
