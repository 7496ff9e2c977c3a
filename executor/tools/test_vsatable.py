"""Tests of build/bin/vsatable on synthetic paths (executor/tools/synth_path.py):
build, validate, info, dump, diff, plot, deploy, and refusals with exit codes.
Spec: SYSTEM.md "Lookup table" (a tool that validates, prints and plots a table,
and compares two tables); the format is read independently of the C reader
(TABLE_FORMAT.md, format version 2)."""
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


def read_table(data):
    """An independent reader of format version 2 (TABLE_FORMAT.md): header,
    channels, and every knot decoded with the documented integer rule."""
    assert data[:8] == b"VSATABLE"
    version, hsize, nch, interp, n, size = struct.unpack_from("<HHHHII", data, 8)
    task_hash, cost, tol, maxerr = struct.unpack_from("<Qdff", data, 24)
    chans = []
    for c in range(6):
        kind, unit, joint, shift, winding, res, lo, hi, mslope, err = struct.unpack_from("<BBBBhHiiIf", data, 48 + 24 * c)
        chans.append(dict(kind=kind, unit=unit, joint=joint, shift=shift, winding=winding, reserved=res,
                          lo=lo, hi=hi, max_slope=mslope, max_error=err))
    phases = list(struct.unpack_from("<%dH" % n, data, 192))
    ncp = (n + 31) // 32
    cps = [struct.unpack_from("<6i", data, 192 + 2 * n + 24 * k) for k in range(ncp)]
    rec0 = 192 + 2 * n + 24 * ncp
    recs = [struct.unpack_from("<12h", data, rec0 + 24 * i) for i in range(n)]
    slopes = [[chans[c]["winding"] * 2**20 + recs[i][c] * 2**chans[c]["shift"] for c in range(6)] for i in range(n)]
    pos = [list(cps[0])]
    for i in range(n):
        h = (phases[i + 1] if i + 1 < n else 65536) - phases[i]
        nxt = []
        for c in range(6):
            pred = (h * (slopes[i][c] + slopes[(i + 1) % n][c]) + 2**16) // 2**17  # floor: halves up
            nxt.append(pos[i][c] + pred + recs[i][6 + c])
        pos.append(nxt)
    return dict(version=version, hsize=hsize, nch=nch, interp=interp, n=n, size=size, task_hash=task_hash,
                cost=cost, tol=tol, maxerr=maxerr, chans=chans, phases=phases, cps=cps, pos=pos, slopes=slopes,
                crc=struct.unpack_from("<I", data, size - 4)[0])


def test_build_reports_and_header_is_independent_readable(tables):
    for which, (t, _, task, out) in tables.items():
        data = t.read_bytes()
        r = read_table(data)
        assert (r["version"], r["hsize"], r["nch"], r["interp"]) == (2, 192, 6, 1)
        n = r["n"]
        assert r["size"] == len(data) == 192 + 2 * n + 24 * ((n + 31) // 32) + 24 * n + 4
        assert r["crc"] == zlib.crc32(data[:-4])
        assert r["task_hash"] == fnv1a64(task.read_bytes())
        assert r["cost"] == 3.5 and abs(r["tol"] - 1e-4) < 1e-11 and 0 < r["maxerr"] <= r["tol"]
        winding = [ch["winding"] for ch in r["chans"]]
        assert winding == ([0] * 6 if which == "A" else [1, 0, -1, 0, 0, 0])
        assert [ch["unit"] for ch in r["chans"]] == [2] * 6 and [ch["joint"] for ch in r["chans"]] == [1, 2, 3] * 2
        # the decoded chain meets every checkpoint and closes the cycle onto P_0 + k turns
        for k, cp in enumerate(r["cps"]):
            assert list(cp) == r["pos"][32 * k]
        assert r["pos"][n] == [r["pos"][0][c] + winding[c] * 2**20 for c in range(6)]
        for c, ch in enumerate(r["chans"]):
            assert all(ch["lo"] <= r["pos"][i][c] <= ch["hi"] for i in range(n + 1))
            assert all(abs(r["slopes"][i][c]) <= ch["max_slope"] + 2**ch["shift"] for i in range(n))
        assert f"{len(data)} bytes" in out


def test_knots_dump_is_the_decoded_chain(tables):
    t = tables["B"][0]
    r = read_table(t.read_bytes())
    rows = list(csv.DictReader(run("dump", "--knots", str(t), check=0).stdout.splitlines()))
    assert len(rows) == r["n"]
    rad = 2 * math.pi / 2**20
    for i, row in enumerate(rows):
        assert abs(float(row["u"]) - r["phases"][i] / 65536) < 1e-9
        for c in range(6):
            assert abs(float(row[f"phi{c + 1}"]) - r["pos"][i][c] * rad) < 1e-9
            assert abs(float(row[f"dphi{c + 1}"]) - r["slopes"][i][c] * rad) < 1e-8


def test_version_one_table_is_refused_with_the_way_out(tmp_path):
    """A format version 1 table (written before version 2) is never misread."""
    v1 = os.path.join(HERE, "..", "test", "data", "table_v1.bin")
    p = run("validate", v1, check=1)
    assert "ERR_OLD_VERSION" in p.stderr and "re-plan" in p.stderr
    run("info", v1, check=1)
    run("dump", "--csv", v1, check=1)
    d = tmp_path / "deploy"
    d.mkdir()
    run("deploy", v1, str(d), check=1)
    assert os.listdir(d) == []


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
    bad[len(bad) // 2] ^= 0x10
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
