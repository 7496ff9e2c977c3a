#!/usr/bin/env python3
"""The checks and figures of the Cortex-M4F image (executor/m4/README.md).

  m4_check.py image ...   flash and RAM from the linker map (by part: the core,
                          libgcc, the image's own runtime), the double-precision
                          routines linked and who calls them, and the core's own
                          numeric modules checked for any reference to one.
  m4_check.py run ...     the image in QEMU with the instruction-counting plugin,
                          the host build of the same scenario, the comparison of
                          their outputs byte for byte, instructions per region.
  m4_check.py profile ... where one region's instructions go: per function, per
                          call of the region (the plugin's per-address counts).

Standard library only; called from executor/m4/build.mk. Exit status 0 when every
check passed, 1 otherwise, 2 on bad usage.
"""
import argparse
import os
import re
import subprocess
import sys

# libgcc's soft-float double routines, under their AEABI and their GCC names
# (__aeabi_dadd, __aeabi_i2d, __adddf3, __floatsidf, __extendsfdf2, ...)
DOUBLE_RE = re.compile(r"^(__aeabi_d\w+|__aeabi_\w*2d|__\w*df\d?|__\w*df\w*)$")
FLASH_OUT = (".text", ".ARM.exidx", ".data")
RAM_OUT = (".data", ".bss")


def fail(msg):
    print("m4: FAILED: " + msg)
    return 1


# ---------------------------------------------------------------- linker map
def parse_map(path):
    """Input sections of the linked image: [(output section, input section, address, size, object)]."""
    out, cur, pending = [], None, None
    started = False
    with open(path) as f:
        for line in f:
            line = line.rstrip("\n")
            if line.startswith("Linker script and memory map"):
                started = True
                continue
            if not started:
                continue
            m = re.match(r"^(\.[\w.]+)\s+0x[0-9a-f]+\s+0x[0-9a-f]+", line)
            if m and not line.startswith(" "):
                cur = m.group(1)
                continue
            if re.match(r"^\.[\w.]+$", line):  # an output section whose address is on the next line
                cur = line.strip()
                continue
            if cur is None:
                continue
            m = re.match(r"^ (\S+)\s*$", line)
            if m and not line.strip().startswith("*"):
                pending = m.group(1)
                continue
            m = re.match(r"^ (\S+)?\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S.*)$", line)
            if m:
                name = m.group(1) or pending
                pending = None
                if name is None or name.startswith("*"):
                    continue
                out.append((cur, name, int(m.group(2), 16), int(m.group(3), 16), m.group(4).strip()))
            elif line.startswith(" *fill*"):
                pending = None
    return out


def part_of(obj, core_dir):
    """'core:<file>', 'libgcc:<member>' or 'image:<file>' for a map's object column."""
    m = re.search(r"libvsacore\.a\((\w+)\.o\)", obj)
    if m:
        return "core", m.group(1)
    if os.path.abspath(obj).startswith(os.path.abspath(core_dir) + os.sep):
        return "core", os.path.splitext(os.path.basename(obj))[0]
    m = re.search(r"libgcc\.a\((\S+)\.o\)", obj)
    if m:
        return "libgcc", m.group(1)
    return "image", os.path.splitext(os.path.basename(obj))[0]


def sizes(sections, core_dir):
    flash, ram = {}, {}
    for out, _name, _addr, size, obj in sections:
        if size == 0:
            continue
        key = part_of(obj, core_dir)
        if out in FLASH_OUT:
            flash[key] = flash.get(key, 0) + size
        if out in RAM_OUT:
            ram[key] = ram.get(key, 0) + size
    return flash, ram


# ---------------------------------------------------------------- symbols
def run_tool(*cmd):
    return subprocess.run(cmd, capture_output=True, text=True, check=True).stdout


def double_symbols_defined(nm, elf):
    names = set()
    for line in run_tool(nm, "--defined-only", elf).splitlines():
        parts = line.split()
        if len(parts) == 3 and DOUBLE_RE.match(parts[2]):
            names.add(parts[2])
    return sorted(names)


def double_callers(objdump, elf, sections, core_dir):
    """{(part, object, function): set(double routines it reaches)} for the functions
    outside libgcc's double routines that call one, directly or through another
    libgcc routine built on them (__aeabi_f2ulz converts through double, say)."""
    func_obj = {}
    for _out, name, _addr, _size, obj in sections:
        if name.startswith(".text."):
            func_obj[name[len(".text."):]] = part_of(obj, core_dir)
    calls, func = {}, None
    for line in run_tool(objdump, "-d", "--no-show-raw-insn", elf).splitlines():
        m = re.match(r"^[0-9a-f]+ <([^>]+)>:$", line)
        if m:
            func = m.group(1)
            calls.setdefault(func, set())
            continue
        m = re.search(r"\b(bl|blx|b\.w|b)\s+[0-9a-f]+ <([^>+]+)>", line)
        if m and func and m.group(2) != func:
            calls[func].add(m.group(2))
    # the functions that reach a double routine: the routines, then a fixpoint
    reaches = {f: {f} for f in calls if DOUBLE_RE.match(f)}
    changed = True
    while changed:
        changed = False
        for f, callees in calls.items():
            got = set().union(*(reaches.get(g, set()) for g in callees)) if callees else set()
            if got - reaches.get(f, set()):
                reaches.setdefault(f, set()).update(got)
                changed = True
    def where(f):
        return func_obj.get(f, ("libgcc", "?") if f.startswith("__") else ("?", "?"))

    out = {}
    for f in reaches:
        if DOUBLE_RE.match(f) or where(f)[0] == "libgcc":
            continue
        # only where our code enters libgcc's double code: a routine, or a libgcc
        # helper that reaches one
        direct = {g for g in calls.get(f, ()) if g in reaches and (DOUBLE_RE.match(g) or where(g)[0] == "libgcc")}
        if direct:
            part, obj = where(f)
            out[(part, obj, f)] = {g if DOUBLE_RE.match(g) else "%s, through double" % g for g in direct}
    return out


def cmd_image(a):
    rc = 0
    sections = parse_map(a.map)
    flash, ram = sizes(sections, a.core_dir)
    tot = lambda d, part: sum(v for (p, _), v in d.items() if p == part)
    core, gcc, img = tot(flash, "core"), tot(flash, "libgcc"), tot(flash, "image")
    print("m4: image %s (arm-none-eabi-gcc -Os %s, -ffunction-sections -Wl,--gc-sections, libgcc)"
          % (a.elf, "-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard"))
    print("m4: flash from the linker map: core %d B + libgcc %d B = %d B (goal <= 8192: %s); "
          "the image's own code, vectors and table %d B; total %d B"
          % (core, gcc, core + gcc, "met" if core + gcc <= 8192 else "MISSED", img, core + gcc + img))
    for part in ("core", "libgcc"):
        items = sorted(((v, k) for k, v in flash.items() if k[0] == part), reverse=True)
        print("m4:   %s: %s" % (part, ", ".join("%s %d" % (k[1], v) for v, k in items) or "none"))
    # what takes the space: the core's largest input sections (one per function
    # and per constant table with -ffunction-sections -fdata-sections)
    funcs = sorted(((size, "%s:%s" % (part_of(obj, a.core_dir)[1], re.sub(r"^\.(text|rodata)\.(unlikely\.)?", "", name)))
                    for out, name, _addr, size, obj in sections
                    if out in FLASH_OUT and size > 0 and part_of(obj, a.core_dir)[0] == "core"), reverse=True)
    print("m4:   core's largest: %s" % ", ".join("%s %d" % (n, sz) for sz, n in funcs[:14]))
    core_ram = tot(ram, "core")
    print("m4: RAM: the core's static data %d B (everything else lives in the caller's structs); "
          "the image's .data+.bss %d B" % (core_ram, tot(ram, "image") + tot(ram, "libgcc")))
    # double precision
    dsyms = double_symbols_defined(a.nm, a.elf)
    calls = double_callers(a.objdump, a.elf, sections, a.core_dir)
    if dsyms:
        print("m4: double precision: %d soft-float double routines linked: %s" % (len(dsyms), " ".join(dsyms)))
        byobj = {}
        for (part, obj, func), routines in sorted(calls.items()):
            byobj.setdefault("%s %s.o" % (part, obj), []).append("%s (%s)" % (func, " ".join(sorted(routines))))
        for obj, funcs in sorted(byobj.items()):
            print("m4:   called from %s: %s" % (obj, "; ".join(funcs)))
        if a.no_double:
            rc = fail("the image links double-precision routines (M4_NO_DOUBLE=1, the default)")
        else:
            print("m4: double precision: reported, not refused (M4_NO_DOUBLE=0)")
    else:
        print("m4: double precision: none in the image (no __aeabi_d*, no conversion to or from double)")
    return rc


# ---------------------------------------------------------------- run


def compared(text):
    return [l for l in text.splitlines() if l[:2] in ("E ", "T ", "F ") or l.startswith("table ")]


def compare(cm, ch):
    """(ok, message): M4 and host outputs line by line, bit for bit. Every value the
    scenario prints is an integer or binary32, computed by the same IEEE-754
    operations in the same order on both (README.md, "The bound"): the bound is 0."""
    if len(cm) != len(ch):
        return False, "%d lines against %d" % (len(cm), len(ch))
    for i, (x, y) in enumerate(zip(cm, ch)):
        if x != y:
            return False, "line %d:\n  m4:   %s\n  host: %s" % (i, x[:200], y[:200])
    return True, ""


def cmd_run(a):
    os.makedirs(a.out, exist_ok=True)
    base = None
    for line in run_tool(a.nm, a.elf).splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == "vsa_m4_marks":
            base = int(parts[0], 16) & ~1
    if base is None:
        return fail("no vsa_m4_marks in %s" % a.elf)
    counts = os.path.join(a.out, "icount.txt")
    if os.path.exists(counts):
        os.remove(counts)
    qemu = [a.qemu, "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
            "-semihosting-config", "enable=on,target=native", "-kernel", a.elf,
            "-plugin", "%s,base=0x%x,out=%s" % (os.path.abspath(a.plugin), base, counts)]
    try:
        m4 = subprocess.run(qemu, capture_output=True, text=True, timeout=900)
    except subprocess.TimeoutExpired:
        return fail("QEMU did not finish within 900 s: %s" % " ".join(qemu))
    host = subprocess.run([a.host], capture_output=True, text=True, timeout=900)
    open(os.path.join(a.out, "m4.txt"), "w").write(m4.stdout + m4.stderr)
    open(os.path.join(a.out, "host.txt"), "w").write(host.stdout + host.stderr)
    print("m4: QEMU mps2-an386 (Cortex-M4F), semihosting, exact instruction counts (plugin %s): exit %d"
          % (os.path.basename(a.plugin), m4.returncode))
    if m4.returncode != 0 or host.returncode != 0:
        tail = (m4.stdout + m4.stderr).strip().splitlines()[-5:]
        return fail("the image exited %d, the host build %d: %s" % (m4.returncode, host.returncode, " | ".join(tail)))
    rc = 0
    # tick by tick: bit-identical is the bound (executor/m4/README.md)
    cm, ch = compared(m4.stdout), compared(host.stdout)
    kinds = {k: sum(1 for l in cm if l.startswith(k)) for k in ("E ", "T ", "F ")}
    ok, why = compare(cm, ch)
    if ok and kinds["T "] > 0:
        print("m4: M4 against host, line by line: %d evaluations (int32 counts, binary32 slopes), %d executor "
              "ticks (mode, positions, speeds) and %d encoded command periods bit-identical"
              % (kinds["E "], kinds["T "], kinds["F "]))
    else:
        rc = fail("M4 and host differ (the bound is bit-identical): %s" % why)
    for line in m4.stdout.splitlines():
        if line.startswith(("sizes:", "stack used", "modes:")):
            print("m4: " + line)
    # instructions
    if not os.path.exists(counts):
        return fail("the plugin wrote no counts (%s)" % counts)
    # the firmware names its regions ("region R NAME"); 0 and 1 calibrate the counter
    names = {}
    for line in m4.stdout.splitlines():
        p = line.split(None, 2)
        if len(p) == 3 and p[0] == "region":
            names[int(p[1])] = p[2]
    stats = {}
    for line in open(counts):
        p = line.split()
        if p[0] == "region":
            stats[int(p[1])] = dict(n=int(p[3]), min=int(p[5]), max=int(p[7]), sum=int(p[9]))
    empty = stats.get(0)
    nop = stats.get(1)
    if not empty or not nop or empty["min"] != empty["max"] or names.get(0) != "empty" or names.get(1) != "nop1000":
        return fail("the counter's calibration regions are missing or not constant: %s" % stats)
    over = empty["min"]
    if nop["min"] - over != 1000 or nop["max"] - over != 1000:
        rc = fail("the counter reads %d instructions for a region of exactly 1000" % (nop["min"] - over))
    else:
        print("m4: instruction counter checked: a region of exactly 1000 instructions reads 1000 "
              "(marker overhead %d subtracted everywhere)" % over)
    for r in sorted(stats):
        if r in (0, 1):
            continue
        s = stats[r]
        mean = s["sum"] / s["n"] - over
        print("m4: instructions %-22s n %6d  mean %9.1f  min %7d  max %7d"
              % (names.get(r, "region %d" % r), s["n"], mean, s["min"] - over, s["max"] - over))
    byname = {n: r for r, n in names.items()}
    run = stats.get(byname.get("step RUN", -1))
    ev = stats.get(byname.get("vsa_interp_eval", -1))
    if run and ev:
        run_mean = run["sum"] / run["n"] - over
        print("m4: vsa_exec_step in RUN %.0f instructions per tick (goal <= 1000: %s; >= %.1f us at 168 MHz), "
              "evaluation of six channels %.0f (goal <= 400: %s)"
              % (run_mean, "met" if run_mean <= 1000 else "MISSED", run_mean / 168.0,
                 ev["sum"] / ev["n"] - over, "met" if ev["sum"] / ev["n"] - over <= 400 else "MISSED"))
    return rc


def region_names(text):
    """{region number: name} from the firmware's "region R NAME" lines."""
    names = {}
    for line in text.splitlines():
        p = line.split(None, 2)
        if len(p) == 3 and p[0] == "region":
            names[int(p[1])] = p[2]
    return names


def cmd_profile(a):
    """Instructions of one region per function (mean per call), from the plugin's
    per-address counts; the region is named as the firmware names it."""
    os.makedirs(a.out, exist_ok=True)
    syms = []  # (start, end, name) of the functions, from nm
    base = None
    for line in run_tool(a.nm, "-S", "--defined-only", a.elf).splitlines():
        p = line.split()
        if len(p) == 4 and p[2] in "tTwW":
            start = int(p[0], 16) & ~1
            syms.append((start, start + int(p[1], 16), p[3]))
        if len(p) >= 3 and p[-1] == "vsa_m4_marks":
            base = int(p[0], 16) & ~1
    names = region_names(subprocess.run([a.host], capture_output=True, text=True, timeout=900).stdout)
    r = {n: k for k, n in names.items()}.get(a.region)
    if r is None or base is None:
        return fail("no region named %r (the firmware's regions: %s)" % (a.region, ", ".join(names.values())))
    counts, prof = os.path.join(a.out, "icount.txt"), os.path.join(a.out, "profile.txt")
    qemu = [a.qemu, "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
            "-semihosting-config", "enable=on,target=native", "-kernel", a.elf, "-plugin",
            "%s,base=0x%x,out=%s,prof=%s,prof_region=%d" % (os.path.abspath(a.plugin), base, counts, prof, r)]
    m4 = subprocess.run(qemu, capture_output=True, text=True, timeout=1800)
    if m4.returncode != 0 or not os.path.exists(prof):
        return fail("the profiled run failed (exit %d)" % m4.returncode)
    calls = 0
    for line in open(counts):
        p = line.split()
        if p[0] == "region" and int(p[1]) == r:
            calls = int(p[3])
    per = {}
    for line in open(prof):
        p = line.split()
        pc, n = int(p[1], 16), int(p[3])
        name = next((s[2] for s in syms if s[0] <= pc < s[1]), "0x%x" % pc)
        per[name] = per.get(name, 0) + n
    total = sum(per.values())
    print("m4: profile of region %r: %d calls, %.1f instructions per call (markers included)"
          % (a.region, calls, total / max(calls, 1)))
    for name, n in sorted(per.items(), key=lambda kv: -kv[1]):
        if n >= calls * a.min:
            print("m4:   %8.1f  %5.1f %%  %s" % (n / max(calls, 1), 100.0 * n / max(total, 1), name))
    if a.addr2line:
        # per source line, the innermost line of the inlining chain
        hits = [(l.split()[1], int(l.split()[3])) for l in open(prof)]
        lines = run_tool(a.addr2line, "-e", a.elf, "-a", "-i", *[h[0] for h in hits]).splitlines()
        per_line, k, first = {}, -1, False
        for l in lines:
            if l.startswith("0x"):
                k, first = k + 1, True
            elif first:
                key = os.path.basename(l.split(" (")[0])
                per_line[key] = per_line.get(key, 0) + hits[k][1]
                first = False
        print("m4: per source line (innermost of the inlining chain):")
        for key, n in sorted(per_line.items(), key=lambda kv: -kv[1]):
            if n >= calls * a.min:
                print("m4:   %8.1f  %s" % (n / max(calls, 1), key))
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    im = sub.add_parser("image", help="flash, RAM and the double-precision checks of the linked image")
    im.add_argument("--elf", required=True)
    im.add_argument("--map", required=True)
    im.add_argument("--core-dir", required=True, help="directory of the core's cross-compiled objects")
    im.add_argument("--no-double", type=int, default=0, help="1: fail when the image links any double routine")
    im.add_argument("--nm", default="arm-none-eabi-nm")
    im.add_argument("--objdump", default="arm-none-eabi-objdump")
    rn = sub.add_parser("run", help="run in QEMU and on the host, compare, count instructions")
    rn.add_argument("--elf", required=True)
    rn.add_argument("--host", required=True)
    rn.add_argument("--plugin", required=True)
    rn.add_argument("--qemu", default="qemu-system-arm")
    rn.add_argument("--nm", default="arm-none-eabi-nm")
    rn.add_argument("--out", required=True)
    pr = sub.add_parser("profile", help="one region's instructions per function")
    pr.add_argument("--elf", required=True)
    pr.add_argument("--host", required=True, help="the host build, for the region names")
    pr.add_argument("--plugin", required=True)
    pr.add_argument("--region", required=True, help='the region as the firmware names it ("step RUN")')
    pr.add_argument("--qemu", default="qemu-system-arm")
    pr.add_argument("--nm", default="arm-none-eabi-nm")
    pr.add_argument("--addr2line", default="", help="also per source line, with this addr2line")
    pr.add_argument("--min", type=float, default=1.0, help="list only what takes at least this many per call")
    pr.add_argument("--out", required=True)
    a = ap.parse_args()
    return {"image": cmd_image, "run": cmd_run, "profile": cmd_profile}[a.cmd](a)


if __name__ == "__main__":
    sys.exit(main())
