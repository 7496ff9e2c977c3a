"""lcmtypes: the Java jar that `make spy` puts on lcm-spy's class path holds every
type with the same fingerprint as the C/Python code the executor and the tests
use, so lcm-spy decodes every channel. Spec: SYSTEM.md "Monitoring"."""
import pathlib
import re
import shutil
import subprocess
import sys

import pytest

from conftest import BUILD, ROOT

JAR = BUILD / "lcmgen" / "vsa_types.jar"
TYPES = sorted(p.stem for p in (ROOT / "lcmtypes").glob("*.lcm"))


def test_jar_fingerprints_match_python_and_c():
    if shutil.which("javap") is None:
        pytest.skip("no javap")
    sys.path.insert(0, str(BUILD / "lcmgen" / "python"))
    import importlib
    assert len(TYPES) == 5
    for t in TYPES:
        out = subprocess.run(["javap", "-constants", "-cp", str(JAR), "vsa." + t], capture_output=True,
                             text=True, check=True).stdout
        base = int(re.search(r"LCM_FINGERPRINT_BASE = (-?\d+)l;", out).group(1)) & (2 ** 64 - 1)
        rotated = ((base << 1) + ((base >> 63) & 1)) & (2 ** 64 - 1)
        py = getattr(importlib.import_module("vsa." + t), t)
        assert py._get_hash_recursive([]) == rotated, t
        # and the C header carries the same base hash
        c = (BUILD / "lcmgen" / "c" / ("vsa_%s.c" % t)).read_text()
        m = re.search(r"0x([0-9a-fA-F]{16})LL", c)
        assert m and int(m.group(1), 16) == base, t


def test_make_spy_command_line():
    out = subprocess.run(["make", "-n", "spy"], cwd=ROOT, capture_output=True, text=True).stdout
    assert "lcm.spy.Spy" in out and "vsa_types.jar" in out and "-Djava.net.preferIPv4Stack=true" in out
