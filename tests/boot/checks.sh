# The checks of a booted system with gyrod installed, shared by the boot test
# (systemd as PID 1 of a PID namespace on the build machine,
# gyrod-boot-test.sh) and the board test (systemd as PID 1 of an emulated ARM
# machine, tools/check-board). Sourced; the caller defines:
#   inside CMD...      runs CMD in the booted system
#   on_check_failed    prints what else helps when a check fails
#   keep_for_a_look    returns, or holds a failed system for a look
#   fail MESSAGE       ends the test as failed
#   deadline           (SECONDS) when every wait_for gives up
# Each check prints "ok: ..." and counts in $checks; the first that fails
# prints the service's status and journal and ends the test.
prop() { inside systemctl show -p "$2" --value "$1" 2>/dev/null; }
status_json() { inside gyroctl --json status 2>/dev/null; }
checks=0
check() {  # check DESCRIPTION COMMAND...: a failed check ends the test
  if "${@:2}"; then
    echo "ok: $1"
    checks=$((checks + 1))
  else
    on_check_failed
    echo "--- gyrod status:"
    inside systemctl status --no-pager gyrod.service 2>&1 | tail -n 30
    inside systemctl status --no-pager gyrod-wait-calibrated.service gyrod-calibrated.target 2>&1 | tail -n 30
    inside journalctl --no-pager -n 40 -o short-monotonic 2>&1
    keep_for_a_look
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
# as_client CMD...: CMD as a user of group gyrod without root (uid 65534).
as_client() {
  inside setpriv --reuid=65534 --regid=65534 --groups="$(inside getent group gyrod | cut -d: -f3)" \
    --inh-caps=-all "$@"
}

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

# dpkg -i of every package under the running systemd, and what it installs.
package_install_checks() {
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
}

# The packaged gyrod in use: a reload of an edited conffile, a calibration,
# the Python package and the exporter, the state written at stop.
package_use_checks() {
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
}

# Remove keeps the calibrations and the conffile, a reinstall finds them,
# purge removes them and leaves the clients working.
package_removal_checks() {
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

# Socket activation by a client of group gyrod without root, READY=1 and
# STATUS=, and the sandbox the service runs in. gyrod must not be running yet.
activation_checks() {
  check "gyrod.socket is listening" is_active gyrod.socket
  check "gyrod.service has not started before a client connects" is_inactive gyrod.service
  socket_mode=$(inside stat -c '%a %U:%G' /run/gyrod/gyrod.sock)
  check "the socket is 0660 root:gyrod (it is $socket_mode)" test "$socket_mode" = "660 root:gyrod"

  # Socket activation: the first client, a user of group gyrod without root,
  # starts gyrod and is answered.
  dir_mode=$(inside stat -c '%a %U:%G' /run/gyrod)
  check "/run/gyrod is 0750 gyrod:gyrod before gyrod starts (it is $dir_mode)" test "$dir_mode" = "750 gyrod:gyrod"
  status=$(as_client gyroctl --json status 2>&1)
  said_status() { grep -q '"class":"STATUS"' <<<"$status" || { echo "  gyroctl said: $status"; false; }; }
  check "a client of group gyrod (uid 65534) gets STATUS through the activated socket" said_status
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
  elif cg2=$(inside cat "/proc/$main_pid/cgroup" | awk -F: '$1 == "0" {print $3}') && [[ -n "$cg2" ]] &&
    inside test -w "/sys/fs/cgroup$cg2/cgroup.procs"; then
    device_policy_checks "$cg2"
  else
    echo "  not proven here: the device cgroup (neither a v1 devices controller nor a writable v2 cgroup)"
  fi
}

# probe_open CGROUP NODE...: from a process moved into CGROUP (v2), the
# result of opening each NODE: ok, or the errno's name.
probe_open() {
  inside python3 -c 'import errno, os, sys
with open("/sys/fs/cgroup" + sys.argv[1] + "/cgroup.procs", "w") as procs:
    procs.write(str(os.getpid()))
for node in sys.argv[2:]:
    try:
        os.close(os.open(node, os.O_RDWR | os.O_NONBLOCK))
        print("ok")
    except OSError as e:
        print(errno.errorcode[e.errno])' "$@"
}

# device_policy_checks CGROUP: on cgroup v2 systemd enforces DevicePolicy
# and DeviceAllow by a BPF program on the unit's cgroup, which the kernel
# runs at open(), before any driver: a node it refuses gives EPERM, one it
# lets through reaches the driver (ENXIO for a minor no device has).
device_policy_checks() {
  local iio_major blk=/dev/gyrod-probe-blk iio=/dev/gyrod-probe-iio out
  iio_major=$(inside awk '$2 == "iio" {print $1}' /proc/devices)
  inside mknod -m 0600 "$blk" b 8 0
  [[ -n "$iio_major" ]] && inside mknod -m 0600 "$iio" c "$iio_major" 0
  if out=$(probe_open "$1" /dev/null "$blk" ${iio_major:+"$iio"} 2>&1); then
    mapfile -t opened <<<"$out"
    check "the device cgroup lets gyrod open /dev/null (${opened[0]})" test "${opened[0]}" = ok
    check "and refuses a block device (${opened[1]}: DevicePolicy=closed)" test "${opened[1]}" = EPERM
    if [[ -n "$iio_major" ]]; then
      check "DeviceAllow=char-iio lets an IIO node through to its driver (major $iio_major: ${opened[2]})" \
        test "${opened[2]}" != EPERM
    else
      echo "  not proven here: DeviceAllow=char-iio (this kernel has no iio major)"
    fi
  else
    echo "  not proven here: the device cgroup (a probe could not join gyrod's cgroup: $out)"
  fi
  inside rm -f "$blk" "$iio"
}

# journal_has FIELD=VALUE TEXT: gyrod's native entries (sd_journal_sendv), by its own fields.
journal_has() {  # FIELD=VALUE TEXT: an entry with that field whose message holds TEXT
  local out
  out=$(inside journalctl -o cat --no-pager "$1" 2>/dev/null) || true
  grep -q "$2" <<<"$out"
}

# Reload by systemctl: a source added to the conffile, the process kept.
reload_checks() {
  local pid_before
  pid_before=$(prop gyrod.service MainPID)
  inside sh -c 'echo "source = sim:seed=4" >>/etc/gyrod/gyrod.conf'
  inside systemctl reload gyrod.service
  check "systemctl reload adds the new source" wait_for 15 has_samples sim-sim0-s4 10
  check "reload kept the process (same MainPID, NRestarts 0)" \
    test "$(prop gyrod.service NRestarts)/$(prop gyrod.service MainPID)" = "0/$pid_before"
}

# restart_checks DEVICE MIN_STATE_FILES: the state files are there, and after
# a restart the socket still answers and DEVICE calibrates from its prior.
restart_checks() {
  device=$1
  state_files=$(inside sh -c 'ls /var/lib/gyrod | wc -l')
  check "state files were written to /var/lib/gyrod ($state_files)" test "$state_files" -ge "$2"
  owner=$(inside stat -c '%U %a' /var/lib/gyrod)
  check "the state directory is gyrod's, 0700 (it is $owner)" test "$owner" = "gyrod 700"
  restart_s=$(date +%s)
  inside systemctl restart gyrod.service
  check "gyrod is active again after a restart" wait_for 20 is_active gyrod.service
  client_status() { as_client gyroctl status >/dev/null 2>&1; }
  check "the socket survives the restart, for group gyrod's clients too" client_status
  check "after the restart $1 calibrates again" wait_for 30 is_state "$1" calibrated
  prior_line() {
    inside journalctl -u gyrod.service --no-pager -o cat --since "@$restart_s" 2>/dev/null |
      grep -m1 "$device.*prior bias.*from [1-9][0-9]* boots"
  }
  if inside systemctl is-active --quiet systemd-journald.service; then
    check "the restarted gyrod loaded the remembered bias (journal: prior ... from N boots)" wait_for 10 quietly prior_line
    echo "  $(prior_line)"
  else
    history=$(inside python3 -c 'import json, sys; print(len(json.load(open(sys.argv[1]))["history"]))' "/var/lib/gyrod/$device.state")
    check "the state file kept its boot history ($history)" test "${history:-0}" -ge 1
  fi
}

# watchdog_checks DEVICE: a wedged gyrod (SIGSTOP) is killed by the watchdog
# and started again, and DEVICE serves again.
watchdog_checks() {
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
  check "and it serves again" wait_for 20 has_samples "$1" 50
}
