#!/usr/bin/env bash
# The Quick start's main job, tools/demo, on this build's binaries (no
# install, no build): gyrod comes up on the simulated gyro, the client sees
# it calibrate, the bias it shows is the simulator's within 4 sigma, nothing
# is dropped or left unwritten, and the demo leaves no directory behind.
#   tests/scripts/demo-test.sh SOURCE_DIR BUILD_DIR
set -euo pipefail
src=${1:?usage: demo-test.sh SOURCE_DIR BUILD_DIR}
build=${2:?usage: demo-test.sh SOURCE_DIR BUILD_DIR}
out=$(mktemp)
trap 'rm -f "$out"' EXIT
fail() { echo "FAILED: $*"; sed 's/^/  | /' "$out"; exit 1; }

status=0
GYROD_DEMO_BUILD="$build" GYROD_DEMO_SECONDS=6 timeout 60 "$src/tools/demo" >"$out" 2>&1 || status=$?
[[ $status -eq 0 ]] || fail "tools/demo exited $status"
grep -q -- '--- sim-sim0-s7: calibrating -> calibrated' "$out" || fail "the client never saw calibrated"
grep -Eq '^sim-sim0-s7 +calibrated +t= ' "$out" || fail "no corrected rates after calibrated"
grep -q '  state calibrated' "$out" || fail "status does not say calibrated"
grep -Eq '^uptime .*, 0 drops, [1-9][0-9]* state writes?, 0 write errors' "$out" || fail "drops or unwritten state"
grep -q 'gyrod: info: state written: ' "$out" || fail "gyrod did not write its state at shutdown"
if grep -Eq 'gyrod: (error|warning):' "$out"; then fail "gyrod logged an error or a warning"; fi

# The bias status shows against the simulator's true bias at the moment
# (wander moves it by far less than a sigma in a second).
truth=$("$build/tools/gyro-sim" --seed 7 --scenario "rotate:2:0.4:z+still:1e9" --seconds 6.5 | tail -1)
line=$(grep -E '^  bias \[' "$out" | tail -1)
[[ -n $line ]] || fail "no bias in status"
awk -v truth="$truth" -v line="$line" 'BEGIN {
  split(truth, t, ","); gsub(/[][+]/, " ", line); split(line, f, " ")  # f: bias b0 b1 b2 /- s0 s1 s2 mrad/s
  bad = 0
  for (a = 0; a < 3; a++) {
    shown = f[2 + a]; sigma = f[6 + a]; want = t[9 + a] * 1e3; err = shown - want
    printf "axis %d: shown %+.3f +/- %.3f mrad/s, truth %+.3f, %+.1f sigma\n", a, shown, sigma, want, err / sigma
    if (!(sigma > 0) || err > 4 * sigma || err < -4 * sigma) bad = 1
  }
  exit bad
}' || fail "the bias shown is not the simulator's"
run=$(sed -n 's/^demo: gyrod --source .* (socket and state in \(.*\))$/\1/p' "$out")
[[ -n $run ]] || fail "the demo did not say where it ran"
[[ ! -e $run ]] || fail "the demo left $run behind"
echo "PASSED: tools/demo calibrated and served the simulator's bias; $run removed"
