"""Shared fixtures for the runtime tests (tests/runtime): paths of the binaries
built by `make` and helpers. Run through `make test-runtime`."""
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
BUILD = ROOT / "build"
BIN = BUILD / "bin"
DBC = ROOT / "executor" / "protocol" / "vsa.dbc"
PROTO_TOOL = BUILD / "obj" / "runtime_tests" / "proto_tool"


@pytest.fixture(scope="session")
def dbc():
    import cantools
    return cantools.database.load_file(str(DBC))


def run_proto_tool(lines):
    """Feed commands to proto_tool, return its answer lines (one per command)."""
    out = subprocess.run([str(PROTO_TOOL)], input="\n".join(lines) + "\n",
                         capture_output=True, text=True, check=True, timeout=60).stdout
    res = out.splitlines()
    assert len(res) == len(lines)
    return res


def parse_frame(line):
    ident, dlc, hexdata, rc = line.split()
    data = b"" if hexdata == "-" else bytes.fromhex(hexdata)
    assert len(data) == int(dlc)
    return int(ident, 16), data, int(rc)
