#!/usr/bin/env python3
"""Prints the make-demo summary: planner cost, table, executor run on vcan, pictures.

Usage: demo_summary.py PLAN_DIR HIL_DIR
"""
import json
import os
import sys


def summary_line(path):
    """The executor's 'vsaexec: summary k=v ...' line as a dict."""
    with open(path) as f:
        for line in f:
            if line.startswith("vsaexec: summary"):
                return dict(kv.split("=", 1) for kv in line.split()[2:] if "=" in kv)
    return {}


def main(plan_dir, hil_dir):
    rep = json.load(open(os.path.join(plan_dir, "report.json")))
    s = summary_line(os.path.join(hil_dir, "vsaexec.out"))
    hil = {}
    hs = os.path.join(hil_dir, "hil-summary.json")
    if os.path.exists(hs):
        hil = json.load(open(hs))
    opt = rep["optimum"]
    cert = rep["certificate"]
    tab = rep["table"]
    print("=" * 72)
    print(f"make demo: {rep['task']} ({rep['boundary']})")
    print(f"  planner optimum   cost {opt['cost']:.5f}, elbow {opt['elbow']}, winding {opt['winding']}")
    print(f"  certificate (DP)  costs {['%.5f' % c for c in cert['costs']]}: {cert['verdict']}")
    print(f"  classes           {len(rep['classes'])} cyclic classes "
          f"({sum(c['culled'] for c in rep['classes'])} culled by the lower bound)")
    bl = rep["baseline"]
    print(f"  baseline          completed={bl['completed']} closed={bl['closed']} cost={bl['cost']}")
    print(f"  table             {tab['size_bytes']} bytes, {tab['knots']} knots, "
          f"max error {max(tab['max_error']):.2e} rad (tolerance {tab['tolerance']:.0e})")
    if s:
        print(f"  executor on vcan  ({hil.get('mode', '?')} mode) exit {s.get('exit')}, end {s.get('end')}, "
              f"cycles {s.get('cycles')}, max tracking error {float(s.get('max_track_err', 'nan')):.4f} rad, "
              f"overruns {s.get('overruns')}, bus load {100 * float(s.get('bus_load', 'nan')):.1f} % "
              "(default configuration, worst-case frames)")
        print(f"                    CAN frames sent {s.get('can_tx')}, received {s.get('can_rx')}, "
              f"rejected {s.get('rx_bad')}, foreign {s.get('rx_foreign')}")
    else:
        print("  executor on vcan  no summary line (see " + hil_dir + ")")
    print("  pictures          " + ", ".join(os.path.join(plan_dir, p) for p in ("surface.png", "roadmap.svg", "cycle.gif")))
    print("  outputs           " + ", ".join(os.path.join(plan_dir, p) for p in ("report.json", "path.csv", "table.bin")))
    print(f"  bus log           {os.path.join(hil_dir, 'candump.log')}")
    print("=" * 72)
    return 0 if s.get("exit") == "0" else 1


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))
