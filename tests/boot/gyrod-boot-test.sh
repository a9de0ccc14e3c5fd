#!/usr/bin/env bash
# Boots the real systemd with the installed gyrod units and checks the
# service's promises under it: socket activation, READY=1, the sandbox it
# runs in (user, capabilities, seccomp, no new privileges), data from a fake
# IIO gyro through the real libiio, gyrod-calibrated.target reached only once
# every device is calibrated, reload by SIGHUP without a restart, state kept
# across a restart, and a wedged gyrod restarted by the watchdog.
#
#   gyrod-boot-test.sh BUILD_DIR        exit 0 passed, 1 failed, 77 skipped
#   gyrod-boot-test.sh --packages DIR   the same root and systemd, but gyrod
#       comes from the .deb files in DIR: dpkg installs them under the
#       running systemd, and the test checks that the service starts from
#       the package, that remove keeps the calibrations for a reinstall, and
#       that purge removes what it should.
#
# It never touches the machine's root: systemd runs as PID 1 of a PID
# namespace of its own, with an overlay of / as its root (pivot_root) whose
# upper layer is a tmpfs in a mount namespace of its own, in cgroups made for
# it and removed after. The isolation is proven before anything is installed
# into the overlay. GYROD_BOOT_KEEP=1 keeps a failed boot for a look.
#
# What it cannot prove here: DeviceAllow=char-iio. The fake IIO node is a
# FIFO, which the device cgroup does not govern, and this kernel has no IIO
# major to make a real node with. The test checks that systemd accepted the
# unit's device policy, and that the fake's data reach clients through it.
set -uo pipefail

skip() { echo "SKIPPED: $*"; exit 77; }
fail() { echo "FAILED: $*"; exit 1; }

# ---------------------------------------------------------------- inner part
# PID 1 of the new PID namespace, in the new mount namespace: builds the root
# and becomes systemd. Arguments: --inner BUILD|DEB_DIR SCRATCH PORT MODE.
if [[ "${1:-}" == "--inner" ]]; then
  build=$2 scratch=$3 port=$4 mode=$5
  set -e
  mount -t tmpfs -o mode=0755,size=4g gyrod-boot "$scratch"
  mkdir "$scratch/upper" "$scratch/work" "$scratch/root"
  mount -t overlay overlay -o "lowerdir=/,upperdir=$scratch/upper,workdir=$scratch/work" "$scratch/root"
  root=$scratch/root
  # The isolation, before anything else: a write into the new root must not
  # reach the machine's /tmp.
  marker="gyrod-boot-isolation-$$-$RANDOM$RANDOM"
  touch "$root/tmp/$marker"
  if [[ -e "/tmp/$marker" ]]; then
    rm -f "/tmp/$marker"
    echo "FAILED: the overlay writes through to the machine's /tmp; stopping before anything else"
    exit 1
  fi
  rm "$root/tmp/$marker"
  echo "isolation: a file written in the new root's /tmp is not in the machine's /tmp"

  if [[ "$mode" == packages ]]; then
    mkdir -p "$root/var/tmp/gyrod-debs"
    cp "$build"/*.deb "$root/var/tmp/gyrod-debs/"
    # A container image's policy-rc.d (exit 101: start nothing) is not a
    # board's: without it, the packages' scripts start units as on a board.
    rm -f "$root/usr/sbin/policy-rc.d"
  else
    DESTDIR=$root cmake --install "$build" >/dev/null
    chroot "$root" ldconfig
    chroot "$root" systemd-sysusers >/dev/null
  fi

  mount -t proc proc "$root/proc"
  mount --rbind /sys "$root/sys"
  mount -t tmpfs -o mode=0755 gyrod-boot-sysbus "$root/sys/bus"
  mount -t tmpfs -o mode=0755,nosuid gyrod-boot-dev "$root/dev"
  for node in null zero full random urandom tty; do
    touch "$root/dev/$node"
    mount --bind "/dev/$node" "$root/dev/$node"
  done
  mkdir "$root/dev/shm" "$root/dev/pts"
  mount -t tmpfs -o mode=1777 gyrod-boot-shm "$root/dev/shm"
  mount -t devpts -o newinstance,ptmxmode=0666,mode=0620 devpts "$root/dev/pts"
  ln -s pts/ptmx "$root/dev/ptmx"
  ln -s /proc/self/fd "$root/dev/fd"
  mount -t tmpfs -o mode=0755 gyrod-boot-run "$root/run"
  mount -t tmpfs -o mode=1777 gyrod-boot-tmp "$root/tmp"

  # The new root becomes / (pivot_root, not chroot: systemd's namespacing of
  # units, PrivateDevices= among it, wants / to be a mount of its own), and
  # the machine's root is detached from this namespace.
  cd "$root"
  mkdir .host-root
  pivot_root . .host-root
  cd /
  umount -l /.host-root
  rmdir /.host-root
  mkdir -p /etc/systemd/system
  # No udevd here: its coldplug would write "add" into the machine's own
  # sysfs uevent files. The rule is checked with udevadm test instead.
  for unit in systemd-udevd.service systemd-udevd-control.socket systemd-udevd-kernel.socket \
    systemd-udev-trigger.service systemd-udev-settle.service; do
    ln -sf /dev/null "/etc/systemd/system/$unit"
  done
  if [[ "$mode" == packages ]]; then  # dpkg brings gyrod once systemd runs
    # As a board boots: the basic system up, without gyrod yet.
    printf '[Unit]\nDescription=gyrod package test\nWants=sysinit.target sockets.target\nAfter=sysinit.target sockets.target\n' \
      >/etc/systemd/system/gyrod-test.target
    exec env container=gyrod-boot-test /lib/systemd/systemd --system \
      --unit=gyrod-test.target --log-target=journal --log-level=info --show-status=no
  fi

  # The fake gyro, as the kernel and udev would present it: the installed
  # rule's RUN commands give group gyrod an ACL on the node and the sysfs
  # attributes libiio writes. They are run by hand, as udevadm test cannot
  # reach the fake: it lives in a tmpfs, not in the kernel's sysfs.
  mkfifo /run/fake-iio-control
  /usr/bin/gyro-fake-iio --root / --name bmi160 --parent 1-0068 --sim "sim:rate=200,seed=11" \
    --control /run/fake-iio-control -- sleep infinity >/run/fake-iio.log 2>&1 &
  for _ in $(seq 100); do [[ -p "/dev/iio:device0" ]] && break; sleep 0.05; done
  [[ -p "/dev/iio:device0" ]] || { cat /run/fake-iio.log; echo "FAILED: no fake IIO device"; exit 1; }
  runs=0
  while IFS= read -r run_cmd; do
    run_cmd=${run_cmd//%p//bus/iio/devices/iio:device0}
    eval "${run_cmd//\$devnode//dev/iio:device0}"
    runs=$((runs + 1))
  done < <(sed -n 's/.*RUN+="\(.*\)"$/\1/p' /usr/lib/udev/rules.d/70-gyrod.rules)
  [[ $runs -eq 2 ]] || { echo "FAILED: 70-gyrod.rules has $runs RUN+= commands, not the ACL and the sysfs one"; exit 1; }

  mkdir -p /etc/gyrod /etc/systemd/system
  cat >/etc/gyrod/gyrod.conf <<EOF
source = sim:seed=3
source = iio:bmi160
source = tcp-listen:127.0.0.1:$port,format=hyperimu,device=boot-phone
calib-window = 1.0
EOF
  cat >/etc/systemd/system/gyrod-test.target <<EOF
[Unit]
Description=gyrod boot test
Wants=gyrod.socket
After=gyrod.socket
EOF
  # Its log goes to the journal in the new root (shown when a check fails).
  exec env container=gyrod-boot-test /lib/systemd/systemd --system \
    --unit=gyrod-test.target --log-target=journal --log-level=info --show-status=no
fi

# ---------------------------------------------------------------- outer part
mode=build
if [[ "${1:-}" == "--packages" ]]; then
  mode=packages
  shift
fi
[[ $# -eq 1 ]] || { echo "usage: $0 BUILD_DIR | --packages DEB_DIR" >&2; exit 2; }
build=$(realpath "$1")
self=$(realpath "$0")
[[ $(id -u) -eq 0 ]] || skip "needs root (mount and PID namespaces, chroot)"
for tool in unshare nsenter chroot cmake python3; do
  command -v "$tool" >/dev/null || skip "$tool is not installed"
done
[[ -x /lib/systemd/systemd ]] || skip "systemd is not installed"
# The installed udev rule's ACL command, run on the fake node.
[[ -x /usr/bin/setfacl ]] || skip "setfacl is not installed (package acl: ./tools/deps --with-packaging)"
grep -qw overlay /proc/filesystems || skip "the kernel has no overlay filesystem"
if [[ "$mode" == packages ]]; then
  compgen -G "$build/gyrod_*.deb" >/dev/null || fail "no gyrod_*.deb in $build"
  command -v dpkg >/dev/null || skip "dpkg is not installed"
else
  [[ -x "$build/daemon/gyrod" ]] || fail "$build/daemon/gyrod is not built"
fi
unshare --mount --pid --fork true 2>/dev/null || skip "unshare --mount --pid is not permitted here"
if [[ "$(cat /proc/1/comm)" == systemd ]] && [[ -z "${GYROD_BOOT_SCOPE:-}" ]]; then
  # Under a systemd host, a delegated scope of its own for the nested one.
  command -v systemd-run >/dev/null || skip "systemd-run is not installed"
  again=("$build")
  [[ "$mode" == packages ]] && again=(--packages "$build")
  GYROD_BOOT_SCOPE=1 exec systemd-run --quiet --scope -p Delegate=yes --setenv=GYROD_BOOT_SCOPE=1 "$self" "${again[@]}"
fi

deadline=$((SECONDS + 300))  # the whole test, however slow the machine
scratch=$(mktemp -d /tmp/gyrod-boot.XXXXXX)
port=$((20000 + RANDOM % 20000))
cgroups=()
pid1=
unshare_pid=

cleanup() {
  if [[ -n "$pid1" ]]; then kill -KILL "$pid1" 2>/dev/null; fi
  if [[ -n "$unshare_pid" ]]; then wait "$unshare_pid" 2>/dev/null; fi
  # The nested systemd's cgroups, deepest first, once their processes are gone.
  for _ in $(seq 50); do
    local left=0
    for cg in "${cgroups[@]}"; do
      [[ -d "$cg" ]] || continue
      find "$cg" -depth -type d -exec rmdir {} + 2>/dev/null
      [[ -d "$cg" ]] && left=1
    done
    [[ $left -eq 0 ]] && break
    sleep 0.1
  done
  for cg in "${cgroups[@]}"; do [[ -d "$cg" ]] && echo "warning: cgroup $cg could not be removed"; done
  rmdir "$scratch" 2>/dev/null || echo "warning: $scratch is not empty"
}
trap cleanup EXIT

# A cgroup of its own in every hierarchy, below the one this script is in,
# so the nested systemd manages that subtree only.
if [[ -z "${GYROD_BOOT_SCOPE:-}" ]]; then
  while IFS=: read -r _ controllers path; do
    hierarchy=${controllers#name=}
    [[ -z "$controllers" ]] && hierarchy=unified
    base=/sys/fs/cgroup/$hierarchy
    [[ "$hierarchy" == unified && ! -d $base ]] && base=/sys/fs/cgroup
    [[ -d "$base$path" ]] || continue
    cg="$base${path%/}/gyrod-boot-$$"
    mkdir "$cg" 2>/dev/null && cgroups+=("$cg")
  done </proc/self/cgroup
fi

(
  for cg in "${cgroups[@]}"; do echo "$BASHPID" >"$cg/cgroup.procs" 2>/dev/null; done
  exec unshare --mount --propagation private --pid --fork "$self" --inner "$build" "$scratch" "$port" "$mode"
) >"$scratch.console" 2>&1 &
unshare_pid=$!
console=$scratch.console
trap 'cleanup; rm -f "$console"' EXIT

# PID 1 of the new namespace is unshare's child; it becomes systemd.
for _ in $(seq 600); do
  pid1=$(cat "/proc/$unshare_pid/task/$unshare_pid/children" 2>/dev/null | awk '{print $1}')
  [[ -n "$pid1" && "$(cat "/proc/$pid1/comm" 2>/dev/null)" == systemd ]] && break
  kill -0 "$unshare_pid" 2>/dev/null || { cat "$console"; fail "the root was not built (above)"; }
  sleep 0.1
done
[[ "$(cat "/proc/$pid1/comm" 2>/dev/null)" == systemd ]] || { cat "$console"; fail "systemd did not start"; }
echo "systemd is PID 1 of its own namespace (host PID $pid1)"

inside() { nsenter -t "$pid1" -m -p -r -w "$@"; }
on_check_failed() {
  echo "--- systemd console:"
  tail -n 60 "$console"
}
keep_for_a_look() {
  [[ -n "${GYROD_BOOT_KEEP:-}" ]] && { echo "kept for a look: nsenter -t $pid1 -m -p -r -w"; sleep infinity; }
  return 0
}
# shellcheck source=tests/boot/checks.sh
source "$(dirname "$self")/checks.sh"

check "systemd reaches running (or degraded) in the new root" wait_for 90 booted
if [[ "$mode" == packages ]]; then
  package_install_checks
  package_use_checks
  package_removal_checks
  echo "PASSED: $checks checks of the packages under systemd $(inside systemctl --version | head -1 | awk '{print $2}')"
  exit 0
fi
inside systemctl --failed --no-legend --plain 2>/dev/null | sed 's/^/  failed unit (container, not ours): /'
activation_checks

# Data: the sim and the fake IIO gyro through the real libiio.
check "the sim device is flowing" wait_for 20 has_samples sim-sim0-s3 200
check "the fake IIO gyro (iio:bmi160) delivers samples through libiio" wait_for 20 has_samples iio-bmi160-1-0068 200
check "the fake gyro calibrates" wait_for 30 is_state iio-bmi160-1-0068 calibrated
check "journalctl GYROD_DEVICE=iio-bmi160-1-0068 finds the device's lines" \
  journal_has GYROD_DEVICE=iio-bmi160-1-0068 "calibrat"
check "journalctl GYROD_CATEGORY=daemon finds the daemon's lines" journal_has GYROD_CATEGORY=daemon "serving on"
prio=$(inside journalctl -o export --no-pager GYROD_DEVICE=iio-bmi160-1-0068 2>/dev/null | sed -n 's/^PRIORITY=//p' | sort -u | tr '\n' ' ')
check "and the entries carry their priority (PRIORITY= $prio)" test -n "$prio"

# gyrod-calibrated.target waits for every device: the phone is not there yet.
inside systemctl start --no-block gyrod-wait-calibrated.service
sleep 5
check "gyrod-calibrated.target is not reached while the phone sends nothing" is_inactive gyrod-calibrated.target
check "the phone is no-data meanwhile" is_state phone-boot-phone no-data

# The watchdog is fed while a tcp-listen source waits for its peer.
pid_before=$(prop gyrod.service MainPID)
sleep 25  # 2.5 WatchdogSec
check "no restart in 30 s with a peerless tcp-listen source (NRestarts 0, same MainPID)" \
  test "$(prop gyrod.service NRestarts)/$(prop gyrod.service MainPID)" = "0/$pid_before"

# The phone connects: every device calibrated, the target is reached.
inside gyro-phone-sim --sim "sim:rate=100,seed=5" --to "tcp:127.0.0.1:$port" --seconds 40 >/dev/null 2>&1 &
phone_pid=$!
check "gyrod-calibrated.target is reached once the phone is calibrated too" wait_for 40 is_active gyrod-calibrated.target
check "gyrod-wait-calibrated.service exited 0" test "$(prop gyrod-wait-calibrated.service Result)" = success

reload_checks
kill "$phone_pid" 2>/dev/null

restart_checks iio-bmi160-1-0068 2
watchdog_checks sim-sim0-s3

echo "PASSED: $checks checks under systemd $(inside systemctl --version | head -1 | awk '{print $2}')"
exit 0
