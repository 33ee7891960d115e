#!/usr/bin/env bash
# deploy_test.sh SOURCE_DIR: magcal's Debian packages on a fresh Debian 12 root booted with a real
# systemd as PID 1 (systemd-nspawn --boot), checked the way an operator meets them.
#
#  1. A minbase bookworm root from Debian's archive (debootstrap), cached in $MAGCAL_DEPLOY_CACHE
#     (default /var/cache/magcal-deploy) and rebuilt only when missing. Every run boots it with
#     --volatile=overlay, so the cache never changes; downloaded .debs are kept in the cache too.
#  2. The packages from tools/package.sh (its build directory is reused), or the .deb files in
#     $MAGCAL_DEPLOY_DEBS, installed with `apt-get install ./x.deb` so apt resolves dependencies.
#  3. Checks (each prints PASS or FAIL; the test fails if any failed, after running them all):
#     install (enabled, not started, users, groups, conffiles, udev, tmpfiles), the flight
#     configuration failing cleanly without hardware, magcal doctor, the simulation configuration
#     under systemd (user, hardening, Type=notify, watchdog), magcal echo, reload, stop with state
#     persisted, a ground simulator's program built against the installed libmagcal-dev
#     (find_package and pkg-config, evaluating the field), purge.
# The container has its own network namespace (--private-network: loopback only), so its DDS
# traffic never reaches other tests on this machine.
# Exit 0 all passed, 1 a check failed, 77 skipped (the reason is printed: no root, no
# debootstrap/systemd-nspawn, no overlayfs).
set -uo pipefail
src=$(cd "${1:?usage: deploy_test.sh SOURCE_DIR}" && pwd)
cache=${MAGCAL_DEPLOY_CACHE:-/var/cache/magcal-deploy}
base=$cache/bookworm-minbase
t0=$(date +%s)

skip() { echo "SKIP: $*"; exit 77; }
[ "$(id -u)" -eq 0 ] || skip "needs root (debootstrap, systemd-nspawn)"
for tool in debootstrap systemd-nspawn nsenter; do
  command -v $tool >/dev/null || skip "$tool not installed (tools/install-deps.sh: debootstrap systemd-container util-linux)"
done
grep -qw overlay /proc/filesystems || skip "no overlayfs in this kernel (needed by --volatile=overlay)"

failures=0
check() {  # check "what" command...
  local what=$1; shift
  if "$@"; then echo "PASS: $what"; else echo "FAIL: $what"; failures=$((failures + 1)); fi
}
elapsed() { echo "[$(( $(date +%s) - t0 )) s] $*"; }

# ---- 1. the cached root
mirror=$(sed -n 's/^URIs: *\([^ ]*debian\)$/\1/p' /etc/apt/sources.list.d/*.sources 2>/dev/null | head -1)
[ -n "$mirror" ] || mirror=$(awk '$1=="deb" && $3=="bookworm" {print $2; exit}' /etc/apt/sources.list 2>/dev/null)
[ -n "$mirror" ] || mirror=http://deb.debian.org/debian
if [ ! -x "$base/usr/lib/systemd/systemd" ]; then
  elapsed "building $base from $mirror (debootstrap, once)"
  rm -rf "$base.tmp"
  mkdir -p "$cache"
  debootstrap --variant=minbase --include=systemd,systemd-sysv,dbus bookworm "$base.tmp" "$mirror" \
    > "$cache/debootstrap.log" 2>&1 || { tail -20 "$cache/debootstrap.log"; echo "FAIL: debootstrap"; exit 1; }
  mv "$base.tmp" "$base"
fi
elapsed "root: $base"

# ---- 2. the packages
if [ -n "${MAGCAL_DEPLOY_DEBS:-}" ]; then
  debdir=$(cd "$MAGCAL_DEPLOY_DEBS" && pwd)
else
  debdir=$src/build/debs
  elapsed "tools/package.sh (reuses build/package)"
  "$src/tools/package.sh" --out "$debdir" > "$cache/package.out" 2> "$cache/package.log" \
    || { tail -30 "$cache/package.log"; echo "FAIL: tools/package.sh"; exit 1; }
fi
debs=$(cd "$debdir" && ls magcald_*.deb magcal-tools_*.deb magcal-data_*.deb libmagcal-dev_*.deb 2>/dev/null)
[ "$(wc -w <<<"$debs")" -eq 4 ] || { echo "FAIL: expected 4 .deb files in $debdir, found: $debs"; exit 1; }
elapsed "packages: $(echo $debs)"

# ---- the dependencies' .debs, fetched with the host's network into the cached archive
# directory (the booted container has none: --private-network)
mkdir -p "$cache/apt-archives/partial"
files=$(for d in $debs; do printf ' ./magcal-debs/%s' "$d"; done)
# What a ground simulator's developer adds to build against libmagcal-dev.
consumer_tools="g++ cmake make pkg-config"
if ! systemd-nspawn --register=no --keep-unit -q -D "$base" --volatile=overlay \
     --bind-ro="$debdir":/magcal-debs --bind="$cache/apt-archives":/var/cache/apt/archives \
     sh -c "cd / && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --download-only --no-install-recommends $files $consumer_tools" \
     > "$cache/apt-download.log" 2>&1; then
  tail -20 "$cache/apt-download.log"; echo "FAIL: downloading the dependencies"; exit 1
fi
elapsed "dependencies in $cache/apt-archives ($(ls "$cache/apt-archives" | grep -c '\.deb$') .deb)"

# ---- boot
log=$(mktemp /tmp/magcal-deploy-nspawn.XXXXXX.log)
systemd-nspawn --register=no --keep-unit -q -D "$base" --volatile=overlay --private-network \
  --bind-ro="$debdir":/magcal-debs --bind="$cache/apt-archives":/var/cache/apt/archives \
  --bind-ro="$src/tests/integration/consumer/project":/magcal-consumer \
  --boot > "$log" 2>&1 &
nspawn=$!
cleanup() {
  if kill -0 $nspawn 2>/dev/null; then
    kill -TERM $nspawn 2>/dev/null
    for _ in $(seq 1 30); do kill -0 $nspawn 2>/dev/null || break; sleep 1; done
    kill -KILL $nspawn 2>/dev/null
  fi
  rm -f "$log"
}
trap cleanup EXIT
pid1=
for _ in $(seq 1 60); do
  pid1=$(pgrep -P $nspawn -x systemd | head -1)
  [ -n "$pid1" ] && break
  kill -0 $nspawn 2>/dev/null || break
  sleep 0.5
done
[ -n "$pid1" ] || { cat "$log"; echo "FAIL: the container did not start"; exit 1; }
ct() { nsenter -t "$pid1" -a env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin LANG=C.UTF-8 "$@"; }
state=
for _ in $(seq 1 120); do
  state=$(ct systemctl is-system-running 2>/dev/null)
  case $state in running|degraded) break ;; esac
  sleep 0.5
done
case $state in running|degraded) ;; *) cat "$log"; echo "FAIL: boot reached '$state'"; exit 1 ;; esac
elapsed "booted ($state), PID 1 = $pid1"

# ---- 3a. install
if ct sh -c "cd / && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $files" \
     > "$cache/apt-install.log" 2>&1; then
  echo "PASS: apt-get install ./*.deb (dependencies resolved by apt)"
else
  tail -30 "$cache/apt-install.log"; echo "FAIL: apt-get install"; exit 1
fi
elapsed "installed"
unit_prop() { ct systemctl show magcald.service -p "$1" --value; }
check "magcald.service enabled" test "$(ct systemctl is-enabled magcald.service)" = enabled
check "magcald.service not started on install" test "$(ct systemctl is-active magcald.service)" = inactive
check "iox-roudi.service shipped disabled" test "$(ct systemctl is-enabled iox-roudi.service)" = disabled
groups=$(ct id -nG magcald 2>&1)
in_groups() { for g in spi gpio iceoryx; do grep -qw "$g" <<<"$groups" || return 1; done; }
check "id -nG magcald = '$groups' has spi gpio iceoryx" in_groups
check "/var/lib/magcald owned by magcald, 0750" \
  test "$(ct stat -c '%U %a' /var/lib/magcald)" = "magcald 750"
conffiles=$(ct dpkg-query -W -f='${Conffiles}' magcald)
for f in magcald.toml magcald-sim.toml cyclonedds.xml sec/governance.xml; do
  check "conffile /etc/magcald/$f" grep -q "/etc/magcald/$f " <<<"$conffiles"
done
check "udev rules installed" ct test -f /lib/udev/rules.d/60-magcald.rules
check "no /usr/etc" ct test ! -e /usr/etc
check "flight configuration shipped (driver = \"rm3100\")" \
  ct grep -q '^driver = "rm3100"' /etc/magcald/magcald.toml
check "man pages installed" ct test -f /usr/share/man/man1/magcal.1.gz -a -f /usr/share/man/man8/magcald.8.gz
version=$(ct magcal --version 2>&1)
check "magcal --version: '$version'" grep -q '^magcal [0-9]' <<<"$version"

# ---- 3a'. a ground simulator's program against the installed libmagcal-dev: the CMake package
# and the .pc file, each compiling, linking and evaluating WMM2025 at a NOAA test point with the
# installed data (tests/integration/consumer/project; the suite's consumer_find_package runs the
# same program against a staged install)
if ct sh -c "DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $consumer_tools" \
     > "$cache/apt-consumer.log" 2>&1; then
  consumer=$(ct sh -c 'set -e; rm -rf /tmp/consumer; cmake -S /magcal-consumer -B /tmp/consumer \
                 -DCMAKE_BUILD_TYPE=Release >/tmp/consumer.log 2>&1 && cmake --build /tmp/consumer \
                 >>/tmp/consumer.log 2>&1 && /tmp/consumer/consumer /usr/share/magcal/wmm' 2>&1)
  consumer_rc=$?
  [ $consumer_rc -eq 0 ] || ct tail -20 /tmp/consumer.log
  check "consumer, find_package(magcal CONFIG): $consumer" test $consumer_rc -eq 0
  consumer_pc=$(ct sh -c 'set -e; c++ -O1 -o /tmp/consumer-pc /magcal-consumer/main.cpp \
                    $(pkg-config --cflags --libs magcal) && /tmp/consumer-pc /usr/share/magcal/wmm' 2>&1)
  check "consumer, pkg-config magcal: $consumer_pc" test $? -eq 0
else
  tail -20 "$cache/apt-consumer.log"
  check "installing $consumer_tools in the container" false
fi
elapsed "consumer built"

# ---- 3b. the flight configuration without hardware
ct systemctl start magcald.service > /dev/null 2>&1
start_rc=$?
check "systemctl start magcald (flight, no spidev) fails (rc $start_rc)" test $start_rc -ne 0
for _ in $(seq 1 40); do  # a daemon that is restarted lands in failed after StartLimitBurst
  [ "$(ct systemctl is-active magcald.service)" = failed ] && break
  sleep 0.5
done
sleep 2
check "unit is failed" test "$(ct systemctl is-active magcald.service)" = failed
restarts=$(unit_prop NRestarts); status=$(unit_prop ExecMainStatus)
check "not restarted (NRestarts=$restarts; RestartPreventExitStatus needs exit 69, got $status)" \
  test "$restarts" = 0
check "exit status 69 (hardware absent; got $status)" test "$status" = 69
journal=$(ct journalctl -b -u magcald.service -o cat --no-pager 2>&1)
echo "journal (flight):"; sed 's/^/    /' <<<"$journal" | tail -12
check "the failure names /dev/spidev0.0" grep -q '/dev/spidev0.0' <<<"$journal"

doctor=$(ct magcal doctor 2>&1); doctor_rc=$?
echo "magcal doctor (flight configuration, rc $doctor_rc):"; sed 's/^/    /' <<<"$doctor"
check "doctor exits 1" test $doctor_rc -eq 1
check "doctor: spi device fail" grep -q '^fail spi device: /dev/spidev0.0 does not exist' <<<"$doctor"
check "doctor: gpio device fail" grep -q '^fail gpio device: /dev/gpiochip0 does not exist' <<<"$doctor"
others=$(grep -E '^(fail|warn)' <<<"$doctor" | grep -vE '^fail (spi|gpio) device:')
no_other_fail() { ! grep -q '^fail' <<<"$others"; }
check "doctor: nothing else fails" no_other_fail
for name in "user" "state dir" "field model" "dds domain" "roudi" "rlimit rtprio" "rlimit memlock" "data source"; do
  check "doctor: $name ok" grep -q "^ok   $name:" <<<"$doctor"
done
# Expected warnings here: the leap-second table ends 2027-01-01 (liberfa 2.0), and the container
# has only loopback (--private-network).
[ -z "$others" ] || { echo "doctor warnings:"; sed 's/^/    /' <<<"$others"; }

# ---- 3c. the simulation configuration, the documented way (/etc/default/magcald)
ct sh -c 'echo MAGCALD_CONFIG=/etc/magcald/magcald-sim.toml > /etc/default/magcald'
# Test environment only: DDS on loopback with unicast discovery (no multicast on lo).
lo_xml='<CycloneDDS><Domain id="any"><General><Interfaces><NetworkInterface name="lo"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>30</MaxAutoParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers></Discovery><Tracing><Verbosity>severe</Verbosity><OutputFile>stderr</OutputFile></Tracing></Domain></CycloneDDS>'
ct sh -c "mkdir -p /etc/systemd/system/magcald.service.d && echo '$lo_xml' > /etc/magcal-test-lo.xml && printf '[Service]\nEnvironment=CYCLONEDDS_URI=file:///etc/magcal-test-lo.xml\n' > /etc/systemd/system/magcald.service.d/test-loopback.conf && systemctl daemon-reload && systemctl reset-failed magcald.service"
ct systemctl start magcald.service > /dev/null 2>&1
check "systemctl start magcald (simulation) succeeds (returns after READY=1)" test $? -eq 0
sleep 5
check "unit is active after 5 s (watchdog fed)" test "$(ct systemctl is-active magcald.service)" = active
check "Type=notify" test "$(unit_prop Type)" = notify
check "WatchdogUSec=2s" test "$(unit_prop WatchdogUSec)" = 2s
check "NRestarts=0" test "$(unit_prop NRestarts)" = 0
mainpid=$(unit_prop MainPID)
pstatus=$(ct cat /proc/$mainpid/status 2>/dev/null)
uid=$(ct id -u magcald)
check "runs as magcald (uid $uid)" grep -qE "^Uid:\s+$uid\s" <<<"$pstatus"
check "NoNewPrivs" grep -qE '^NoNewPrivs:\s+1' <<<"$pstatus"
check "seccomp filter (SystemCallFilter)" grep -qE '^Seccomp:\s+2' <<<"$pstatus"
check "no capabilities" grep -qE '^CapEff:\s+0+$' <<<"$pstatus"
for p in ProtectSystem=strict ProtectHome=yes NoNewPrivileges=yes DevicePolicy=closed \
         RestrictSUIDSGID=yes MemoryDenyWriteExecute=yes LimitRTPRIO=60 LimitMEMLOCK=infinity; do
  check "unit $p" test "$(unit_prop "${p%%=*}")" = "${p#*=}"
done
echo_out=$(ct timeout 30 magcal echo magcal/calibrated --count 5 --timeout 20 \
             --dds-config file:///etc/magcal-test-lo.xml 2>&1)
echo_rc=$?
echo "magcal echo magcal/calibrated --count 5 (rc $echo_rc):"; sed 's/^/    /' <<<"$echo_out" | head -8
check "magcal echo receives samples" test $echo_rc -eq 0
check "echo shows the samples flagged simulated" grep -qi 'simulated' <<<"$echo_out"

# reload: change a reloadable key, SIGHUP, the daemon says it re-read it
ct sed -i 's/^level = "info"/level = "debug"/' /etc/magcald/magcald-sim.toml
pid_before=$(unit_prop MainPID)
ct systemctl reload magcald.service
check "systemctl reload succeeds" test $? -eq 0
sleep 2
check "same process after reload" test "$(unit_prop MainPID)" = "$pid_before"
check "still active after reload" test "$(ct systemctl is-active magcald.service)" = active
journal=$(ct journalctl -b -u magcald.service -o cat --no-pager 2>&1)
check "journal: the configuration was re-read" grep -qE 'reloaded: [1-9]' <<<"$journal"

ct systemctl stop magcald.service
check "systemctl stop succeeds" test $? -eq 0
check "stopped clean (inactive, Result=success)" \
  test "$(ct systemctl is-active magcald.service)/$(unit_prop Result)" = inactive/success
state_files=$(ct find /var/lib/magcald -type f -printf '%u %p\n' 2>&1)
echo "state: $(echo $state_files)"
check "state persisted in /var/lib/magcald, owned by magcald" grep -q '^magcald /var/lib/magcald/' <<<"$state_files"

# ---- 3d. purge
ct sh -c 'DEBIAN_FRONTEND=noninteractive apt-get purge -y -q magcald magcal-tools magcal-data libmagcal-dev' \
  > "$cache/apt-purge.log" 2>&1
check "apt-get purge succeeds" test $? -eq 0
ct systemctl daemon-reload
for f in /usr/bin/magcald /usr/bin/magcal /etc/magcald /lib/systemd/system/magcald.service \
         /usr/share/magcal /usr/include/magcal /var/lib/magcald /lib/udev/rules.d/60-magcald.rules; do
  check "purged: $f" ct test ! -e "$f"
done
# A unit that failed before stays listed as "not-found failed" until reset-failed; none may be
# active, activating or running, and its file must be gone (not-found).
units=$(ct systemctl list-units --all --no-legend --plain 'magcald*' 2>&1)
none_running() { ! grep -qE '\s(active|activating|reloading|running)(\s|$)' <<<"$units"; }
check "no magcald unit running after purge ('$units')" none_running
check "magcald.service has no unit file after purge" \
  test "$(ct systemctl show magcald.service -p LoadState --value)" = not-found

elapsed "done: $failures check(s) failed"
[ $failures -eq 0 ] || exit 1
