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

usage: make_path.py [--variant V] [--rows N] OUT.csv
"""
import argparse
import math


def path(u, variant):
    w = 2 * math.pi * u
    phi = [0.3 + 0.6 * math.sin(w),
           -0.4 + 0.5 * math.sin(w + 1.0),
           0.2 + 0.4 * math.cos(w),
           0.75 + 0.5 * math.sin(w + 0.5),
           0.75 + 0.4 * math.cos(w - 0.3),
           0.75 + 0.3 * math.sin(2 * w)]
    if variant == "bump":
        b = 0.15 * math.sin(math.pi * u) ** 4
        phi = [p + b * s for p, s in zip(phi, (1, -1, 1, 0.5, -0.5, 0.5))]
    elif variant == "offset":
        phi[0] += 0.4
    return phi


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variant", choices=["nominal", "bump", "offset"], default="nominal")
    ap.add_argument("--rows", type=int, default=201)
    ap.add_argument("out")
    a = ap.parse_args()
    with open(a.out, "w") as f:
        f.write("t,qp1,qp2,qp3,qc1,qc2,qc3,phi1,phi2,phi3,phi4,phi5,phi6\n")
        for i in range(a.rows):
            u = i / (a.rows - 1)
            phi = path(u, a.variant)
            qc = [0.5 + 0.4 * math.sin(2 * math.pi * u + k) for k in range(3)]
            f.write(",".join("%.12g" % v for v in [u] + phi[:3] + qc + phi) + "\n")


if __name__ == "__main__":
    main()
