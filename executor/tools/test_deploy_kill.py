"""Kill `vsatable deploy NEW DIR` at every step and at random moments, with DIR
already holding an OLD valid table.bin, and check after each kill:
  - DIR/table.bin is byte for byte OLD or NEW, never anything else, and
    `vsatable validate` passes on it;
  - any leftover file is a temporary file (.table.bin.tmp.XXXXXX, never the
    target's name) holding a prefix of NEW: either all of NEW (it validates and
    is byte-identical to NEW) or a shorter prefix (it does not validate);
  - the next deploy succeeds and removes the leftovers.
Also: a corrupt table (one flipped bit) is refused and leaves OLD in place; a
missing, a read-only and a non-directory DIR give a clear error.

Kill points: (1) under strace, SIGKILL injected on entry to each system call the
deploy makes, one run per call (the call itself is not executed), so every step
of the install is a kill point; (2) random moments: a plain deploy of the
largest table `vsatable build` makes here (about 104 KiB, close to the
4096-knot maximum of 107 KiB) killed after a random number of microseconds, and a deploy
slowed down by strace (a delay on entry to each openat, write, fsync and
rename) killed at a random moment of its run. Each kill is classified by what it
left on disk: before the temporary file exists / during the write (temporary
file shorter than NEW) / written (and fsync'd, or about to be), before the
rename / after the rename. The test prints the counts and asserts each phase
was hit at least once.

What this does not prove: SIGKILL ends the process but not the kernel, so the
page cache survives and everything the process wrote reaches the disk in the
end. A power loss can instead lose any write not yet fsync'd, in any order. The
deploy covers that by ordering (executor/host/file_util.h): the temporary
file's data is fsync'd before the rename can make the name point at it, so after
a power loss the name points at the old inode or at a new inode whose data is
already on disk; the directory fsync after the rename makes the new name
itself durable before the deploy reports success. This test checks the logic
of that sequence at every step, not the disk's honouring of fsync.
"""
import fcntl
import math
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
VSATABLE = os.environ.get("VSATABLE", os.path.join(HERE, "..", "..", "build", "bin", "vsatable"))
sys.path.insert(0, HERE)
import synth_path  # noqa: E402

STRACE = shutil.which("strace")
NAME = "table.bin"
TEMP_RE = re.compile(r"^\.table\.bin\.tmp\.[0-9a-z]{6}$")
PHASES = ("before temp file", "during write", "written, before rename", "after rename")
# The system calls a deploy makes to install (and those of the loader and of
# reading TABLE before it, which are kill points "before temp file" too).
TRACED = "openat,read,flock,getdents64,unlinkat,write,fsync,close,rename,renameat,renameat2,exit_group"
# Slowed runs: a delay on entry to each write (5 ms) and fsync or rename (3 ms),
# so that each phase of the install lasts milliseconds (about 6 ms before the
# temporary file, 5 during the write, 7 written, 7 after the rename).
SLOWED = ("-e", "trace=write,fsync,rename,renameat,renameat2",
          "-e", "inject=write:delay_enter=5000",
          "-e", "inject=fsync,rename,renameat,renameat2:delay_enter=3000")
RANDOM_KILLS = 200
# The largest table format version 2 allows (4096 knots: TABLE_FORMAT.md "Size").
VSA_TABLE_MAX_FILE_SIZE = 196 + 26 * 4096 + 24 * 128


def vsatable(*args, **kw):
    return subprocess.run([VSATABLE, *args], capture_output=True, text=True, **kw)


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    """OLD: the small synthetic table A; NEW: a table near the largest size
    (path A with a ripple of 450 periods per cycle at 2.5e-5 rad: about 3980 knots)."""
    d = tmp_path_factory.mktemp("deploykill")
    old_csv, new_csv = d / "old.csv", d / "new.csv"
    synth_path.main(["synth", "A", str(old_csv)])
    smooth = synth_path.path

    def rippled(which, u):
        return [x + 0.02 * math.sin(2 * math.pi * (450 + c) * u)
                for c, x in enumerate(smooth(which, u))]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(synth_path, "path", rippled)
        synth_path.main(["synth", "A", str(new_csv), "6001"])
    old, new = d / "old.bin", d / "new.bin"
    assert vsatable("build", "--csv", str(old_csv), "--out", str(old)).returncode == 0
    p = vsatable("build", "--csv", str(new_csv), "--out", str(new), "--tolerance", "2.5e-5")
    assert p.returncode == 0, p.stderr
    assert os.path.getsize(new) > 0.9 * VSA_TABLE_MAX_FILE_SIZE
    return old, new


class Checker:
    """A deploy directory holding OLD; after each kill, check and classify what
    is on disk, then deploy again (which must succeed and clean up) and put OLD
    back."""

    def __init__(self, root, old, new):
        self.dir = root / "srv"
        self.dir.mkdir()
        self.old_path, self.new_path = str(old), str(new)
        self.old, self.new = old.read_bytes(), new.read_bytes()
        self.reset()

    def deploy_argv(self):
        return [VSATABLE, "deploy", self.new_path, str(self.dir)]

    def reset(self):
        p = vsatable("deploy", self.old_path, str(self.dir))
        assert p.returncode == 0, p.stderr
        assert os.listdir(self.dir) == [NAME] and (self.dir / NAME).read_bytes() == self.old

    def wait_for_the_killed(self, where):
        """A deploy holds the directory's flock from before creating its temporary
        file until after the rename; one killed in the middle of a system call
        finishes that call first. Once the lock is free the killed deploy can
        change nothing more (needed where strace's tracee, a grandchild, is killed)."""
        fd = os.open(self.dir, os.O_RDONLY | os.O_DIRECTORY)
        try:
            deadline = time.monotonic() + 10
            while True:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    return
                except BlockingIOError:
                    assert time.monotonic() < deadline, f"{where}: the directory stays locked"
                    time.sleep(0.001)
        finally:
            os.close(fd)

    def check(self, where):
        self.wait_for_the_killed(where)
        target = (self.dir / NAME).read_bytes()
        assert target in (self.old, self.new), f"{where}: {NAME} is neither OLD nor NEW ({len(target)} bytes)"
        p = vsatable("validate", str(self.dir / NAME))
        assert p.returncode == 0, (where, p.stderr)
        temps = sorted(set(os.listdir(self.dir)) - {NAME})
        assert len(temps) <= 1, (where, temps)
        partial = False
        for t in temps:
            assert TEMP_RE.match(t), f"{where}: unexpected file {t}"
            data = (self.dir / t).read_bytes()
            assert self.new.startswith(data), f"{where}: {t} is not a prefix of NEW"
            if data != self.new:
                partial = len(data) > 0
                p = vsatable("validate", str(self.dir / t))
                assert p.returncode == 1, f"{where}: the incomplete temporary file {t} validates"
        if target == self.new:
            assert not temps, (where, temps)
            phase = "after rename"
        elif not temps:
            phase = "before temp file"
        elif (self.dir / temps[0]).read_bytes() == self.new:
            phase = "written, before rename"
        else:
            phase = "during write"
        # the next deploy succeeds and leaves only the target
        p = subprocess.run(self.deploy_argv(), capture_output=True, text=True)
        assert p.returncode == 0, (where, p.stderr)
        assert os.listdir(self.dir) == [NAME], (where, os.listdir(self.dir))
        assert (self.dir / NAME).read_bytes() == self.new
        self.reset()
        return phase, partial


def strace_argv(*opts):
    return [STRACE, "-qq", "-o", "/dev/null", *opts, "--"]


def kill_points(chk, tmp_path):
    """(name, n, trace line) for each system call of a deploy, in order: its n-th call of that name."""
    trace = tmp_path / "deploy.trace"
    p = subprocess.run([STRACE, "-qq", "-o", str(trace), "-e", "trace=" + TRACED, *chk.deploy_argv()],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    chk.reset()
    seen, points = Counter(), []
    for line in trace.read_text().splitlines():
        m = re.match(r"(\w+)\(", line)
        if m:
            seen[m.group(1)] += 1
            points.append((m.group(1), seen[m.group(1)], line))
    return points


def test_kill_at_every_system_call(tables, tmp_path):
    assert STRACE, "strace not installed: make deps (tests/tools/deps.sh installs it)"
    chk = Checker(tmp_path, *tables)
    points = kill_points(chk, tmp_path)
    phases = []
    print()
    for name, n, line in points:
        inject = f"inject={name}:signal=KILL:error=EINTR:when={n}"
        p = subprocess.run(strace_argv("-e", "trace=" + name, "-e", inject) + chk.deploy_argv(),
                           capture_output=True, text=True)
        assert p.returncode == -signal.SIGKILL, (line, p.returncode, p.stderr)
        phase, _ = chk.check(f"killed on entry to {line[:70]}")
        phases.append(phase)
        if phase != (phases[-2] if len(phases) > 1 else None):
            print(f"  kill on entry to {line[:90]}\n    -> {phase}")
    counts = Counter(phases)
    print(f"\ndeploy killed on entry to each of its {len(points)} system calls: "
          + ", ".join(f"{ph}: {counts[ph]}" for ph in PHASES))
    # the steps come in order, and each one is a kill point
    assert [PHASES.index(ph) for ph in phases] == sorted(PHASES.index(ph) for ph in phases)
    assert all(counts[ph] >= 1 for ph in PHASES), counts


def run_killed(argv, delay_s, new_session):
    """Start argv, SIGKILL it (its process group with new_session) after delay_s
    (busy wait, for microsecond steps). True if the kill ended it."""
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=new_session)
    end = time.perf_counter() + delay_s
    while time.perf_counter() < end:
        pass
    try:
        if new_session:
            os.killpg(proc.pid, signal.SIGKILL)
        else:
            proc.kill()
    except ProcessLookupError:
        pass
    err = proc.communicate()[1]
    assert proc.returncode in (0, -signal.SIGKILL), (proc.returncode, err)
    return proc.returncode != 0


def run_time(argv, reps=3):
    """The shortest of reps runs, in seconds."""
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        subprocess.run(argv, capture_output=True, check=True)
        times.append(time.perf_counter() - t0)
    return min(times)


def test_kill_at_random_moments(tables, tmp_path):
    chk = Checker(tmp_path, *tables)
    rng = random.Random(int(os.environ.get("DEPLOY_KILL_SEED", time.time_ns() % 1000000)))
    assert STRACE, "strace not installed: make deps (tests/tools/deps.sh installs it)"
    kinds = {"plain": (chk.deploy_argv(), False), "slowed": (strace_argv(*SLOWED) + chk.deploy_argv(), True)}
    span = {}
    for kind, (argv, _) in kinds.items():
        span[kind] = 1.1 * run_time(argv)
        chk.reset()
    counts = {kind: Counter() for kind in kinds}
    finished, partial = Counter(), 0
    t0 = time.perf_counter()
    for i in range(RANDOM_KILLS):
        kind = list(kinds)[i % len(kinds)]
        argv, session = kinds[kind]
        delay_s = rng.uniform(0, span[kind])
        if run_killed(argv, delay_s, session):
            phase, was_partial = chk.check(f"{kind} deploy killed after {delay_s * 1e6:.0f} us")
            counts[kind][phase] += 1
            partial += was_partial
        else:
            chk.check(f"{kind} deploy that finished before the kill")
            finished[kind] += 1
    elapsed = time.perf_counter() - t0
    print()
    for kind in kinds:
        print(f"{sum(counts[kind].values())} {kind} deploys killed at random within {span[kind] * 1e3:.1f} ms "
              f"({finished[kind]} finished first): "
              + ", ".join(f"{ph}: {counts[kind][ph]}" for ph in PHASES))
    print(f"temporary files left with a partial write (some bytes, not all): {partial}; "
          f"{RANDOM_KILLS} runs in {elapsed:.1f} s")
    total = sum(counts.values(), Counter())
    assert total["before temp file"] >= 1 and total["after rename"] + sum(finished.values()) >= 1
    if STRACE:  # the slowed runs spend milliseconds in each step: every phase is hit
        assert all(counts["slowed"][ph] >= 1 for ph in PHASES), counts["slowed"]


def test_corrupt_table_is_refused_and_old_stays(tables, tmp_path):
    chk = Checker(tmp_path, *tables)
    rng = random.Random(7)
    for offset in (0, 20, 500, len(chk.new) // 2, len(chk.new) - 1):
        bad = bytearray(chk.new)
        bad[offset] ^= 1 << rng.randrange(8)
        p_bad = tmp_path / f"bad{offset}.bin"
        p_bad.write_bytes(bad)
        p = vsatable("deploy", str(p_bad), str(chk.dir))
        assert p.returncode == 1, (offset, p.stderr)
        assert "invalid table" in p.stderr and f"refusing to install {p_bad}" in p.stderr
        assert "left as it was" in p.stderr
        assert os.listdir(chk.dir) == [NAME] and (chk.dir / NAME).read_bytes() == chk.old


def test_missing_and_unusable_directories(tables, tmp_path):
    old, new = map(str, tables)
    p = vsatable("deploy", new, str(tmp_path / "missing"))
    assert p.returncode == 3 and "No such file or directory" in p.stderr, p.stderr
    assert not (tmp_path / "missing").exists()
    p = vsatable("deploy", new, old)
    assert p.returncode == 3 and "not a directory" in p.stderr, p.stderr


def test_read_only_directory(tables):
    """A directory the deploying user cannot write (as root: deploy as nobody)."""
    old, new = tables
    with tempfile.TemporaryDirectory() as top:
        os.chmod(top, 0o755)
        ro = os.path.join(top, "ro")
        os.mkdir(ro)
        shutil.copy(old, os.path.join(ro, NAME))
        shutil.copy(new, os.path.join(top, "new.bin"))
        os.chmod(os.path.join(top, "new.bin"), 0o644)
        os.chmod(ro, 0o555)
        kw = {}
        if os.geteuid() == 0:
            kw["preexec_fn"] = lambda: (os.setgroups([]), os.setgid(65534), os.setuid(65534))
        try:
            p = vsatable("deploy", os.path.join(top, "new.bin"), ro, **kw)
        except (subprocess.SubprocessError, PermissionError) as e:
            pytest.skip(f"cannot drop to an unprivileged user: {e}")
        finally:
            os.chmod(ro, 0o755)
        assert p.returncode == 3, p.stderr
        assert f"cannot install {ro}/{NAME}: Permission denied" in p.stderr and "left as it was" in p.stderr
        assert os.listdir(ro) == [NAME] and open(os.path.join(ro, NAME), "rb").read() == old.read_bytes()
