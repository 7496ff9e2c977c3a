#!/usr/bin/env python3
"""Synthetic smooth periodic path CSVs for the HIL scenarios, until (and besides)
the planner's: the columns `vsatable build --csv` reads
(t,qp1,qp2,qp3,qc1,qc2,qc3,phi1..phi6), rows t = 0..1 inclusive.

phi1..phi3 (primary joints) swing 0.8 to 1.2 rad peak to peak per cycle, phi4..phi6
(VSA actuators) stay within [0.25, 1.25] (inside [0, 1.5]). qp copies phi1..3
(rigid joints at equilibrium), qc is a plausible compliance (informational only).

Variants:
  nominal  the reference path
  bump     nominal plus a bump that vanishes with its slope at u = 0 (and 1):
           continuous with nominal at the cycle boundary, so a hot swap is accepted
  offset   nominal shifted by 0.4 rad on phi1: not continuous, a swap is refused
  crank    phi1 turns once per cycle (winding 1, like the crank task), the rest nominal

usage: make_path.py [--variant V] [--rows N] OUT.csv
"""
import argparse
import os
import sys

# One generator of the project's synthetic paths: tests/runtime/paths.py.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "runtime"))
import paths  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variant", choices=["nominal", "bump", "offset", "crank"], default="nominal")
    ap.add_argument("--rows", type=int, default=201)
    ap.add_argument("out")
    a = ap.parse_args()
    paths.write_csv(a.out, a.variant, a.rows)


if __name__ == "__main__":
    main()
