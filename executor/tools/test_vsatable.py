"""Tests of build/bin/vsatable on synthetic paths (executor/tools/synth_path.py):
build, validate, info, dump, diff, plot, deploy, and refusals with exit codes.
Spec: SYSTEM.md "Lookup table" (a tool that validates, prints and plots a table,
and compares two tables); issue 5."""
import csv
import math
import os
import struct
import subprocess
import sys
import zlib

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
VSATABLE = os.environ.get("VSATABLE", os.path.join(HERE, "..", "..", "build", "bin", "vsatable"))
sys.path.insert(0, HERE)
import synth_path  # noqa: E402


def run(*args, check=None):
    p = subprocess.run([VSATABLE, *args], capture_output=True, text=True)
    if check is not None:
        assert p.returncode == check, (args, p.returncode, p.stdout, p.stderr)
    return p


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    d = tmp_path_factory.mktemp("vsatable")
    out = {}
    for which in "AB":
        csvp = d / f"path{which}.csv"
        synth_path.main(["synth", which, str(csvp)])
        task = d / f"task{which}.json"
        task.write_text('{"task": "%s"}\n' % which)
        t = d / f"table{which}.bin"
        p = run("build", "--csv", str(csvp), "--out", str(t), "--task-file", str(task), "--cost", "3.5", check=0)
        assert "max error" in p.stdout
        out[which] = (t, csvp, task, p.stdout)
    return out


def fnv1a64(data):
    h = 0xcbf29ce484222325
    for b in data:
        h = ((h ^ b) * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return h


def test_build_reports_and_header_is_independent_readable(tables):
    for which, (t, _, task, out) in tables.items():
        data = t.read_bytes()
        # an independent reader of the documented layout (TABLE_FORMAT.md)
        assert data[:8] == b"VSATABLE"
        version, hsize, nch, interp, n, size = struct.unpack_from("<HHHHII", data, 8)
        assert (version, hsize, nch, interp) == (1, 448, 6, 1)
        assert size == len(data) == 448 + 52 * n + 4
        assert struct.unpack_from("<I", data, size - 4)[0] == zlib.crc32(data[:-4])
        task_hash, cost, tol, maxerr = struct.unpack_from("<Qddd", data, 32)
        assert task_hash == fnv1a64(task.read_bytes())
        assert cost == 3.5 and tol == 1e-4 and 0 < maxerr <= 1e-4
        winding = [struct.unpack_from("<i", data, 64 + 64 * c + 12)[0] for c in range(6)]
        assert winding == ([0] * 6 if which == "A" else [1, 0, -1, 0, 0, 0])
        assert f"{len(data)} bytes" in out


def test_validate_info(tables):
    t = str(tables["B"][0])
    p = run("validate", t, check=0)
    assert "valid" in p.stdout
    p = run("info", t, "--vmax", "3", check=0)
    for word in ("knots", "tolerance", "task hash", "phi6", "VSA actuator", "shortest period"):
        assert word in p.stdout


def test_dump_csv_matches_the_path(tables):
    t, csvp, _, _ = tables["A"]
    p = run("dump", "--csv", "--samples", "250", str(t), check=0)
    rows = list(csv.DictReader(p.stdout.splitlines()))
    assert len(rows) == 250
    assert list(rows[0].keys()) == ["u"] + [f"phi{i}" for i in range(1, 7)] + [f"dphi{i}" for i in range(1, 7)]
    worst = 0.0
    for r in rows:
        u = float(r["u"])
        ref = synth_path.path("A", u)
        for c in range(6):
            worst = max(worst, abs(float(r[f"phi{c + 1}"]) - ref[c]))
    assert worst <= 1e-4
    # speeds: finite difference of the analytic path
    r = rows[17]
    u, h = float(r["u"]), 1e-6
    d = (synth_path.path("A", u + h)[1] - synth_path.path("A", u - h)[1]) / (2 * h)
    assert abs(float(r["dphi2"]) - d) < 5e-3
    p = run("dump", "--knots", str(t), check=0)
    assert p.stdout.splitlines()[1].startswith("0,0.0000000000,")


def test_diff(tables):
    a, b = str(tables["A"][0]), str(tables["B"][0])
    p = run("diff", a, a, "--tolerance", "0", check=0)
    assert "max over channels: 0 rad" in p.stdout
    p = run("diff", a, b, "--tolerance", "1e-4", check=1)
    assert "WINDING DIFFERS" in p.stdout


def test_diff_of_two_tolerances_is_within_their_sum(tables, tmp_path):
    csvp = tables["A"][1]
    t2 = tmp_path / "loose.bin"
    run("build", "--csv", str(csvp), "--out", str(t2), "--tolerance", "1e-3", check=0)
    run("diff", str(tables["A"][0]), str(t2), "--tolerance", "1.1e-3", check=0)
    assert os.path.getsize(t2) < os.path.getsize(tables["A"][0])


def test_plot_writes_a_png(tables, tmp_path):
    out = tmp_path / "t.png"
    run("plot", str(tables["B"][0]), "--out", str(out), check=0)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10000


def test_refusals(tables, tmp_path):
    good = tables["A"][0].read_bytes()
    bad = bytearray(good)
    bad[1000] ^= 0x10
    p_bad = tmp_path / "bad.bin"
    p_bad.write_bytes(bad)
    p = run("validate", str(p_bad), check=1)
    assert "ERR_CRC" in p.stderr
    p_trunc = tmp_path / "trunc.bin"
    p_trunc.write_bytes(good[:300])
    assert "ERR_TRUNCATED" in run("validate", str(p_trunc), check=1).stderr
    run("validate", str(tmp_path / "missing.bin"), check=3)
    run("info", check=2)
    run("frobnicate", check=2)
    run("dump", str(tables["A"][0]), check=2)
    run("--help", check=0)
    # a CSV that is not periodic, and one with a wrong header
    rows = tables["A"][1].read_text().splitlines()
    last = rows[-1].split(",")
    last[8] = str(float(last[8]) + 0.01)
    np_csv = tmp_path / "np.csv"
    np_csv.write_text("\n".join(rows[:-1] + [",".join(last)]) + "\n")
    p = run("build", "--csv", str(np_csv), "--out", str(tmp_path / "x.bin"), check=1)
    assert "phi2" in p.stderr and "not periodic" in p.stderr
    hdr = tmp_path / "hdr.csv"
    hdr.write_text("t,phi1\n0,1\n")
    assert "header" in run("build", "--csv", str(hdr), "--out", str(tmp_path / "y.bin"), check=1).stderr
    assert not (tmp_path / "x.bin").exists() and not (tmp_path / "y.bin").exists()
    run("build", "--csv", str(tables["A"][1]), "--out", str(tmp_path / "z.bin"), "--limit", "phi4=0,0.5", check=1)


def test_deploy_atomic_and_refuses_invalid(tables, tmp_path):
    d = tmp_path / "deploy"
    d.mkdir()
    run("deploy", str(tables["A"][0]), str(d), check=0)
    assert (d / "table.bin").read_bytes() == tables["A"][0].read_bytes()
    run("deploy", str(tables["B"][0]), str(d), check=0)
    assert (d / "table.bin").read_bytes() == tables["B"][0].read_bytes()
    bad = tmp_path / "bad.bin"
    bad.write_bytes(tables["A"][0].read_bytes()[:-1])
    run("deploy", str(bad), str(d), check=1)
    assert (d / "table.bin").read_bytes() == tables["B"][0].read_bytes()  # untouched
    assert sorted(os.listdir(d)) == ["table.bin"]  # no temporary left behind
    run("deploy", str(tables["A"][0]), str(tmp_path / "nodir"), check=3)
