"""Synthetic periodic paths for the runtime tests (CSV columns as vsatable/mktable
read them: t,qp1,qp2,qp3,qc1,qc2,qc3,phi1..phi6, rows t = 0..1 inclusive).

Variants: "nominal" (all channels oscillate), "crank" (phi1 turns once per cycle,
winding k = 1, like the crank task), "bump" (nominal plus a bump that vanishes
with its slope at u = 0: continuous with nominal), "offset" (nominal with phi1
shifted 0.4 rad: not continuous)."""
import math


def phi_at(u, variant):
    w = 2 * math.pi * u
    phi = [0.3 + 0.6 * math.sin(w), -0.4 + 0.5 * math.sin(w + 1.0), 0.2 + 0.4 * math.cos(w),
           0.75 + 0.5 * math.sin(w + 0.5), 0.75 + 0.4 * math.cos(w - 0.3), 0.75 + 0.3 * math.sin(2 * w)]
    if variant == "crank":
        phi[0] = 0.5 + w + 0.2 * math.sin(w)
    elif variant == "bump":
        b = 0.15 * math.sin(math.pi * u) ** 4
        phi = [p + b * s for p, s in zip(phi, (1, -1, 1, 0.5, -0.5, 0.5))]
    elif variant == "offset":
        phi[0] += 0.4
    return phi


def write_csv(path, variant="nominal", rows=401):
    with open(path, "w") as f:
        f.write("t,qp1,qp2,qp3,qc1,qc2,qc3,phi1,phi2,phi3,phi4,phi5,phi6\n")
        for i in range(rows):
            u = i / (rows - 1)
            phi = phi_at(u, variant)
            qc = [0.5 + 0.4 * math.sin(2 * math.pi * u + k) for k in range(3)]
            f.write(",".join("%.15g" % v for v in [u] + phi[:3] + qc + phi) + "\n")
