"""The generalisation family: crank tasks nobody tuned the planner to.

FAMILY_SIZE cranks drawn at random with a fixed seed inside the dexterous
workspace (every hand orientation reachable on both elbows), gamma in [2, 10],
lambda2 in [0.05, 0.15]. The crank centre is drawn on the x axis, so that every
task keeps the mirror symmetry y -> -y, t -> 1 - t of PLANNER.md section 5 and
both elbows must reach the same optimum: an oracle that cannot be tuned to.

Each task either plans, with the independent DP certificate confirming the
optimum and both elbows equal, or is refused with exit status 2 and a named
reason. On every planned task no class's proven lower bound exceeds its class's
cost, and a class is culled only when its bound is above the optimum.

`make test` runs the first FAMILY_IN_TEST tasks; `make bench` runs them all
(FAMILY=all) and prints the culling table (also written to
build/test-plan/family/culling.md).
"""
import json
import math
import os
import subprocess

import numpy as np
import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
BIN = os.path.join(ROOT, "build", "bin")
OUT = os.path.join(ROOT, "build", "test-plan", "family")
SEED = 20240614
FAMILY_SIZE = 24
FAMILY_IN_TEST = 6
LINKS = (0.46, 0.43, 0.11)


def family():
    """The family's task files (dicts), in draw order."""
    rng = np.random.RandomState(SEED)
    inner = abs(LINKS[0] - LINKS[1]) + LINKS[2]   # every psi reachable between these radii
    outer = LINKS[0] + LINKS[1] - LINKS[2]
    tasks = []
    for k in range(FAMILY_SIZE):
        cx = rng.uniform(inner + 0.08, outer - 0.08)
        rho = rng.uniform(0.05, min(0.25, outer - cx - 0.02, cx - inner - 0.02))
        gamma = rng.uniform(2, 10)
        lambda2 = rng.uniform(0.05, 0.15)
        tasks.append({"name": "family%02d" % k,
                      "task": {"kind": "crank", "center": [round(cx, 4), 0.0], "radius": round(rho, 4),
                               "gamma": round(gamma, 3), "lambda2": round(lambda2, 4)}})
    return tasks


def selected():
    n = FAMILY_SIZE if os.environ.get("FAMILY") == "all" else FAMILY_IN_TEST
    return family()[:n]


RESULTS = {}


def plan(task):
    os.makedirs(OUT, exist_ok=True)
    path = os.path.join(OUT, task["name"] + ".json")
    with open(path, "w") as f:
        json.dump(task, f, indent=1)
    out = os.path.join(OUT, task["name"])
    r = subprocess.run([os.path.join(BIN, "vsaplan"), "plan", "--task", path, "--out", out, "--quiet", "--no-plot"],
                       cwd=ROOT, capture_output=True, text=True, timeout=900)
    return r, out


@pytest.mark.parametrize("task", selected(), ids=lambda t: t["name"])
def test_family_task_plans_and_is_certified_or_is_refused_with_a_reason(task):
    r, out = plan(task)
    t = task["task"]
    row = {"name": task["name"], "gamma": t["gamma"], "lambda2": t["lambda2"], "center": t["center"][0],
           "radius": t["radius"], "rc": r.returncode}
    RESULTS[task["name"]] = row
    if r.returncode == 2:
        # Refused: the message names what stops the task, and nothing is left behind.
        assert r.stderr.startswith("vsaplan: task:"), r.stderr
        assert not os.path.exists(out) and not os.path.exists(out + ".partial")
        row["refused"] = r.stderr.strip().splitlines()[0][:90]
        return
    assert r.returncode == 0, r.stdout + r.stderr
    rep = json.load(open(os.path.join(out, "report.json")))
    cert = rep["certificate"]
    assert cert["confirms"], cert["verdict"]
    best = rep["optimum"]["cost"]
    up, down = rep["optimum_per_elbow"]["up"], rep["optimum_per_elbow"]["down"]
    assert up is not None and down is not None, rep["optimum_per_elbow"]
    assert abs(up - down) <= 1e-5 * best, (up, down)
    assert rep["roadmap"]["up"] == rep["roadmap"]["down"]
    # The boundary-edge tracker and the sweep found the same events, both ways.
    assert rep["roadmap"]["tracker"]["agrees"], rep["roadmap"]["tracker"]
    optimum_class = min((c for c in rep["classes"] if c["cost"] is not None), key=lambda c: c["cost"])
    for c in rep["classes"]:
        assert c["culled"] != c["optimised"], c
        # Each level's value is a bound (the class keeps the largest): never above
        # the true cost of a feasible path of the class, nor above its optimised
        # (discretised) cost beyond that cost's own grid error.
        assert c["lower_bound"] == max(c["bounds"]), c
        if c["culled"]:
            assert c["lower_bound"] > best, c
        else:
            assert c["cost"] is not None and c["true_cost"] is not None, c
            assert c["lower_bound"] <= c["true_cost"] * (1 + 1e-9), c
            assert c["lower_bound"] <= c["cost"] + abs(c["true_cost"] - c["cost"]) + 1e-9 * c["cost"], c
            # The optimum is the least cost up to the tie of REPORT_FORMAT.md ("optimum").
            assert c["cost"] >= best * (1 - 1e-8), c
    row.update(classes=len(rep["classes"]), optimised=rep["search"]["optimised"], culled=rep["search"]["culled"],
               optimum=best, bound=optimum_class["lower_bound"], dp=cert["costs"][-1],
               total_s=rep["timings_s"]["total"], optima=optimum_class["local_optima"])


def teardown_module(module):
    """The culling table (markdown) of what ran."""
    if not RESULTS:
        return
    lines = ["| task | gamma | lambda2 | centre x | radius | classes | optimised | culled | optimum | its bound | "
             "DP (nt 400) | local optima | plan s |", "|" + "---|" * 13]
    for name in sorted(RESULTS):
        r = RESULTS[name]
        if "refused" in r:
            lines.append("| %s | %.2f | %.3f | %.3f | %.3f | refused (exit 2): %s |||||||" %
                         (name, r["gamma"], r["lambda2"], r["center"], r["radius"], r["refused"]))
        elif "classes" in r:
            lines.append("| %s | %.2f | %.3f | %.3f | %.3f | %d | %d | %d | %.5f | %.4f (%.0f %%) | %.5f | %d | %.1f |" %
                         (name, r["gamma"], r["lambda2"], r["center"], r["radius"], r["classes"], r["optimised"],
                          r["culled"], r["optimum"], r["bound"], 100 * r["bound"] / r["optimum"], r["dp"], r["optima"],
                          r["total_s"]))
        else:
            lines.append("| %s | %.2f | %.3f | %.3f | %.3f | FAILED (exit %d) |||||||" %
                         (name, r["gamma"], r["lambda2"], r["center"], r["radius"], r["rc"]))
    text = "\n".join(lines) + "\n"
    os.makedirs(OUT, exist_ok=True)
    with open(os.path.join(OUT, "culling.md"), "w") as f:
        f.write(text)
    print("\n" + text)
