"""End-to-end tests of `vsaplan plan` on both reference tasks, and of its bad-input handling.

The plan of each task is computed once (module fixture) into build/test-plan/<task>;
the tests then check what a user relies on: the optimum is confirmed by the
independent DP certificate, both elbows give the same cost (the crank's mirror
symmetry), every class is accounted for and culled only on its proven bound, the
path is periodic and on the task, and the table validates and meets its tolerance.
"""
import csv
import json
import math
import os
import subprocess

import numpy as np
import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
BIN = os.path.join(ROOT, "build", "bin")
OUT = os.path.join(ROOT, "build", "test-plan")
TASKS = {"gamma2": "planner/tasks/crank_gamma2.json", "gamma10": "planner/tasks/crank_gamma10.json"}


def vsaplan(*args, **kw):
    return subprocess.run([os.path.join(BIN, "vsaplan"), *args], cwd=ROOT, capture_output=True, text=True, **kw)


@pytest.fixture(scope="module", params=sorted(TASKS))
def plan(request):
    out = os.path.join(OUT, request.param)
    r = vsaplan("plan", "--task", TASKS[request.param], "--out", out, "--quiet")
    assert r.returncode == 0, r.stdout + r.stderr
    with open(os.path.join(out, "report.json")) as f:
        rep = json.load(f)
    return request.param, out, rep, r.stdout


def test_certificate_confirms_the_optimum(plan):
    name, out, rep, stdout = plan
    cert = rep["certificate"]
    assert cert["confirms"], cert["verdict"]
    assert len(cert["costs"]) == 3
    best = rep["optimum"]["cost"]
    # The DP, a search over a discretisation of the whole feasible set, finds nothing
    # cheaper than the roadmap's optimum beyond its resolution; and it converges to it.
    assert cert["costs"][-1] > best * (1 - 0.005)
    assert abs(cert["costs"][-1] - best) < 0.005 * best
    assert abs(cert["costs"][-1] - cert["costs"][-2]) < abs(cert["costs"][1] - cert["costs"][0]) + 1e-3 * best


def test_mirror_symmetry_gives_both_elbows_the_same_cost(plan):
    _, _, rep, _ = plan
    up, down = rep["optimum_per_elbow"]["up"], rep["optimum_per_elbow"]["down"]
    assert up is not None and down is not None
    assert abs(up - down) < 1e-6 * up
    assert rep["roadmap"]["up"] == rep["roadmap"]["down"]
    # The boundary-edge tracker and the sweep found the same events, both ways.
    assert rep["roadmap"]["tracker"]["agrees"], rep["roadmap"]["tracker"]


def test_the_optimum_named_is_the_first_of_the_cheapest_up_to_rounding(plan):
    # REPORT_FORMAT.md, "optimum": mirror classes tie to rounding; the first wins.
    _, _, rep, _ = plan
    costs = [c["cost"] for c in rep["classes"]]
    least = min(x for x in costs if x is not None)
    first = next(i for i, x in enumerate(costs) if x is not None and x <= least * (1 + 1e-8))
    assert rep["optimum"]["route_index"] == rep["classes"][first]["route_index"]
    assert rep["optimum"]["cost"] == costs[first]


def test_every_class_is_accounted_for_and_culled_only_on_its_bound(plan):
    name, _, rep, _ = plan
    best = rep["optimum"]["cost"]
    cyclic = rep["roadmap"]["up"]["cyclic_routes"] + rep["roadmap"]["down"]["cyclic_routes"]
    assert len(rep["classes"]) == cyclic
    for c in rep["classes"]:
        assert c["culled"] != c["optimised"], c
        # Each level's value is a bound; the class keeps the largest (levels are not nested).
        assert c["lower_bound"] == max(c["bounds"]), c
        if c["culled"]:
            assert c["lower_bound"] > best
        else:
            assert c["cost"] is not None and c["true_cost"] is not None, c
            # The bound is below the true cost of a feasible path of the class, and
            # below the discretised optimum up to that optimum's own grid error.
            assert c["lower_bound"] <= c["true_cost"] * (1 + 1e-9), c
            assert c["lower_bound"] <= c["cost"] + (c["true_cost"] - c["cost"]) + 1e-9, c
            assert c["true_cost"] >= c["cost"] * (1 - 1e-9), c
            # The optimum is the least cost up to the tie of REPORT_FORMAT.md ("optimum").
            assert c["cost"] >= best * (1 - 1e-8), c
    # The bound culls nearly every class: at most one optimised class per elbow on
    # gamma = 2 (both elbows hold the optimum), at most eight on gamma = 10.
    limit = {"gamma2": 2, "gamma10": 8}[name]
    assert rep["search"]["optimised"] <= limit, rep["search"]
    assert rep["search"]["optimised"] + rep["search"]["culled"] == len(rep["classes"])
    conv = [x["cost"] for x in min((c for c in rep["classes"] if c["cost"]), key=lambda c: c["cost"])["convergence"]]
    assert len(conv) >= 3
    # Second-order convergence of the discretised cost: successive changes shrink.
    d = np.abs(np.diff(conv))
    assert all(d[k + 1] < d[k] for k in range(len(d) - 1)), conv


def test_search_does_not_depend_on_the_thread_count(plan, tmp_path):
    """The class search decides in rounds (class_optimizer.hpp): its culling, bound
    levels, notes and optima must come out the same with one thread as with three
    (and as the fixture's, one per core), whatever the threads' timing."""
    name, _, rep, _ = plan

    def search_of(r):
        classes = [{k: v for k, v in c.items() if k != "time_s"} for c in r["classes"]]
        return classes, r["search"], r["optimum"]

    for threads in ("1", "3"):
        out = tmp_path / ("t" + threads)
        r = vsaplan("plan", "--task", TASKS[name], "--out", str(out), "--quiet", "--no-plot",
                    "--no-certificate", "--search-threads", threads, timeout=600)
        assert r.returncode == 0, r.stderr
        other = json.load(open(out / "report.json"))
        assert search_of(other) == search_of(rep), threads


def test_path_is_periodic_on_the_task_and_within_limits(plan):
    name, out, rep, _ = plan
    rows = list(csv.DictReader(open(os.path.join(out, "path.csv"))))
    assert len(rows) > 1000
    t = np.array([float(r["t"]) for r in rows])
    q = np.array([[float(r[k]) for k in ("qp1", "qp2", "qp3", "qc1", "qc2", "qc3")] for r in rows])
    phi = np.array([[float(r["phi%d" % k]) for k in range(1, 7)] for r in rows])
    assert t[0] == 0 and abs(t[-1] - 1) < 1e-12
    w = rep["optimum"]["winding"]
    for j in range(3):
        assert abs(q[-1, j] - q[0, j] - 2 * math.pi * w[j]) < 1e-6
    assert np.abs(q[-1, 3:] - q[0, 3:]).max() < 1e-6
    assert q[:, 3:].min() >= 0.001 - 1e-9 and q[:, 3:].max() <= 10 + 1e-9
    # Forward map, written out independently here: hand on the crank, compliance C_x(t).
    gamma = 2.0 if name == "gamma2" else 10.0
    l = np.array([0.46, 0.43, 0.11])
    th = np.cumsum(q[:, :3], axis=1)
    p = np.zeros((len(t), 4, 2))
    for i in range(3):
        p[:, i + 1] = p[:, i] + l[i] * np.stack([np.cos(th[:, i]), np.sin(th[:, i])], axis=1)
    xp = p[:, 3]
    w2 = 2 * math.pi * t
    assert np.abs(xp - np.stack([0.5 + 0.2 * np.cos(w2), 0.2 * np.sin(w2)], axis=1)).max() < 1e-8
    C = np.zeros((len(t), 2, 2))
    for i in range(3):
        r_ = xp - p[:, i]
        tw = np.stack([-r_[:, 1], r_[:, 0]], axis=1)
        C += q[:, 3 + i, None, None] * tw[:, :, None] * tw[:, None, :]
    s, c = np.sin(w2), np.cos(w2)
    a, b = 0.1 / gamma, 0.1
    Cx = np.stack([np.stack([a * s * s + b * c * c, (b - a) * s * c], 1), np.stack([(b - a) * s * c, a * c * c + b * s * s], 1)], 1)
    assert np.abs(C - Cx).max() < 1e-8
    assert np.abs(phi[:, 3:] - np.log(q[:, 3:] / 0.001) / 5.86).max() < 1e-9
    # Its cost (piecewise-linear actuator path) is the optimum's, to resampling accuracy.
    dphi = np.diff(phi, axis=0)
    G = 0.5 * (dphi ** 2).sum() / np.diff(t).mean()
    assert abs(G - rep["optimum"]["cost"]) < 0.01 * rep["optimum"]["cost"]


def test_table_validates_and_meets_its_tolerance(plan):
    _, out, rep, stdout = plan
    tab = os.path.join(out, "table.bin")
    r = subprocess.run([os.path.join(BIN, "vsatable"), "validate", tab], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert max(rep["table"]["max_error"]) <= rep["table"]["tolerance"]
    assert rep["table"]["size_bytes"] == os.path.getsize(tab)
    for pic in ("surface.png", "roadmap.svg"):
        assert os.path.getsize(os.path.join(out, pic)) > 1000
    assert "table.bin:" in stdout and "optimum: cost" in stdout


def test_cycle_animation_shows_the_planned_arm_over_one_cycle(plan):
    from PIL import Image

    _, out, rep, _ = plan
    gif = Image.open(os.path.join(out, "cycle.gif"))
    assert gif.format == "GIF" and gif.n_frames >= 24
    frames = json.load(open(os.path.join(out, "cycle_frames.json")))
    assert len(frames["frames"]) == gif.n_frames
    assert len(frames["actuator_range"]) == 6
    ts = [f["t"] for f in frames["frames"]]
    assert ts[0] == 0 and all(b > a for a, b in zip(ts, ts[1:])) and ts[-1] > 0.9
    for f in frames["frames"]:
        # The hand's compliance ellipse is the one the joints realise: it must be the task's.
        assert np.abs(np.array(f["hand_C"]) - np.array(f["task_C"])).max() < 1e-7
        # The hand is on the crank, and the arm's links have the robot's lengths.
        p = np.array(f["points"])
        assert np.allclose(np.linalg.norm(np.diff(p, axis=0), axis=1), [0.46, 0.43, 0.11])
        w = 2 * math.pi * f["t"]
        assert np.abs(p[3] - [0.5 + 0.2 * math.cos(w), 0.2 * math.sin(w)]).max() < 1e-7
        for v, r in zip(f["phi"], frames["actuator_range"]):
            assert r["lo"] - 1e-9 <= v <= r["hi"] + 1e-9


def test_free_boundary_is_a_relaxation_of_periodic():
    # Free endpoints can only lower the optimum of the periodic problem.
    per = os.path.join(OUT, "gamma2", "report.json")
    if not os.path.exists(per):
        pytest.fail("periodic plan of gamma2 missing")
    out = os.path.join(OUT, "gamma2-free")
    r = vsaplan("plan", "--task", TASKS["gamma2"], "--out", out, "--boundary", "free", "--quiet", "--no-plot")
    assert r.returncode == 0, r.stderr
    free = json.load(open(os.path.join(out, "report.json")))
    periodic = json.load(open(per))
    assert free["boundary"] == "free"
    assert free["optimum"]["cost"] <= periodic["optimum"]["cost"] * (1 + 1e-6)
    assert free["certificate"]["confirms"], free["certificate"]["verdict"]


def test_fixed_boundary_pins_both_ends():
    out = os.path.join(OUT, "gamma2-fixed")
    r = vsaplan("plan", "--task", TASKS["gamma2"], "--out", out, "--boundary", "fixed", "--quiet", "--no-plot")
    assert r.returncode == 0, r.stderr
    rep = json.load(open(os.path.join(out, "report.json")))
    assert rep["boundary"] == "fixed"
    rows = list(csv.DictReader(open(os.path.join(out, "path.csv"))))
    first = np.array([float(rows[0][k]) for k in ("qp1", "qp2", "qp3", "qc1", "qc2", "qc3")])
    last = np.array([float(rows[-1][k]) for k in ("qp1", "qp2", "qp3", "qc1", "qc2", "qc3")])
    w = rep["optimum"]["winding"]
    assert np.abs(last[:3] - first[:3] - 2 * math.pi * np.array(w)).max() < 1e-6
    assert np.abs(last[3:] - first[3:]).max() < 1e-6
    assert rep["certificate"]["confirms"], rep["certificate"]["verdict"]


BAD = [
    ('{"robot": {"links": [0.46, -0.43, 0.11]}}', "robot.links[1]"),
    ('{"robot": {"qc_limits": [10, 0.001]}}', "robot.qc_limits"),
    ('{"task": {"gamma": "two"}}', "task.gamma"),
    ('{"task": {"gamma": NaN}}', "not valid JSON"),
    ('{"task": {"radius": 0}}', "task.radius"),
    ('{"robot": {"linx": [1, 1, 1]}}', "robot.linx: unknown field"),
    ('{"task": {"kind": "samples"}}', "task.t: missing"),
    ('{"task": {"radius": -0.1}}', "task.radius: must be > 0"),
    # a task outside the workspace
    ('{"task": {"center": [3.0, 0.0]}}', "outside the workspace"),
    # a compliance no configuration can realise
    ('{"robot": {"qc_limits": [0.001, 0.002]}}', "cannot be realised within the qc limits"),
    ('{"robot": {"qp_limits": [[-0.1, 0.1], null, null]}}', "excluded by robot.qp_limits[0]"),
    # feasible at t = 0 but no cyclic path: what stops it, and where
    ('{"robot": {"qp_limits": [[-0.3, 0.6], null, null]}}',
     "no feasible cyclic path: no route from t=0 reaches t=1, every feasible self-motion path ends early; "
     "premature terminations at t=0.07"),
]


@pytest.mark.parametrize("text,needle", BAD)
def test_bad_input_is_refused_with_exit_2_and_leaves_no_outputs(tmp_path, text, needle):
    task = tmp_path / "task.json"
    task.write_text(text)
    out = tmp_path / "out"
    r = vsaplan("plan", "--task", str(task), "--out", str(out), "--quiet", "--no-certificate", timeout=300)
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert needle in r.stderr, r.stderr
    assert not out.exists() and not (tmp_path / "out.partial").exists()


def test_path_resting_on_a_limit_is_planned_into_a_valid_table(tmp_path):
    """qp1 limited to [0, 1.2]: the optimum rests on the qc lower limit for a
    stretch. The path stays within the limits (projection steps back onto them are
    reported, tiny) and the table writer accepts the interpolant within its
    tolerance of the limit (it once refused it: 'internal error: table writer')."""
    task = tmp_path / "task.json"
    task.write_text('{"robot": {"qp_limits": [[0.0, 1.2], null, null]}}')
    out = tmp_path / "out"
    r = vsaplan("plan", "--task", str(task), "--out", str(out), "--quiet", "--no-certificate", timeout=300)
    assert r.returncode == 0, r.stderr
    rep = json.load(open(out / "report.json"))
    clamped = rep["table"]["path_clamped_to_limits"]
    assert 0 <= clamped < 1e-5, clamped
    v = subprocess.run([os.path.join(BIN, "vsatable"), "validate", str(out / "table.bin")],
                       capture_output=True, text=True)
    assert v.returncode == 0, v.stdout + v.stderr
    q = np.loadtxt(out / "path.csv", delimiter=",", skiprows=1)
    assert q[:, 1].min() >= -1e-12 and q[:, 1].max() <= 1.2 + 1e-12      # qp1 column
    print("resting on a limit: cost %.6f, largest step back onto a limit %.2e rad"
          % (rep["optimum"]["cost"], clamped))


def test_pictures_are_drawn_into_a_directory_whose_name_has_quotes_and_spaces(tmp_path):
    # Graphviz and the plot scripts are started without a shell: the path is an argument.
    out = tmp_path / "it's a \"dir\"" / "out"
    r = vsaplan("roadmap", "--task", TASKS["gamma2"], "--out", str(out), "--quiet", timeout=300)
    assert r.returncode == 0, r.stderr
    assert "warning" not in r.stderr, r.stderr
    for pic in ("roadmap.svg", "surface.png"):
        assert os.path.getsize(out / pic) > 1000


def test_usage_errors():
    r = vsaplan("plan")
    assert r.returncode == 2 and "--task" in r.stderr
    r = vsaplan("--help")
    assert r.returncode == 0 and "examples:" in r.stdout
    r = vsaplan("plan", "--task", "planner/tasks/crank_gamma2.json", "--tolerance", "-1")
    assert r.returncode == 2
    r = vsaplan("plan", "--task", "planner/tasks/crank_gamma2.json", "--search-threads", "two")
    assert r.returncode == 2 and "--search-threads" in r.stderr
