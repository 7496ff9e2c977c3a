#!/usr/bin/env python3
"""The vcan hardware-in-the-loop harness: runs one test script on vcan0, directly
or in a QEMU virtual machine (tests/hil/README.md).

The same POSIX shell script runs both ways. It finds:
  HIL_IFACE  the CAN interface (vcan0), up
  HIL_OUT    a directory whose files come back to the host (artifacts)
  HIL_IN     a read-only directory with the input files the caller listed
  HIL_MODE   "direct" or "vm"
  PATH       the binaries under test, can-utils, hilpy and hilmark first
  HIL_PY     the host's build/venv python, when hilpy can run it (always
             directly; in the VM with --python)
LCM works inside (loopback with a multicast route, no other network).

hilmark LOG sends the end marker frame and waits (bounded) until the script's
candump has logged it (vm/hilmark).
hilpy ARGS... runs HIL_PY with ARGS on the same vcan0 (vm/hilpy). With --python,
HIL_OUT and HIL_IN are host absolute paths, the same for the script, for hilpy
and on the host, as they are directly.

direct: the host kernel has SocketCAN (socket(PF_CAN, SOCK_RAW, CAN_RAW) works)
  and vcan: the script runs in a private network namespace (unshare -n, or -rn
  when not root) with its own vcan0 and loopback, so nothing reaches a real
  network and a user's vcan0 is left alone.
vm: otherwise (this project's build machines). Debian's stock kernel
  (build/vm/kernel, fetched by tests/tools/deps.sh) boots under
  qemu-system-x86_64 -accel tcg with an initramfs built here: busybox-static as
  /init, the CAN, vcan and 9p modules, the binaries with their shared
  libraries (ldd closure), the inputs and the script. HIL_OUT is the host
  directory shared over 9p (virtio); the script's output and the result come
  back over the serial console between HIL-BEGIN and HIL-END markers. qemu runs
  under a hard timeout.
  --python also shares the host's root file system read-only over 9p (mounted
  on /host with the VM's own proc, sys, dev and tmp over it); hilpy runs the
  host's python chrooted there, with the host's paths.

Writes OUT/hil-summary.json: mode, rc, timed_out, boot_s (host wall time from
starting qemu to the VM reporting vcan0 up), vm_uptime_s, total_s; and
OUT/console.log (the serial console, or the script's output in direct mode).

Command line (python3 tests/hil/hil.py --help):
  hil.py --script S --out DIR [--bin FILE]... [--in FILE]... [--mode auto|vm|direct]
         [--python] [--timeout SECONDS]
Exit status: the script's, 124 on timeout, 125 when the harness itself failed.
"""
import argparse
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HERE = os.path.dirname(os.path.abspath(__file__))
KROOT = os.path.join(REPO, "build", "vm", "kernel", "root")

# Loaded in this order; their dependencies (modinfo -F depends) are pulled in first.
# sch_plug: the TX-queue-full scenario's qdisc (tc, iproute2) holds frames back
# can-bcm: python-can sends periodic frames (canopen's SYNC, heartbeats) through CAN_BCM
MODULES = ["can", "can-raw", "can-bcm", "can-dev", "vcan", "virtio_pci", "9pnet_virtio", "9p", "sch_plug"]
# can-utils tools always put in the VM, with whatever the caller adds.
CAN_UTILS = ["candump", "cansend", "canbusload", "cangen"]
NET_TOOLS = ["tc"]        # iproute2
VENV_PY = os.path.join(REPO, "build", "venv", "bin", "python")
# The harness's own commands on the script's PATH, both ways (vm/hilpy, vm/hilmark).
HELPERS = [os.path.join(HERE, "vm", h) for h in ("hilpy", "hilmark")]
# The VM mounts its own file systems over these in the host's root (vm/init), so
# a host path below them is not the host's inside the VM.
# The VM's own over the host's in --python mode (vm/init); its /tmp too, but
# the host's /tmp/<dir> of HIL_PY, HIL_OUT and HIL_IN is bound back.
VM_OWN_DIRS = ("/proc", "/sys", "/dev")


ANSI = re.compile(r"\x1b(\[[0-9;?]*[A-Za-z]|c)")


class HarnessError(Exception):
    pass


def host_has_socketcan():
    """True when this kernel can open a CAN_RAW socket."""
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except (OSError, AttributeError):
        return False
    s.close()
    return True


def host_can_make_vcan():
    """True when a vcan device can be created in a private network namespace."""
    if not host_has_socketcan():
        return False
    if not os.path.isdir("/sys/module/vcan"):
        subprocess.run(["modprobe", "vcan"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    cmd = _unshare() + ["sh", "-c", "ip link add dev vcan0 type vcan && ip link set vcan0 up"]
    r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return r.returncode == 0


def _unshare():
    return ["unshare", "-n"] if os.geteuid() == 0 else ["unshare", "-rn"]


def choose_mode(mode):
    if mode != "auto":
        return mode
    return "direct" if host_can_make_vcan() else "vm"


# ---------------------------------------------------------------- initramfs

def kernel_paths():
    vmlinuz = sorted(f for f in os.listdir(os.path.join(KROOT, "boot")) if f.startswith("vmlinuz-"))
    if not vmlinuz:
        raise HarnessError("no kernel in %s/boot: run make deps (tests/tools/deps.sh)" % KROOT)
    ver = vmlinuz[-1][len("vmlinuz-"):]
    return os.path.join(KROOT, "boot", vmlinuz[-1]), os.path.join(KROOT, "lib", "modules", ver)


def _module_index(moddir):
    index = {}
    for root, _dirs, files in os.walk(os.path.join(moddir, "kernel")):
        for f in files:
            m = re.match(r"(.+)\.ko(\.xz|\.zst|\.gz)?$", f)
            if m:
                index[m.group(1).replace("_", "-")] = os.path.join(root, f)
    return index


def _modinfo_depends(path):
    r = subprocess.run(["/sbin/modinfo", "-F", "depends", path], capture_output=True, text=True)
    if r.returncode != 0:
        raise HarnessError("modinfo %s: %s" % (path, r.stderr.strip()))
    return [d for d in r.stdout.strip().split(",") if d]


def resolve_modules(moddir, wanted):
    """Module files in load order: each after everything it depends on."""
    index = _module_index(moddir)
    order, seen = [], set()

    def visit(name):
        key = name.replace("_", "-")
        if key in seen:
            return
        seen.add(key)
        if key not in index:
            raise HarnessError("module %s not found under %s" % (name, moddir))
        for dep in _modinfo_depends(index[key]):
            visit(dep)
        order.append((name, index[key]))

    for w in wanted:
        visit(w)
    return order


def _copy_module(src, dst):
    """Copies a module, decompressing .ko.xz/.ko.zst/.ko.gz (busybox insmod wants plain .ko)."""
    if src.endswith(".ko"):
        shutil.copyfile(src, dst)
        return
    tool = {".xz": ["xz", "-dc"], ".zst": ["zstd", "-dc"], ".gz": ["gzip", "-dc"]}[os.path.splitext(src)[1]]
    with open(dst, "wb") as out:
        subprocess.run(tool + [src], stdout=out, check=True)


def ldd_closure(paths):
    """Shared libraries (absolute paths) the given executables need, per ldd."""
    libs = set()
    for p in paths:
        r = subprocess.run(["ldd", p], capture_output=True, text=True)
        if r.returncode != 0:  # "not a dynamic executable": static, nothing to add
            continue
        for line in r.stdout.splitlines():
            m = re.search(r"=>\s*(/\S+)", line) or re.match(r"\s*(/\S+)\s+\(", line)
            if m:
                libs.add(m.group(1))
            elif "not found" in line:
                raise HarnessError("ldd %s: %s" % (p, line.strip()))
    return sorted(libs)


def _add_file(root, src, dst_abs, mode=None):
    dst = os.path.join(root, dst_abs.lstrip("/"))
    os.makedirs(os.path.dirname(dst), exist_ok=True)
    shutil.copyfile(src, dst)
    os.chmod(dst, mode if mode is not None else (os.stat(src).st_mode & 0o777))


def build_initramfs(workdir, script, bins, inputs, hostroot_env=None):
    """Builds workdir/initramfs.cpio (newc, uncompressed) and returns its path.
    hostroot_env: the variables vm/init needs to mount the host's root (--python)."""
    root = os.path.join(workdir, "root")
    shutil.rmtree(root, ignore_errors=True)
    os.makedirs(root)
    busybox = shutil.which("busybox") or "/bin/busybox"
    if subprocess.run(["ldd", busybox], capture_output=True).returncode == 0:
        raise HarnessError("%s is dynamically linked: install busybox-static" % busybox)
    _add_file(root, busybox, "/bin/busybox", 0o755)
    os.symlink("busybox", os.path.join(root, "bin", "sh"))
    _add_file(root, os.path.join(HERE, "vm", "init"), "/init", 0o755)

    _vmlinuz, moddir = kernel_paths()
    os.makedirs(os.path.join(root, "lib", "modules", "hil"))
    names = []
    for name, path in resolve_modules(moddir, MODULES):
        _copy_module(path, os.path.join(root, "lib", "modules", "hil", name + ".ko"))
        names.append(name)
    os.makedirs(os.path.join(root, "hil", "in"))
    with open(os.path.join(root, "hil", "modules.order"), "w") as f:
        f.write("\n".join(names) + "\n")

    exes = []
    for tool in CAN_UTILS + NET_TOOLS:
        p = shutil.which(tool) or shutil.which(tool, path="/usr/sbin:/sbin")
        if p is None:
            raise HarnessError("%s not found: install %s" % (tool, "iproute2" if tool in NET_TOOLS else "can-utils"))
        exes.append(p)
    exes += [os.path.abspath(b) for b in bins]
    for e in exes:
        if not os.path.isfile(e):
            raise HarnessError("binary %s does not exist" % e)
        _add_file(root, e, "/hil/bin/" + os.path.basename(e), 0o755)
    for lib in ldd_closure(exes):
        _add_file(root, os.path.realpath(lib), lib, 0o755)
    for h in HELPERS:
        _add_file(root, h, "/hil/bin/" + os.path.basename(h), 0o755)
    for i in inputs:
        _add_file(root, i, "/hil/in/" + os.path.basename(i), 0o644)
    _add_file(root, script, "/hil/script", 0o755)
    if hostroot_env is not None:
        with open(os.path.join(root, "hil", "hostroot.env"), "w") as f:
            f.writelines("%s=%s\n" % (k, _sh_quote(v)) for k, v in sorted(hostroot_env.items()))

    cpio = os.path.join(workdir, "initramfs.cpio")
    with open(cpio, "wb") as out:
        find = subprocess.Popen(["find", ".", "-mindepth", "1"], cwd=root, stdout=subprocess.PIPE)
        subprocess.run(["cpio", "-o", "-H", "newc", "--quiet"], cwd=root, stdin=find.stdout,
                       stdout=out, check=True)
        find.wait()
    return cpio


def _sh_quote(v):
    return "'" + v.replace("'", "'\\''") + "'"


def _host_python_env(workdir, out):
    """The paths --python gives the script and hilpy (the host's, valid in the VM too)."""
    if not os.path.isfile(VENV_PY):
        raise HarnessError("%s missing: run make deps (tests/tools/deps.sh)" % VENV_PY)
    env = {"HIL_PY": VENV_PY, "HIL_OUT": os.path.abspath(out),
           "HIL_IN": os.path.join(os.path.abspath(workdir), "root", "hil", "in")}
    for k in ("HIL_OUT", "HIL_IN"):
        for d in VM_OWN_DIRS:
            if env[k] == d or env[k].startswith(d + "/"):
                raise HarnessError("--python: %s %s is under %s, which the VM mounts its own over; "
                                   "use a directory elsewhere" % (k, env[k], d))
    return env


# ---------------------------------------------------------------- runs

def run_vm(script, out, bins, inputs, timeout, python=False, cpus=2):
    workdir = os.path.join(REPO, "build", "hil", "vm-" + os.path.basename(os.path.abspath(out)))
    os.makedirs(workdir, exist_ok=True)
    hostroot_env = _host_python_env(workdir, out) if python else None
    t_build = time.monotonic()
    cpio = build_initramfs(workdir, script, bins, inputs, hostroot_env)
    build_s = time.monotonic() - t_build
    vmlinuz, _ = kernel_paths()
    # Python processes (about 30 MB each with canopen) and the 9p page cache want more room.
    mem = "512" if python else "256"
    cmd = ["qemu-system-x86_64", "-accel", "tcg", "-m", mem, "-smp", str(cpus), "-nographic"] + \
        os.environ.get("HIL_QEMU_EXTRA", "").split() + [
           "-no-reboot", "-nic", "none",
           "-kernel", vmlinuz, "-initrd", cpio,
           "-append", "console=ttyS0 quiet panic=-1",
           "-virtfs", "local,path=%s,mount_tag=hilout,security_model=none,id=hilout"
           % os.path.abspath(out)]
    if python:
        # multidevs=remap: the host's root spans several file systems, whose inode
        # numbers would otherwise collide in the one 9p export.
        cmd += ["-virtfs", "local,path=/,mount_tag=hostroot,security_model=none,readonly=on,"
                "multidevs=remap,id=hostroot"]
    summary = {"mode": "vm", "python": python, "rc": None, "timed_out": False,
               "initramfs_build_s": round(build_s, 2),
               "initramfs_bytes": os.path.getsize(cpio), "boot_s": None, "vm_uptime_s": None}
    console = []
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)
    import selectors
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    buf = b""
    deadline = t0 + timeout
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            summary["timed_out"] = True
            proc.kill()
            break
        if not sel.select(min(left, 1.0)):
            if proc.poll() is not None:
                break
            continue
        chunk = os.read(proc.stdout.fileno(), 65536)
        if not chunk:
            break
        buf += chunk
        while b"\n" in buf:
            line, buf = buf.split(b"\n", 1)
            # SeaBIOS and the kernel leave terminal escapes on the serial line.
            text = ANSI.sub("", line.decode("utf-8", "replace")).rstrip("\r")
            text = text[text.find("HIL-"):] if "HIL-" in text else text
            console.append(text)
            if text.startswith("HIL-BOOTED"):
                summary["boot_s"] = round(time.monotonic() - t0, 2)
                m = re.search(r"uptime=([0-9.]+)", text)
                summary["vm_uptime_s"] = float(m.group(1)) if m else None
            m = re.match(r"HIL-END rc=(\d+)", text)
            if m:
                summary["rc"] = int(m.group(1))
    if buf:
        console.append(buf.decode("utf-8", "replace"))
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    summary["total_s"] = round(time.monotonic() - t0, 2)
    summary["qemu_rc"] = proc.returncode
    if summary["rc"] is None:
        summary["rc"] = 124 if summary["timed_out"] else 125
    return summary, console


def run_direct(script, out, bins, inputs, timeout, python=False):
    stage = os.path.join(REPO, "build", "hil", "direct-" + os.path.basename(os.path.abspath(out)))
    shutil.rmtree(stage, ignore_errors=True)
    bindir, indir = os.path.join(stage, "bin"), os.path.join(stage, "in")
    os.makedirs(bindir)
    os.makedirs(indir)
    for b in bins:
        os.symlink(os.path.abspath(b), os.path.join(bindir, os.path.basename(b)))
    for h in HELPERS:
        os.symlink(h, os.path.join(bindir, os.path.basename(h)))
    for i in inputs:
        shutil.copyfile(i, os.path.join(indir, os.path.basename(i)))
    # hilpy is the venv's python here, with or without --python (the host is the host).
    env = dict(os.environ, HIL_OUT=os.path.abspath(out), HIL_IN=indir, HIL_IFACE="vcan0",
               HIL_MODE="direct", HIL_PY=VENV_PY, PATH=bindir + ":" + os.environ.get("PATH", "/usr/bin:/bin"))
    env.pop("HIL_HOSTROOT", None)
    setup = ("ip link set lo up && ip link set lo multicast on && "
             "ip route add 224.0.0.0/4 dev lo && "
             "ip link add dev vcan0 type vcan && ip link set vcan0 up && "
             "echo HIL-BOOTED && echo HIL-BEGIN && cd \"$TMPDIR\" && sh \"$0\" </dev/null 2>&1; "
             "rc=$?; echo \"HIL-END rc=$rc\"; exit $rc")
    tmp = os.path.join(stage, "tmp")
    os.makedirs(tmp)
    env["TMPDIR"] = tmp
    t0 = time.monotonic()
    summary = {"mode": "direct", "python": python, "rc": None, "timed_out": False, "boot_s": 0.0,
               "vm_uptime_s": None}
    try:
        r = subprocess.run(_unshare() + ["sh", "-c", setup, os.path.abspath(script)], env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=timeout)
        console = r.stdout.decode("utf-8", "replace").splitlines()
        summary["rc"] = r.returncode
    except subprocess.TimeoutExpired as e:
        console = (e.stdout or b"").decode("utf-8", "replace").splitlines()
        summary["timed_out"] = True
        summary["rc"] = 124
    summary["total_s"] = round(time.monotonic() - t0, 2)
    return summary, console


def run(script, out, bins=(), inputs=(), mode="auto", timeout=300, python=False):
    """Runs script with the binaries and inputs (and hilpy with python=True); returns the
    summary dict (see module doc)."""
    os.makedirs(out, exist_ok=True)
    for f in os.listdir(out):
        p = os.path.join(out, f)
        shutil.rmtree(p) if os.path.isdir(p) and not os.path.islink(p) else os.remove(p)
    mode = choose_mode(mode)
    runner = run_vm if mode == "vm" else run_direct
    try:
        summary, console = runner(script, out, list(bins), list(inputs), timeout, python)
    except HarnessError as e:
        summary, console = {"mode": mode, "rc": 125, "error": str(e)}, ["HIL-ERROR " + str(e)]
    with open(os.path.join(out, "console.log"), "w") as f:
        f.write("\n".join(console) + "\n")
    summary["script"] = os.path.relpath(os.path.abspath(script), REPO)
    with open(os.path.join(out, "hil-summary.json"), "w") as f:
        json.dump(summary, f, indent=1)
    return summary


def print_summaries(dirs):
    """One line per run directory: what ran, how, how long the boot and the run took;
    then the figures a test measured there (DIR/figures.json, one line a figure)."""
    for d in dirs:
        p = os.path.join(d, "hil-summary.json")
        if not os.path.isfile(p):
            print("hil: %s: no summary (did not run)" % d)
            continue
        s = json.load(open(p))
        print("hil: %-28s mode=%s%s rc=%s boot_s=%s (VM uptime at vcan0 up %s s) total_s=%s%s"
              % (s.get("script"), s.get("mode"), "+python" if s.get("python") else "", s.get("rc"),
                 s.get("boot_s"), s.get("vm_uptime_s"), s.get("total_s"), " TIMEOUT" if s.get("timed_out") else ""))
        f = os.path.join(d, "figures.json")
        if os.path.isfile(f):
            for k, v in json.load(open(f)).items():
                print("hil:   %s: %s" % (k, json.dumps(v)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="example: python3 tests/hil/hil.py --script tests/hil/selftest.sh "
                                        "--bin build/hil/canpingpong --out build/hil/selftest")
    ap.add_argument("--script", help="POSIX sh script to run on vcan0")
    ap.add_argument("--out", help="host directory that receives HIL_OUT (emptied first)")
    ap.add_argument("--bin", action="append", default=[], help="executable to put on PATH (repeatable)")
    ap.add_argument("--in", dest="inputs", action="append", default=[], help="input file for HIL_IN (repeatable)")
    ap.add_argument("--mode", choices=["auto", "vm", "direct"], default="auto")
    ap.add_argument("--python", action="store_true",
                    help="let the script run the host's build/venv python with hilpy (in the VM: the "
                         "host's root shared read-only over 9p, hilpy chroots into it)")
    ap.add_argument("--timeout", type=float, default=300.0, help="hard limit in seconds (default 300)")
    ap.add_argument("--summaries", nargs="+", metavar="DIR", help="only print the summaries of earlier runs")
    a = ap.parse_args(argv)
    if a.summaries:
        print_summaries(a.summaries)
        return 0
    if not a.script or not a.out:
        ap.error("--script and --out are required")
    s = run(a.script, a.out, a.bin, a.inputs, a.mode, a.timeout, a.python)
    with open(os.path.join(a.out, "console.log")) as f:
        sys.stdout.write(f.read())
    print("hil: mode=%s rc=%s boot_s=%s total_s=%s%s" % (s.get("mode"), s.get("rc"), s.get("boot_s"),
          s.get("total_s"), " TIMEOUT" if s.get("timed_out") else ""))
    return s["rc"]


if __name__ == "__main__":
    sys.exit(main())
