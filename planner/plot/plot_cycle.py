#!/usr/bin/env python3
"""Draws DIR/cycle.gif: the planned arm over one cycle of the task.

Left: the three links and the crank (the hand's path), with the hand's
compliance ellipse (realised by the joints, C = Jp diag(qc) Jp^T) over the
task's C_x(t) (dashed); both are drawn as {d : d^T C^-1 d = 1}, scaled by one
factor. Right: the six actuator positions as markers moving on their ranges
(joint angles without a limit on [-pi, pi]). Everything comes from
DIR/cycle_frames.json, which vsaplan writes (planner/REPORT_FORMAT.md); this
script only draws.
Usage: plot_cycle.py DIR [--frame K --png FILE]   (one frame as a PNG, for checking)
"""
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402


def ellipse(c, scale, n=80):
    """Points of {d : d^T C^-1 d = 1} scaled, around the origin (C = [c11, c12, c22])."""
    m = np.array([[c[0], c[1]], [c[1], c[2]]])
    w, v = np.linalg.eigh(m)
    a = np.linspace(0, 2 * np.pi, n)
    unit = np.stack([np.cos(a), np.sin(a)])
    return scale * (v @ (np.sqrt(np.maximum(w, 0))[:, None] * unit))


def main(d, frame=None, png=None):
    data = json.load(open(os.path.join(d, "cycle_frames.json")))
    frames = data["frames"]
    reach = data["reach"]
    rng = data["actuator_range"]
    # One scale for both ellipses: the largest task semi-axis is a quarter of the reach.
    big = max(np.sqrt(np.linalg.eigvalsh(np.array([[f["task_C"][0], f["task_C"][1]], [f["task_C"][1], f["task_C"][2]]])).max())
              for f in frames)
    scale = 0.15 * reach / big
    fig, (ax, ab) = plt.subplots(1, 2, figsize=(10, 4.6), gridspec_kw={"width_ratios": [1.15, 1]})
    hand = np.array(data["hand_path"])
    ax.plot(hand[:, 0], hand[:, 1], color="0.6", lw=1, label="crank (hand path)")
    ax.plot([0], [0], "ks", ms=7)
    lim = reach * 1.05
    ax.set_xlim(-0.35 * lim, lim)
    ax.set_ylim(-0.68 * lim, 0.68 * lim)
    ax.set_aspect("equal")
    ax.set_xlabel("x (reach L)")
    ax.set_ylabel("y")
    links, = ax.plot([], [], "-o", color="tab:blue", lw=4, ms=6, mfc="white", label="links")
    crank_arm, = ax.plot([], [], "-", color="0.3", lw=2)
    hand_el, = ax.plot([], [], color="tab:red", lw=2, label="hand compliance")
    task_el, = ax.plot([], [], "--", color="black", lw=1.2, label="task compliance $C_x(t)$")
    title = ax.set_title("")
    ax.legend(loc="upper left", fontsize=7)
    centre = hand.mean(axis=0)
    # Actuator ranges: one horizontal bar per actuator, position normalised to its range.
    names = [r["name"] for r in rng]
    for i, r in enumerate(rng):
        ab.plot([0, 1], [i, i], color="0.8", lw=8, solid_capstyle="butt")
        lo, hi = r["lo"], r["hi"]
        ab.text(-0.03, i, "%s\n[%.2f, %.2f]%s" % (names[i], lo, hi, " (wraps)" if r["wraps"] else ""),
                ha="right", va="center", fontsize=7)
    marks = ab.scatter(np.zeros(6), np.arange(6), s=90, c=["tab:blue"] * 3 + ["tab:orange"] * 3, zorder=3,
                       edgecolors="black")
    vals = [ab.text(1.03, i, "", va="center", fontsize=7) for i in range(6)]
    ab.set_xlim(-0.02, 1.22)
    ab.set_ylim(-0.7, 5.7)
    ab.invert_yaxis()
    ab.axis("off")
    ab.set_title("actuator positions on their ranges (rad)", fontsize=9)
    fig.suptitle("%s: the optimal cycle (G of the drawn path %.5f)" % (data["task"], data["cost"]), fontsize=11)
    fig.tight_layout()

    def draw(k):
        f = frames[k]
        p = np.array(f["points"])
        links.set_data(p[:, 0], p[:, 1])
        crank_arm.set_data([centre[0], p[3, 0]], [centre[1], p[3, 1]])
        for line, c in ((hand_el, f["hand_C"]), (task_el, f["task_C"])):
            e = ellipse(c, scale)
            line.set_data(p[3, 0] + e[0], p[3, 1] + e[1])
        title.set_text("t = %.3f" % f["t"])
        x = [(f["phi"][i] - r["lo"]) / (r["hi"] - r["lo"]) for i, r in enumerate(rng)]
        marks.set_offsets(np.stack([np.clip(x, 0, 1), np.arange(6)], axis=1))
        for i in range(6):
            vals[i].set_text("%.3f" % f["phi"][i])
        return links, crank_arm, hand_el, task_el, marks

    if frame is not None:
        draw(frame)
        fig.savefig(png, dpi=90)
        return
    anim = FuncAnimation(fig, draw, frames=len(frames), blit=False)
    tmp = os.path.join(d, ".cycle.gif.tmp.gif")
    anim.save(tmp, writer=PillowWriter(fps=12), dpi=72)
    os.replace(tmp, os.path.join(d, "cycle.gif"))


if __name__ == "__main__":
    args = sys.argv[1:]
    if not args:
        sys.exit(__doc__)
    if "--frame" in args:
        k = int(args[args.index("--frame") + 1])
        out = args[args.index("--png") + 1]
        main(args[0], k, out)
    else:
        main(args[0])
