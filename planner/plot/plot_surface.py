#!/usr/bin/env python3
"""Draws DIR/surface.png: the feasible solution surface over (t, psi) per elbow branch.

Colour is the normalised VSA actuator positions (phi_c1, phi_c2, phi_c3) as RGB,
white where no configuration is feasible. Alignment curves are dashed; coregular
values are marked (filled: feasible singularity, hollow: infeasible). When the
roadmap (roadmap section of analysis.json) or an optimal path (path.csv, report.json)
is present, bifurcation points, premature terminations and the path are drawn too,
and every local optimum of a class that has more than one (report.json, "optima").
Usage: plot_surface.py DIR
"""
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

CASE_COLOURS = {"t1||t2": "tab:purple", "t1||t3": "black", "t2||t3": "tab:blue"}


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def plot_curve(ax, t, psi, **kw):
    """Plots psi(t), breaking the line where it wraps across +-pi."""
    t = np.asarray(t)
    p = wrap(psi)
    jumps = np.where(np.abs(np.diff(p)) > np.pi)[0]
    start = 0
    for j in list(jumps) + [len(p) - 1]:
        ax.plot(t[start:j + 1], p[start:j + 1], **kw)
        kw.pop("label", None)
        start = j + 1


def main(d):
    grid = np.load(os.path.join(d, "surface_grid.npy"))
    with open(os.path.join(d, "analysis.json")) as f:
        doc = json.load(f)
    an = doc["analysis"]
    path = None
    if os.path.exists(os.path.join(d, "path.csv")):
        path = np.genfromtxt(os.path.join(d, "path.csv"), delimiter=",", names=True)
    opt_elbow = None
    classes = []
    if os.path.exists(os.path.join(d, "report.json")):
        with open(os.path.join(d, "report.json")) as f:
            rep = json.load(f)
        opt_elbow = rep.get("optimum", {}).get("elbow")
        classes = rep.get("classes", [])
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.2), sharey=True)
    for e, name in enumerate(["up", "down"]):
        ax = axes[e]
        g = grid[e]
        img = np.ones(g.shape[:2] + (3,))
        feas = g[..., 0] > 0.5
        img[feas] = np.clip(g[..., 1:4][feas], 0, 1)
        ax.imshow(np.transpose(img, (1, 0, 2)), origin="lower", aspect="auto",
                  extent=[0, 1, -np.pi, np.pi], interpolation="nearest")
        seen = set()
        for c in an["alignment_curves"]:
            if c["elbow"] != name:
                continue
            pair = c["case"].split(",")[0]
            lab = c["case"] if c["case"] not in seen else None
            seen.add(c["case"])
            ls = "--" if c["case"].endswith("a>0") else ":"
            plot_curve(ax, c["t"], c["psi"], color=CASE_COLOURS.get(pair, "grey"), ls=ls, lw=1.2, label=lab)
        for cv in an["coregular_values"]:
            if cv["elbow"] != name:
                continue
            feasible = cv["singularity"]["feasible"]
            ax.plot(cv["t"], wrap(cv["psi"]), "o", ms=7, mec="red", mfc="red" if feasible else "none", mew=1.5)
        rm = doc.get("roadmap", {})
        if rm.get(name):
            # Bifurcation points where the boundary tracker located them, marked by
            # the kind the roadmap gave the event there.
            events = [n for n in rm[name]["nodes"] if n["kind"] in ("joint_limit", "premature")]
            for term in rm.get("tracker", {}).get("terminations", []):
                if term["elbow"] != name:
                    continue
                near = [n for n in events if abs(n["t"] - term["t"]) < 1e-5]
                if not near:
                    continue
                if near[0]["kind"] == "joint_limit":
                    ax.plot(term["t"], wrap(term["psi"]), "D", ms=6, mec="k", mfc="0.6")
                else:
                    ax.plot(term["t"], wrap(term["psi"]), "X", ms=8, mec="k", mfc="orange")
        # Classes with more than one local optimum: every optimum, one colour per class
        # and one line style per optimum.
        multi = [(i, c) for i, c in enumerate(classes) if c.get("elbow") == name and len(c.get("optima", [])) > 1]
        for m, (i, c) in enumerate(multi):
            colour = ["cyan", "yellow", "lime", "orange"][m % 4]
            for k, o in enumerate(c["optima"]):
                tp = np.array(o["t_psi"])
                plot_curve(ax, tp[:, 0], tp[:, 1], color=colour, lw=1.8, ls=["-", "--", ":", "-."][k % 4],
                           label="class %d: local optimum %d, G = %.4f" % (i, k + 1, o["cost"]))
        if path is not None and opt_elbow == name:
            psi = wrap(path["qp1"] + path["qp2"] + path["qp3"])
            plot_curve(ax, path["t"], psi, color="magenta", lw=2.5, label="optimal path")
        ax.set_title(f"elbow {name}: feasible surface, colour = (phi_c1, phi_c2, phi_c3)")
        ax.set_xlabel("t")
        ax.set_xlim(0, 1)
        ax.set_ylim(-np.pi, np.pi)
        ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    axes[0].set_ylabel("psi = qp1+qp2+qp3 [rad]")
    fig.suptitle(f"{doc.get('task', '')}: dashed a>0 / dotted a<0 alignments; red dots coregular "
                 "(filled = feasible singularity); grey diamonds joint-limit bifurcations; "
                 "orange crosses premature terminations", fontsize=9)
    fig.tight_layout()
    tmp = os.path.join(d, ".surface.png.tmp")
    fig.savefig(tmp, dpi=110, format="png")
    os.replace(tmp, os.path.join(d, "surface.png"))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
