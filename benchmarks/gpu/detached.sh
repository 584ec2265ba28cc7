#!/usr/bin/env bash
# A command that outlives the device call that started it, waited on by the calls after it.
#
# The device kills a call's processes when the call returns, except those of a new process session,
# which run on until the machine goes back (30 s idle after a call, or 30 min held). So a long run
# started here under setsid goes on between chained calls, and each later call only waits on it:
# no process start, replay restore and program load per call (~131 s a call on an H200, 2026-12-24).
#
# Usage: bash benchmarks/gpu/detached.sh NAME WAIT_SECONDS -- COMMAND [ARGS...]
#   The first call of NAME on a machine starts COMMAND (its output in .detached/NAME.log); every call
#   then waits until COMMAND exits or WAIT_SECONDS pass, and prints the log lines written meanwhile.
#   Exit status: COMMAND's once it has ended, 75 while it still runs. A machine given back loses it,
#   as it loses everything: the next call there starts COMMAND anew. rm -r .detached/NAME.* to rerun.
set -u
[ $# -ge 4 ] && [ "$3" = "--" ] || { echo "usage: detached.sh NAME WAIT_SECONDS -- COMMAND [ARGS...]" >&2; exit 2; }
name=$1; wait_s=$2; shift 3
dir=.detached; mkdir -p "$dir"; base=$dir/$name
pid=$(cat "$base.pid" 2>/dev/null || true)
if [ -f "$base.rc" ]; then
  echo "$name: ended before this call (rc $(cat "$base.rc"))"
elif [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
  echo "$name: running (pid $pid), waiting up to $wait_s s"
else
  : > "$base.log"; echo 0 > "$base.offset"
  # The rc file is written by the session's own shell, so a later call knows how COMMAND ended.
  setsid bash -c '"$@"; echo $? > "$0.rc"' "$base" "$@" > "$base.log" 2>&1 < /dev/null &
  pid=$!; echo "$pid" > "$base.pid"
  echo "$name: started (pid $pid) in its own session; waiting up to $wait_s s"
fi
while [ ! -f "$base.rc" ] && [ "$SECONDS" -lt "$wait_s" ] && kill -0 "$pid" 2>/dev/null; do sleep 2; done
# The lines written since the last call printed (a shown line is not shown twice).
off=$(cat "$base.offset" 2>/dev/null || echo 0)
size=$(stat -c %s "$base.log")
tail -c +$((off + 1)) "$base.log" | head -c $((size - off)); echo "$size" > "$base.offset"
if [ -f "$base.rc" ]; then echo "$name: ended (rc $(cat "$base.rc"))"; exit "$(cat "$base.rc")"; fi
if kill -0 "$pid" 2>/dev/null; then echo "$name: still running (pid $pid); call again to wait on it"; exit 75; fi
echo "$name: its process is gone without an exit status (killed)"; exit 1
