#!/bin/bash
# Runs inside the emulated board (tools/check-board), started by
# gyrod-board.service once the board's systemd, PID 1 of a real ARM kernel,
# has booted. The second disk is mounted at /board: debs/ holds the packages
# under test, checks.sh the checks shared with gyrod-boot-test.sh, and
# results/ takes the log and the exit status back to the host. The board is
# powered off at the end, whatever happened.
set -uo pipefail
mkdir -p /board/results
exec > >(tee /board/results/log) 2>&1

deadline=$((SECONDS + 1200))  # every wait_for gives up by then; the host powers the board off after 4800 s (the system tier runs after them)
finish() {  # finish STATUS: the result for the host, then power off
  echo "$1" >/board/results/status
  sync
  systemctl --no-block start poweroff.target || echo o >/proc/sysrq-trigger
  exit "$1"
}
fail() { echo "FAILED: $*"; finish 1; }
inside() { "$@"; }
on_check_failed() {
  echo "--- failed units:"
  systemctl --failed --no-legend --plain 2>&1
}
keep_for_a_look() { return 0; }
# shellcheck source=tests/boot/checks.sh
source /board/checks.sh

echo "board: $(uname -m), kernel $(uname -r), $(systemctl --version | head -1)"
check "systemd, PID 1 of the board's kernel, reaches running (or degraded)" wait_for 600 booted
systemctl --failed --no-legend --plain 2>/dev/null | sed 's/^/  failed unit (not ours): /'
echo "  booted in $(systemd-analyze 2>/dev/null | head -1)"
# The IIO core, as a board with an IIO gyro has it loaded before gyrod starts:
# systemd resolves DeviceAllow=char-iio from /proc/devices then.
modprobe industrialio || echo "  modprobe industrialio failed: DeviceAllow=char-iio cannot be shown"
mkdir -p /var/tmp/gyrod-debs
cp /board/debs/*.deb /var/tmp/gyrod-debs/

package_install_checks
# The package starts gyrod at once (it is enabled, so that a board calibrates
# from power-up); stopped, its socket is left for the activation checks. The
# shipped file serves the first IIO gyro, which the board has not.
systemctl stop gyrod.service 2>/dev/null  # "it can still be activated by gyrod.socket": as meant
printf 'source = sim:seed=3\ncalib-window = 1.0\n' >/etc/gyrod/gyrod.conf
activation_checks
check "the sim device is flowing" wait_for 30 has_samples sim-sim0-s3 200
check "and calibrates" wait_for 60 is_state sim-sim0-s3 calibrated
check "journalctl GYROD_CATEGORY=daemon finds the daemon's lines" journal_has GYROD_CATEGORY=daemon "serving on"
reload_checks
restart_checks sim-sim0-s3 1
watchdog_checks sim-sim0-s3
package_use_checks

# gyro-bench from the installed gyrod-tools, against the installed gyrod:
# under emulation only its ratios to the bare relay, measured in the same run,
# mean anything.
bench=$(gyro-bench --gyrod /usr/sbin/gyrod --seconds 1 --latency-rounds 5 --json 2>/tmp/gyro-bench.err)
echo "$bench" >/board/results/gyro-bench.json
bench_summary() {
  [[ -n "$bench" ]] || { echo "  gyro-bench printed nothing:"; tail -20 /tmp/gyro-bench.err; return 1; }
  python3 -c 'import json, sys
b = json.loads(sys.argv[1])
cpu = b["cpu_pct"]
print("  gyro-bench: p99 latency over the relay: median %.2f, rounds %.2f to %.2f; CPU at 1 kHz, 4 clients: %.2fx the relay"
      % (b["p99_ratio"], *b["p99_ratio_range"], cpu["1000hz_4clients"] / cpu["relay_1000hz_4clients"]))
missing = [k for k in ("iio_1000hz_buffer20ms_4clients", "iio_1000hz_buffer1ms_4clients") if k not in cpu]
if missing:
    print("  gyro-bench: IIO cases not measured:", b.get("skipped"))
    sys.exit(1)' "$bench"
}
check "gyro-bench --json measures gyrod, the relay and the IIO cases on the board" bench_summary
package_removal_checks

# The system tier, natively on the board: the real gyrod with real sockets,
# ptys, fake IIO devices through libiio and the Python client, from the
# build tree of the packages under test, which tools/check-board put at the
# path its tests name. Its
# [install] tests and the boot test stay on the build machine (they install
# the build tree, or boot the host's systemd).
system_tier() {
  local build status
  build=$(cat /board/tree.path)
  cp -a /board/tree/. / || return 1
  local t0=$SECONDS
  # The board is always qemu-system's TCG: tests that judge the machine's
  # timing (not gyrod's) print such figures instead of judging them.
  GYROD_EMULATED_CPU="qemu-system TCG, $(uname -m)" \
  ctest --test-dir "$build" -L '^system(_threads)?$' -j2 --no-tests=error --output-on-failure \
    --output-junit /board/results/system.xml >/board/results/system.log 2>&1
  status=$?
  echo "  system tier: ctest exit $status in $((SECONDS - t0)) s"
  python3 - /board/results/system.xml <<'PY' || status=1
import sys, xml.etree.ElementTree as ET
cases = ET.parse(sys.argv[1]).getroot().iter("testcase")
passed, skipped, failed = [], [], []
for case in cases:
    name, out = case.get("name"), case.findtext("system-out") or ""
    if case.find("failure") is not None or case.find("error") is not None:
        failed.append((name, out))
    elif case.find("skipped") is not None or case.get("status") == "notrun":
        reason = next((l for l in out.splitlines() if "SKIPPED" in l), "no reason printed")
        skipped.append((name, reason.strip()))
    else:
        passed.append(name)
print("  system tier: %d passed, %d skipped, %d failed" % (len(passed), len(skipped), len(failed)))
for name, reason in skipped:
    print("    skipped: %s: %s" % (name, reason))
for name, out in failed:
    print("    FAILED: %s; its output, last lines:" % name)
    for line in out.splitlines()[-120:]:
        print("      " + line)
sys.exit(1 if failed or not passed else 0)
PY
  [[ $status -eq 0 ]] || { tail -n 30 /board/results/system.log | sed 's/^/    /'; return 1; }
}
if [[ -s /board/tree.path ]]; then
  check "the system tier passes natively on the board (skips say why)" system_tier
else
  echo "  system tier: SKIPPED (tools/check-board --no-system)"
fi

echo "PASSED: $checks checks on $(dpkg --print-architecture) (kernel $(uname -r), systemd $(systemctl --version | head -1 | awk '{print $2}'))"
finish 0
