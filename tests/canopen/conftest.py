"""Fixtures of the CANopen checks (tests/canopen): python-canopen (an
independent CANopen stack, PyPI `canopen`) against our drive simulator and
executor. The bus comes from VSA_CAN_BUS (busfactory.py): loop:NAME on the
host (`make test-canopen`), vcan0 in the HIL VM."""
import os
import pathlib
import subprocess
import sys
import time

import pytest

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT / "tests" / "hil"))     # hilcheck: the summary line's parser
BIN = pathlib.Path(os.environ.get("VSA_BIN", ROOT / "build" / "bin"))
EDS = ROOT / "executor" / "protocol" / "vsa_drive.eds"
VSAFW = BIN / "vsafw"

from busfactory import bus_spec, make_bus  # noqa: E402

_count = [0]


def new_spec():
    """A fresh bus per test on the host; the one interface in the VM."""
    _count[0] += 1
    return bus_spec("loop:co%d_%d" % (os.getpid(), _count[0]))


@pytest.fixture
def spec():
    return new_spec()


class Proc:
    def __init__(self, args):
        self.p = subprocess.Popen([str(a) for a in args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.out = self.err = ""

    def stop(self):
        if self.p.poll() is None:
            self.p.terminate()
        try:
            self.out, self.err = self.p.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.out, self.err = self.p.communicate()
        return self.out

    def summary(self, prog):
        """The last summary line of prog in what it printed, as a dict; asserts there is one."""
        import hilcheck
        s = hilcheck.parse_summary(self.out, prog)
        assert s, "no summary from %s: %r" % (prog, (self.out + self.err)[-2000:])
        return s


@pytest.fixture
def vsafw():
    """start(spec, *args) -> Proc running vsafw on that bus; stopped at the end."""
    procs = []

    def start(spec_, *args):
        p = Proc([VSAFW, "--can", spec_, "--no-rt", *args])
        procs.append(p)
        time.sleep(0.2)
        assert p.p.poll() is None, p.stop() + p.err
        return p

    yield start
    for p in procs:
        p.stop()


@pytest.fixture
def network(spec):
    """A python-canopen network connected to a python-can bus on `spec`."""
    import canopen
    bus = make_bus(spec)
    net = canopen.Network(bus)
    net.connect()
    yield net
    net.disconnect()
