"""Write a synthetic path.csv of the planner's shape, for tests and demos before
the planner's output exists (and as the fuzz seed source).

usage: synth_path.py A|B OUT.csv [ROWS]
A: no winding. B: joint 1 turns +1 and joint 3 turns -1 per cycle (a crank).
Columns t,qp1,qp2,qp3,qc1,qc2,qc3,phi1..phi6 with qp = phi1..3 and
qc = c0 * exp(xi * phi) for the VSA channels (c0 = 1, xi = 1), so that
phi_c = ln(qc / c0) / xi. Same formulas as executor/test/test_paths.h.
"""
import math
import sys


def path(which, u):
    w = 2 * math.pi
    if which == "A":
        p = [0.9 * math.sin(w * u) + 0.35 * math.cos(2 * w * u) + 0.2,
             -1.1 * math.sin(w * u + 0.5) + 0.15 * math.sin(3 * w * u) - 0.4,
             0.6 * math.cos(w * u - 0.3) + 0.1 * math.sin(5 * w * u) + 0.3]
    else:
        p = [-math.pi + w * u + 0.4 * math.sin(w * u),
             0.8 * math.sin(w * u + 1.0) - 0.2 * math.cos(2 * w * u) + 0.5,
             math.pi - w * u + 0.25 * math.sin(2 * w * u)]
    for j in range(3):
        a = 0.45 if which == "A" else 0.6
        ph = 0.7 * j + (0.0 if which == "A" else 0.4)
        p.append(0.78 + a * math.sin(w * u + ph) + 0.08 * math.sin(3 * w * u + j))
    return p


def main(argv):
    if len(argv) not in (3, 4) or argv[1] not in ("A", "B"):
        print(__doc__, file=sys.stderr)
        return 2
    which, out = argv[1], argv[2]
    rows = int(argv[3]) if len(argv) == 4 else 2001
    with open(out, "w") as f:
        f.write("t,qp1,qp2,qp3,qc1,qc2,qc3,phi1,phi2,phi3,phi4,phi5,phi6\n")
        for r in range(rows):
            u = 1.0 if r == rows - 1 else r / (rows - 1)
            p = path(which, u)
            qc = [math.exp(x) for x in p[3:]]
            f.write(",".join("%.17g" % v for v in [u] + p[:3] + qc + p) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
