#!/usr/bin/env bash
# loaded.sh [-n HOGS] COMMAND [ARG...]: runs COMMAND beside HOGS busy loops (default 2,
# one per core on the 2-core build machines) and returns COMMAND's exit status.
# The loaded-host check: a suite must give the same verdict on a busy machine
# (README.md, make test-loaded / make hil-loaded; tests/hil/README.md). The loops
# are this script's own children, stopped by their process ids when COMMAND ends;
# when this script is interrupted (INT, TERM) it stops them and COMMAND (its
# process id: a command's own children are its business, as make's are).
set -u

usage() {
  echo "usage: $0 [-n HOGS] COMMAND [ARG...]   (HOGS busy loops beside COMMAND, default 2)" >&2
  exit 2
}

hogs=2
while [ $# -gt 0 ]; do
  case "$1" in
    -n) [ $# -ge 2 ] || usage; hogs=$2; shift 2 ;;
    -h|--help) usage ;;
    --) shift; break ;;
    *) break ;;
  esac
done
[ $# -gt 0 ] || usage
case "$hogs" in ''|*[!0-9]*) echo "$0: -n wants a whole number, not '$hogs'" >&2; exit 2 ;; esac

pids=()
cmd=
stop_hogs() {
  if [ ${#pids[@]} -gt 0 ]; then
    kill "${pids[@]}" 2>/dev/null
    wait "${pids[@]}" 2>/dev/null
    pids=()
  fi
}
interrupted() {
  [ -n "$cmd" ] && kill -TERM "$cmd" 2>/dev/null
  stop_hogs
  exit "$1"
}
trap stop_hogs EXIT
trap 'interrupted 130' INT
trap 'interrupted 143' TERM

for _ in $(seq 1 "$hogs"); do
  ( trap - INT TERM; while :; do :; done ) &
  pids+=($!)
done
echo "loaded: $hogs busy loops (pids ${pids[*]}) beside: $*"
t0=$(date +%s)
# In the background so that a signal to this script is handled at once (wait
# returns), not when COMMAND is done.
"$@" &
cmd=$!
wait "$cmd"
rc=$?
cmd=
stop_hogs
echo "loaded: '$*' exited $rc after $(( $(date +%s) - t0 )) s beside $hogs busy loops"
exit $rc
