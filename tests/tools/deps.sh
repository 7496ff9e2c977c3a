#!/usr/bin/env bash
# Installs what the build and the tests need, and nothing twice:
#  - Debian packages, with apt-get (through sudo when not root), only those missing;
#  - a Python virtual environment under build/venv with the test tools (pytest,
#    cantools, matplotlib, numpy, and python-can with canopen, the independent
#    CANopen stack the HIL tests check against), only when a module is missing;
#  - Debian's stock kernel for the vcan virtual machine, under build/vm/kernel.
# Safe to run any number of times; prints one line when nothing was to do.
set -euo pipefail
cd "$(dirname "$0")/../.."

PKGS=(build-essential pkg-config libeigen3-dev libnlopt-dev libnlopt-cxx-dev
      nlohmann-json3-dev libgtest-dev liblcm-dev liblcm-bin liblcm-java
      libjchart2d-java libglib2.0-dev openjdk-17-jdk-headless can-utils rt-tests graphviz
      qemu-system-x86 busybox-static cpio xvfb xauth gcc-arm-none-eabi libnewlib-arm-none-eabi
      clang libclang-rt-14-dev python3 python3-venv iproute2 kmod util-linux strace)
PYMODS=(pytest cantools matplotlib numpy python-can canopen)

SUDO=
if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; fi

missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# A JDK from elsewhere (javac on PATH) is as good as Debian's for building the lcm-spy jar.
if command -v javac >/dev/null 2>&1; then
  missing=("${missing[@]/openjdk-17-jdk-headless}")
fi
missing=($(printf '%s\n' "${missing[@]}" | grep -v '^$' || true))
if [ ${#missing[@]} -gt 0 ]; then
  echo "deps: installing ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

VENV=build/venv
if [ ! -x "$VENV/bin/python" ]; then
  echo "deps: creating $VENV"
  mkdir -p build
  python3 -m venv "$VENV"
fi
if ! "$VENV/bin/python" -c "import pytest, cantools, matplotlib, numpy, can, canopen" 2>/dev/null; then
  echo "deps: installing ${PYMODS[*]} into $VENV"
  "$VENV/bin/pip" install -q --disable-pip-version-check "${PYMODS[@]}"
fi

# Stock Debian kernel with vcan/can/can-raw/can-dev modules, for the VM that runs
# the vcan tests where the host kernel has no SocketCAN (see tests/hil/README.md).
KDIR=build/vm/kernel
if [ ! -f "$KDIR/.done" ]; then
  echo "deps: fetching Debian's stock kernel for the vcan VM"
  rm -rf "$KDIR"; mkdir -p "$KDIR"
  ver=$(uname -r)
  pkg=$(apt-cache search --names-only '^linux-image-6\.1\.0-[0-9]+-amd64-unsigned$' 2>/dev/null | awk '{print $1}' | sort -V | tail -1)
  if [ -z "$pkg" ]; then $SUDO apt-get update -qq; pkg=$(apt-cache search --names-only '^linux-image-6\.1\.0-[0-9]+-amd64-unsigned$' | awk '{print $1}' | sort -V | tail -1); fi
  (cd "$KDIR" && apt-get download -qq "$pkg" >/dev/null 2>&1 && dpkg-deb -x ./*.deb root && rm -f ./*.deb)
  touch "$KDIR/.done"
fi
echo "deps: ok"
