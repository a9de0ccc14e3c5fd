#!/usr/bin/env bash
# tools/check's exit trap, taken from the script itself: when a pass fails,
# every background pass still running is killed, also when an earlier one's
# group has already ended (a kill that fails must not end the trap early).
#   tests/scripts/check-cleanup-test.sh TOOLS_CHECK
set -euo pipefail
check=${1:?usage: check-cleanup-test.sh TOOLS_CHECK}
harness=$(mktemp)
trap 'rm -f "$harness"; pkill -f "sleep 7[0-9]{2}\.5" || true' EXIT
{
  echo 'set -euo pipefail'
  echo 'timings=()'
  sed -n '/^print_timings() {/,/^}/p; /^on_exit() {/,/^}/p' "$check"
  cat <<'HARNESS'
started() { for _ in $(seq 100); do kill -0 -- -"$1" 2>/dev/null && return; sleep 0.05; done; exit 3; }
# Off the harness's output, so that a group left running cannot hold it open.
setsid sleep 0.1 >/dev/null 2>&1 & builds_pid=$!   # ends before the failure
sleep 0.5
setsid sleep 701.5 >/dev/null 2>&1 & board_image_pid=$!; started $board_image_pid
packages_pid=                       # never started
setsid sleep 702.5 >/dev/null 2>&1 & board_pid=$!; started $board_pid
echo "groups $board_image_pid $board_pid"
trap on_exit EXIT
false                               # a pass fails
HARNESS
} >"$harness"
grep -q '^on_exit() {' "$harness" || { echo "no on_exit() in $check"; exit 1; }
status=0
out=$(bash "$harness" 2>&1) || status=$?
[[ $status -ne 0 ]] || { echo "the harness passed, but its pass failed"; exit 1; }
grep -q '^== wall time per pass' <<<"$out" || { echo "the trap printed no timings:"; echo "$out"; exit 1; }
read -r _ image board < <(grep '^groups ' <<<"$out")
# A killed process can stay a zombie until its reaper runs: only live ones count.
alive() {  # alive GROUP: a process of GROUP that is not a zombie
  local pid
  for pid in $(pgrep -g "$1"); do
    [[ $(awk '{print $3}' "/proc/$pid/stat" 2>/dev/null) =~ ^[^ZX]$ ]] && return 0
  done
  return 1
}
left=
for group in "$image" "$board"; do
  for _ in $(seq 20); do alive "$group" || break; sleep 0.1; done
  alive "$group" && left+=" $group"
done
[[ -z "$left" ]] || { echo "background groups left running after the trap:$left"; exit 1; }
echo "the trap killed both background groups and printed its timings"
