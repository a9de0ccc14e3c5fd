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
prop() { inside systemctl show -p "$2" --value "$1" 2>/dev/null; }
status_json() { inside gyroctl --json status 2>/dev/null; }
checks=0
check() {  # check DESCRIPTION COMMAND...: a failed check ends the test
  if "${@:2}"; then
    echo "ok: $1"
    checks=$((checks + 1))
  else
    echo "--- systemd console:"
    tail -n 60 "$console"
    echo "--- gyrod status:"
    inside systemctl status --no-pager gyrod.service 2>&1 | tail -n 30
    inside systemctl status --no-pager gyrod-wait-calibrated.service gyrod-calibrated.target 2>&1 | tail -n 30
    inside journalctl --no-pager -n 40 -o short-monotonic 2>&1
    [[ -n "${GYROD_BOOT_KEEP:-}" ]] && { echo "kept for a look: nsenter -t $pid1 -m -p -r -w"; sleep infinity; }
    fail "$1"
  fi
}
wait_for() {  # wait_for SECONDS COMMAND...: true once COMMAND is
  local until=$((SECONDS + $1))
  shift
  while ((SECONDS < until && SECONDS < deadline)); do
    "$@" && return 0
    sleep 0.5
  done
  "$@"
}
quietly() { "$@" >/dev/null 2>&1; }
not() { ! "$@"; }
booted() {
  local s
  s=$(inside systemctl is-system-running 2>/dev/null)
  [[ "$s" == running || "$s" == degraded ]]
}
is_active() { [[ "$(inside systemctl is-active "$1" 2>/dev/null)" == active ]]; }
is_inactive() { [[ "$(inside systemctl is-active "$1" 2>/dev/null)" == inactive ]]; }

# device_state JSON ID: the state of device ID in a STATUS reply
device_state() {
  python3 -c 'import json,sys
for line in sys.stdin:
    line = line.strip()
    if not line: continue
    r = json.loads(line)
    for d in r.get("devices", []):
        if d.get("device") == sys.argv[1]: print(d.get("state"), d.get("samples", 0))' "$1"
}
samples_of() { status_json | device_state "$1" | awk '{print $2}'; }
has_samples() { local n; n=$(samples_of "$1"); [[ -n "$n" && "$n" -gt "$2" ]]; }
state_of() { status_json | device_state "$1" | awk '{print $1}'; }
is_state() { [[ "$(state_of "$1")" == "$2" ]]; }

# The installed udev rule, run by the real udevadm on the machine's ttyS0 (a
# node of the new root's own /dev): unnamed, it keeps its group and gets no
# entry for gyrod; named by an administrator's rule, group gyrod gets an ACL
# and the node still keeps its group.
udev_checks() {
  if ! inside test -e /sys/class/tty/ttyS0; then
    echo "  not checked here: the udev rule on a tty (this machine has no ttyS0 in sysfs)"
    return
  fi
  inside sh -c 'rm -f /dev/ttyS0 && mknod -m 0600 /dev/ttyS0 c 4 64'
  local out
  out=$(inside udevadm test --action=add /sys/class/tty/ttyS0 2>&1)
  check "udev: a tty no rule names keeps group dialout" \
    test "$(inside stat -c %G /dev/ttyS0)" = dialout
  check "udev: and gyrod's rule runs nothing for it" bash -c '! grep -q "^run: .*gyrod" <<<"$1"' _ "$out"
  check "udev: and group gyrod cannot open it" \
    not inside runuser -u gyrod -- test -r /dev/ttyS0
  inside sh -c 'echo "SUBSYSTEM==\"tty\", KERNEL==\"ttyS0\", ENV{GYROD}=\"1\"" >/etc/udev/rules.d/60-gyrod-local.rules'
  out=$(inside udevadm test --action=add /sys/class/tty/ttyS0 2>&1)
  local acl
  acl=$(sed -n "s/^run: '\(\/usr\/bin\/setfacl .*\)'$/\1/p" <<<"$out")
  check "udev: a tty the administrator names gets gyrod's ACL command ($acl)" \
    test "$acl" = "/usr/bin/setfacl -m g:gyrod:rw /dev/ttyS0"
  [[ -n "$acl" ]] && inside $acl
  check "udev: group gyrod can then read and write it" \
    inside runuser -u gyrod -- test -r /dev/ttyS0 -a -w /dev/ttyS0
  check "udev: and it still belongs to group dialout" \
    test "$(inside stat -c %G /dev/ttyS0)" = dialout
  inside rm -f /etc/udev/rules.d/60-gyrod-local.rules /dev/ttyS0
}

# --packages: install, run, remove, reinstall and purge under the running systemd.
package_checks() {
  local debs
  debs=$(inside sh -c 'ls /var/tmp/gyrod-debs/*.deb' | tr '\n' ' ')
  echo "  packages: $(inside sh -c 'cd /var/tmp/gyrod-debs && ls *.deb' | tr '\n' ' ')"
  inside dpkg -i $debs >/tmp/gyrod-dpkg-$$.log 2>&1 || { cat /tmp/gyrod-dpkg-$$.log; fail "dpkg -i"; }
  rm -f /tmp/gyrod-dpkg-$$.log
  check "dpkg installs every package" quietly inside dpkg -s gyrod gyrod-clients gyrod-tools libgyrod-client1 \
    libgyrod-client-dev python3-gyrod gyrod-data gyrod-exporter
  check "the package enabled and started gyrod.socket" is_active gyrod.socket
  check "gyrod-wait-calibrated.service is not enabled by the package" \
    test "$(inside systemctl is-enabled gyrod-wait-calibrated.service)" != enabled
  check "the gyrod user exists (sysusers from the package)" quietly inside id gyrod
  local page missing=""
  for page in gyrod.8 gyrod.conf.5 gyrod-protocol.7 gyroctl.1 gyrod-exporter.1 gyro-sim.1 gyro-allan.1 gyro-eval.1 \
    gyro-train.1 gyro-fake-iio.1 gyro-phone-sim.1 gyro-bench.1 gyro-iio-bench.1 gyro-cnn-bench.1; do
    inside test -s "/usr/share/man/man${page##*.}/$page.gz" || missing+=" $page"
  done
  check "every installed program has its man page (missing:${missing:- none})" test -z "$missing"
  check "bash completion for gyrod and gyroctl is installed" \
    inside test -s /usr/share/bash-completion/completions/gyroctl -a -s /usr/share/bash-completion/completions/gyrod
  check "/etc/gyrod/gyrod.conf is a conffile" quietly grep -q /etc/gyrod/gyrod.conf \
    <(inside dpkg-query -W -f='${Conffiles}' gyrod)
  udev_checks
  # The shipped file serves the first IIO gyro, which this root has not: an
  # operator's edit, applied by a reload.
  inside sh -c 'printf "source = sim:seed=3\ncalib-window = 1.0\n" >/etc/gyrod/gyrod.conf'
  inside systemctl reload-or-restart gyrod.service
  check "the service starts from the package: gyroctl waits for calibration" \
    quietly inside gyroctl wait --state calibrated --timeout 30
  check "it runs as gyrod" test "$(inside ps -o user= -p "$(prop gyrod.service MainPID)")" = gyrod
  check "python3-gyrod watches the packaged gyrod (binary records)" quietly inside /usr/bin/python3 -c '
import gyrod
with gyrod.Client() as c:
    c.wait_calibrated(timeout=10)
    rec = next(r for r in c.watch(binary=True, timeout=5) if isinstance(r, gyrod.Rate))
    assert rec.device == "sim-sim0-s3" and rec.state in gyrod.CALIBRATED_STATES, rec
    assert gyrod.__version__ == c.version.release.split("-")[0], (gyrod.__version__, c.version)
'
  check "the package enabled and started gyrod-exporter.socket" is_active gyrod-exporter.socket
  check "a scrape starts gyrod-exporter.service, which reads the packaged gyrod" quietly inside /usr/bin/python3 -c '
import time, urllib.request
for _ in range(50):
    try:
        text = urllib.request.urlopen("http://127.0.0.1:9477/metrics", timeout=5).read().decode()
        break
    except OSError:
        time.sleep(0.2)
assert "gyrod_up 1.0" in text, text[:2000]
assert "gyrod_bias_sigma_rad_s{axis=\"x\",device=\"sim-sim0-s3\"}" in text, text[:2000]
'
  quietly inside systemctl stop gyrod.service  # the state is written at stop too
  check "a calibration is on disk" inside test -s /var/lib/gyrod/sim-sim0-s3.state

  quietly inside dpkg -r gyrod
  check "remove stops the socket" is_inactive gyrod.socket
  check "remove keeps the calibrations" inside test -s /var/lib/gyrod/sim-sim0-s3.state
  check "remove keeps the edited conffile" quietly inside grep -q seed=3 /etc/gyrod/gyrod.conf
  check "remove takes the daemon" quietly inside test ! -e /usr/sbin/gyrod

  local t
  t=$(date +%s)
  quietly inside sh -c 'dpkg -i /var/tmp/gyrod-debs/gyrod_*.deb'
  check "a reinstall starts the socket again" is_active gyrod.socket
  check "and calibrates again" quietly inside gyroctl wait --state calibrated --timeout 30
  restored() {
    local journal  # taken whole: `journalctl | grep -q` can fail by SIGPIPE under pipefail
    journal=$(inside journalctl -u gyrod.service --since "@$t" -o cat 2>/dev/null) || true
    grep -q "restored state" <<<"$journal"
  }
  check "the reinstalled gyrod found the calibration of before" wait_for 10 restored

  quietly inside dpkg -P gyrod
  check "purge removes the state directory" quietly inside test ! -e /var/lib/gyrod
  check "purge removes /etc/gyrod/gyrod.conf" quietly inside test ! -e /etc/gyrod/gyrod.conf
  check "purge removes the units" quietly inside test ! -e /usr/lib/systemd/system/gyrod.service
  check "purge leaves no enablement link" quietly inside test ! -e /etc/systemd/system/sockets.target.wants/gyrod.socket
  check "purge leaves the client packages working" quietly inside gyroctl --version
  check "and the tools find the weights (gyrod-data) without the daemon" \
    quietly inside gyro-cnn-bench --seconds 1 --reps 1
}

check "systemd reaches running (or degraded) in the new root" wait_for 90 booted
if [[ "$mode" == packages ]]; then
  package_checks
  echo "PASSED: $checks checks of the packages under systemd $(inside systemctl --version | head -1 | awk '{print $2}')"
  exit 0
fi
inside systemctl --failed --no-legend --plain 2>/dev/null | sed 's/^/  failed unit (container, not ours): /'
check "gyrod.socket is listening" is_active gyrod.socket
check "gyrod.service has not started before a client connects" is_inactive gyrod.service
socket_mode=$(inside stat -c '%a %U:%G' /run/gyrod/gyrod.sock)
check "the socket is 0660 root:gyrod (it is $socket_mode)" test "$socket_mode" = "660 root:gyrod"

# Socket activation: the first client, a user of group gyrod without root,
# starts gyrod and is answered.
gid_gyrod=$(inside getent group gyrod | cut -d: -f3)
as_client() { inside setpriv --reuid=65534 --regid=65534 --groups="$gid_gyrod" --inh-caps=-all "$@"; }
dir_mode=$(inside stat -c '%a %U:%G' /run/gyrod)
check "/run/gyrod is 0750 gyrod:gyrod before gyrod starts (it is $dir_mode)" test "$dir_mode" = "750 gyrod:gyrod"
status=$(as_client gyroctl --json status 2>&1)
check "a client of group gyrod (uid 65534) gets STATUS through the activated socket" grep -q '"class":"STATUS"' <<<"$status"
check "gyrod.service is active after that connection" wait_for 20 is_active gyrod.service
check "READY=1 came (SubState running)" test "$(prop gyrod.service SubState)" = running
check "STATUS= text is set" test -n "$(prop gyrod.service StatusText)"
echo "  StatusText: $(prop gyrod.service StatusText)"
main_pid=$(prop gyrod.service MainPID)
check "a MainPID" test "${main_pid:-0}" -gt 0
proc_status=$(inside cat "/proc/$main_pid/status")
uid_gyrod=$(inside id -u gyrod)
field() { awk -v k="$1:" '$1 == k {print $2}' <<<"$proc_status"; }
check "gyrod runs as user gyrod (uid $uid_gyrod)" test "$(field Uid)" = "$uid_gyrod"
check "gyrod has no new privileges" test "$(field NoNewPrivs)" = 1
check "gyrod has no effective capabilities" test "$(field CapEff)" = 0000000000000000
check "gyrod has no bounding capabilities" test "$(field CapBnd)" = 0000000000000000
check "gyrod runs under a seccomp filter" test "$(field Seccomp)" = 2
check "systemd took the unit's device policy (DevicePolicy=closed)" test "$(prop gyrod.service DevicePolicy)" = closed
# The device cgroup systemd made for gyrod (cgroup v1; v2 uses a BPF program).
devices_cg=$(inside cat "/proc/$main_pid/cgroup" | awk -F: '$2 == "devices" {print $3}')
if [[ -n "$devices_cg" && -r "/sys/fs/cgroup/devices$devices_cg/devices.list" ]]; then
  devices_list=$(cat "/sys/fs/cgroup/devices$devices_cg/devices.list")
  echo "  gyrod's device cgroup allows: $(tr '\n' ' ' <<<"$devices_list")"
  check "the device cgroup is closed (no 'a *:* rwm')" test -z "$(grep '^a ' <<<"$devices_list")"
  iio_major=$(awk '$2 == "iio" {print $1}' /proc/devices)
  if [[ -n "$iio_major" ]]; then
    check "DeviceAllow=char-iio lets gyrod read and write IIO nodes (major $iio_major)" \
      grep -q "^c $iio_major:\* rw" <<<"$devices_list"
  else
    echo "  not proven here: DeviceAllow=char-iio (this kernel has no iio major; the fake node is a FIFO)"
  fi
else
  echo "  not proven here: the device cgroup (no cgroup v1 devices controller)"
fi

# Data: the sim and the fake IIO gyro through the real libiio.
check "the sim device is flowing" wait_for 20 has_samples sim-sim0-s3 200
check "the fake IIO gyro (iio:bmi160) delivers samples through libiio" wait_for 20 has_samples iio-bmi160-1-0068 200
check "the fake gyro calibrates" wait_for 30 is_state iio-bmi160-1-0068 calibrated
# Native journal entries (sd_journal_sendv), found by gyrod's own fields.
journal_has() {  # FIELD=VALUE TEXT: an entry with that field whose message holds TEXT
  local out
  out=$(inside journalctl -o cat --no-pager "$1" 2>/dev/null) || true
  grep -q "$2" <<<"$out"
}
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

# Reload: a source added, the process kept.
inside sh -c 'echo "source = sim:seed=4" >>/etc/gyrod/gyrod.conf'
inside systemctl reload gyrod.service
check "systemctl reload adds the new source" wait_for 15 has_samples sim-sim0-s4 10
check "reload kept the process (same MainPID, NRestarts 0)" \
  test "$(prop gyrod.service NRestarts)/$(prop gyrod.service MainPID)" = "0/$pid_before"
kill "$phone_pid" 2>/dev/null

# State survives a restart: the files are there, and the prior is used.
state_files=$(inside sh -c 'ls /var/lib/gyrod | wc -l')
check "state files were written to /var/lib/gyrod ($state_files)" test "$state_files" -ge 2
owner=$(inside stat -c '%U %a' /var/lib/gyrod)
check "the state directory is gyrod's, 0700 (it is $owner)" test "$owner" = "gyrod 700"
restart_s=$(date +%s)
inside systemctl restart gyrod.service
check "gyrod is active again after a restart" wait_for 20 is_active gyrod.service
client_status() { as_client gyroctl status >/dev/null 2>&1; }
check "the socket survives the restart, for group gyrod's clients too" client_status
check "after the restart the fake gyro calibrates again" wait_for 30 is_state iio-bmi160-1-0068 calibrated
prior_line() {
  inside journalctl -u gyrod.service --no-pager -o cat --since "@$restart_s" 2>/dev/null |
    grep -m1 "iio-bmi160-1-0068.*prior bias.*from [1-9][0-9]* boots"
}
if inside systemctl is-active --quiet systemd-journald.service; then
  check "the restarted gyrod loaded the remembered bias (journal: prior ... from N boots)" wait_for 10 quietly prior_line
  echo "  $(prior_line)"
else
  history=$(inside python3 -c 'import json; print(len(json.load(open("/var/lib/gyrod/iio-bmi160-1-0068.state"))["history"]))')
  check "the state file kept its boot history ($history)" test "${history:-0}" -ge 1
fi

# The watchdog: a wedged gyrod (SIGSTOP) is killed and started again.
pid_before=$(prop gyrod.service MainPID)
restarts_before=$(prop gyrod.service NRestarts)
inside kill -STOP "$pid_before"
restarted() { [[ "$(prop gyrod.service NRestarts)" -gt "$restarts_before" ]] && is_active gyrod.service; }
check "a stopped gyrod is restarted by the watchdog (WatchdogSec=10)" wait_for 60 restarted
check "with a new MainPID" test "$(prop gyrod.service MainPID)" != "$pid_before"
watchdog_line() { inside journalctl --no-pager -o cat 2>/dev/null | grep -m1 "gyrod.service: Watchdog timeout"; }
if inside systemctl is-active --quiet systemd-journald.service; then
  check "the journal names the watchdog as the cause" wait_for 5 quietly watchdog_line
  echo "  $(watchdog_line)"
fi
check "and it serves again" wait_for 20 has_samples sim-sim0-s3 50

echo "PASSED: $checks checks under systemd $(inside systemctl --version | head -1 | awk '{print $2}')"
exit 0
