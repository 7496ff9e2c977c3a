"""Plot a lookup table's six channels and speeds over one cycle (used by `vsatable plot`).

usage: plot_table.py SAMPLES.csv KNOTS.csv OUT.png TITLE
SAMPLES.csv: u,phi1..phi6,dphi1..dphi6 (from vsatable); KNOTS.csv: u,phi1..phi6 without header.
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main(argv):
    if len(argv) != 5:
        print(__doc__, file=sys.stderr)
        return 2
    samples, knots, out, title = argv[1:]
    s = np.genfromtxt(samples, delimiter=",", names=True)
    k = np.loadtxt(knots, delimiter=",", ndmin=2)
    fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    names = ["phi1", "phi2", "phi3", "phi4", "phi5", "phi6"]
    for c, name in enumerate(names):
        row = 0 if c < 3 else 1
        line, = axes[row][0].plot(s["u"], s[name], label=name)
        axes[row][0].plot(k[:, 0], k[:, 1 + c], ".", color=line.get_color(), markersize=4)
        axes[row][1].plot(s["u"], s["d" + name], label="d" + name + "/du", color=line.get_color())
    axes[0][0].set_ylabel("primary joint angle [rad]")
    axes[1][0].set_ylabel("VSA actuator position [rad]")
    axes[0][1].set_ylabel("dphi/du [rad per cycle]")
    axes[1][1].set_ylabel("dphi/du [rad per cycle]")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("phase u (dots: knots)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
