#!/bin/sh
# The Debian package end to end, as root (CI): build it with cpack from a built tree, lint it,
# install it with dpkg, check what it installed (programs, man pages, completion, the unit and
# its security exposure, the configuration, the sysctl drop-in), then purge it. Leaves the
# machine as it found it: the purge and net.core.rmem_max's old value come back on every exit,
# and a pickcell already installed is left alone (exit 1).
#   sh tests/package/check-package.sh BUILD_DIR
# Exit 0 when every check passed; otherwise 1, each failed check printed as "FAIL: ...".
set -u
if [ $# -ne 1 ] || [ ! -f "$1/CMakeCache.txt" ]; then
    echo "usage: $0 BUILD_DIR (a configured and built pickcell tree)" >&2
    exit 2
fi
build=$(cd "$1" && pwd)
here=$(cd "$(dirname "$0")" && pwd)
max_exposure=1.5
failures=0
installed=no
absent_before=""
work=$(mktemp -d)
sysctl_dropin=/usr/lib/sysctl.d/60-pickcell.conf
# postinst raises net.core.rmem_max (the GigE drop-in); the cleanup puts back what was there.
rmem_max_before=$(cat /proc/sys/net/core/rmem_max 2>/dev/null || true)

fail() {
    echo "FAIL: $*"
    failures=$((failures + 1))
}
pass() { echo "ok: $*"; }

cleanup() {
    if [ "$installed" = yes ]; then
        dpkg --purge pickcell >"$work/purge.log" 2>&1 || { cat "$work/purge.log"; echo "FAIL: dpkg --purge pickcell"; }
    fi
    # What --check may have created for a state directory that was not there before.
    for path in $absent_before; do rm -rf "$path"; done
    if [ -n "$rmem_max_before" ] && [ "$(cat /proc/sys/net/core/rmem_max)" != "$rmem_max_before" ]; then
        echo "$rmem_max_before" >/proc/sys/net/core/rmem_max || echo "FAIL: net.core.rmem_max not restored to $rmem_max_before"
    fi
    rm -rf "$work"
}
trap cleanup EXIT
trap 'exit 1' HUP INT TERM

if [ "$(id -u)" -ne 0 ]; then
    echo "FAIL: must run as root (dpkg -i / --purge)"
    exit 1
fi
if dpkg-query -W -f='${Status}' pickcell 2>/dev/null | grep -q 'ok installed'; then
    echo "FAIL: pickcell is already installed here; not touching it"
    exit 1
fi
for path in /etc/pickcell /lib/systemd/system/pickcelld.service "$sysctl_dropin"; do
    if [ -e "$path" ]; then
        echo "FAIL: $path exists without the package; not touching it"
        exit 1
    fi
done
for path in /var/lib/pickcell /var/lib/private/pickcell; do
    [ -e "$path" ] || [ -L "$path" ] || absent_before="$absent_before $path"
done

# 1. Build the package (cpack builds the tree first, but with one job; a built tree: no-op).
rm -f "$build"/pickcell_*.deb
if ! cmake --build "$build" -j2 >"$work/build.log" 2>&1; then
    tail -30 "$work/build.log"
    echo "FAIL: cmake --build $build"
    exit 1
fi
if ! (cd "$build" && cpack -G DEB) >"$work/cpack.log" 2>&1; then
    cat "$work/cpack.log"
    echo "FAIL: cpack -G DEB in $build"
    exit 1
fi
deb=$(ls "$build"/pickcell_*.deb)
pass "cpack: $(basename "$deb")"

# 2. lintian: no error or warning (overrides carry their reason in the package).
if lintian --fail-on error,warning --display-info "$deb" >"$work/lintian.log" 2>&1; then
    pass "lintian $(lintian --version | cut -d' ' -f2): no error or warning, $(grep -c '^I:' "$work/lintian.log") info tag(s)"
else
    fail "lintian (run 'lintian -i $deb' for the explanations):"
fi
grep -v 'running with root privileges' "$work/lintian.log"

# 3. Install it; from the kernel's default net.core.rmem_max, so that postinst must raise it.
if [ -n "$rmem_max_before" ] && [ -w /proc/sys/net/core/rmem_max ]; then
    echo 212992 >/proc/sys/net/core/rmem_max
fi
installed=yes  # from here on the trap purges, also when dpkg -i fails or is interrupted
if dpkg -i "$deb" >"$work/dpkg.log" 2>&1; then
    pass "dpkg -i"
else
    cat "$work/dpkg.log"
    fail "dpkg -i $deb"
    exit 1
fi

# 4. What it installed.
conffiles=$(dpkg-query -W -f='${Conffiles}\n' pickcell | awk 'NF {print $1}' | sort | tr '\n' ' ')
expected="/etc/pickcell/flange-board.yaml /etc/pickcell/pickcelld.yaml /etc/pickcell/sim-calibration.yaml /etc/pickcell/work-target.yaml "
if [ "$conffiles" = "$expected" ]; then pass "conffiles: $conffiles"; else fail "conffiles: '$conffiles'"; fi
if grep -q '^state_directory: /var/lib/pickcell$' /etc/pickcell/pickcelld.yaml; then
    pass "/etc/pickcell/pickcelld.yaml: state_directory /var/lib/pickcell"
else
    fail "/etc/pickcell/pickcelld.yaml does not set state_directory: /var/lib/pickcell"
fi
for program in pickcell pickcelld pickcell-sim-plc pickcell-camera-probe pickcell-synth; do
    [ -x "/usr/bin/$program" ] || { fail "/usr/bin/$program missing"; continue; }
    "/usr/bin/$program" --help >/dev/null 2>&1 || fail "$program --help exits non-zero"
    version=$("/usr/bin/$program" --version 2>/dev/null)
    [ "$version" = "$program $(dpkg-query -W -f='${Version}' pickcell | sed 's/-[^-]*$//')" ] \
        || fail "$program --version says '$version'"
    page=/usr/share/man/man1/$program.1.gz
    if [ -f "$page" ] && man -l "$page" 2>"$work/man.err" | grep -q "$program"; then
        [ -s "$work/man.err" ] && fail "man $program: $(cat "$work/man.err")"
    else
        fail "man page $page missing or empty"
    fi
    [ -f "/usr/share/bash-completion/completions/$program" ] || fail "no bash completion for $program"
done
for doc in README.md copyright changelog.Debian.gz; do
    [ -f "/usr/share/doc/pickcell/$doc" ] || fail "/usr/share/doc/pickcell/$doc missing"
done
[ -f /usr/share/pickcell/config/real-cell.example.yaml ] || fail "examples missing in /usr/share/pickcell/config"
pass "programs, --help/--version, man pages, completion files, docs checked"

# 5. The installed configuration and unit.
if pickcelld --check --config /etc/pickcell/pickcelld.yaml >"$work/check.log" 2>&1; then
    pass "pickcelld --check --config /etc/pickcell/pickcelld.yaml"
else
    cat "$work/check.log"
    fail "pickcelld --check --config /etc/pickcell/pickcelld.yaml"
fi
unit=$(dpkg -L pickcell | grep '/systemd/system/pickcelld.service$')
[ "$unit" = /lib/systemd/system/pickcelld.service ] || fail "unit installed as '$unit'"
grep -q '^ExecStart=/usr/bin/pickcelld --config /etc/pickcell/pickcelld.yaml$' "$unit" \
    || fail "$unit: ExecStart is not /usr/bin/pickcelld"
if systemd-analyze verify --man=yes "$unit" >"$work/verify.log" 2>&1 && ! grep -q . "$work/verify.log"; then
    pass "systemd-analyze verify $unit (with its man: documentation)"
else
    cat "$work/verify.log"
    fail "systemd-analyze verify $unit"
fi
systemd-analyze security --offline=yes "$unit" >"$work/security.log" 2>&1
exposure=$(sed -n 's/.*Overall exposure level for pickcelld.service: \([0-9.]*\).*/\1/p' "$work/security.log")
if [ -z "$exposure" ]; then
    cat "$work/security.log"
    fail "systemd-analyze security --offline=yes computed no exposure"
elif awk -v e="$exposure" -v m="$max_exposure" 'BEGIN { exit !(e <= m) }'; then
    pass "systemd-analyze security --offline=yes: exposure $exposure (<= $max_exposure)"
else
    grep '✗' "$work/security.log"
    fail "systemd-analyze security: exposure $exposure > $max_exposure"
fi
[ -f /lib/udev/rules.d/70-pickcell-usb3vision.rules ] || fail "udev rule not in /lib/udev/rules.d"

# 6. The sysctl drop-in for GigE receive buffers: the package's file in /usr/lib (an admin
# overrides it in /etc/sysctl.d, so it is no conffile), applied by postinst where /proc/sys is
# writable.
dropin_value=$(sed -n 's/^net\.core\.rmem_max *= *\([0-9]*\)$/\1/p' "$sysctl_dropin" 2>/dev/null)
if ! dpkg -L pickcell | grep -qx "$sysctl_dropin"; then
    fail "$sysctl_dropin is not in the package"
elif dpkg -L pickcell | grep -q '^/etc/sysctl\.d/'; then
    fail "the package installs into /etc/sysctl.d (an admin's place)"
elif [ -z "$dropin_value" ]; then
    fail "$sysctl_dropin sets no net.core.rmem_max"
elif ! grep -q '^#' "$sysctl_dropin"; then
    fail "$sysctl_dropin has no comment saying why"
else
    pass "$sysctl_dropin: net.core.rmem_max = $dropin_value"
fi
rmem_max_now=$(cat /proc/sys/net/core/rmem_max 2>/dev/null || echo 0)
if [ -n "$dropin_value" ] && [ "$rmem_max_now" = "$dropin_value" ]; then
    pass "postinst applied it: net.core.rmem_max = $rmem_max_now"
elif [ -w /proc/sys/net/core/rmem_max ] && [ ! -e /etc/sysctl.d/60-pickcell.conf ]; then
    fail "postinst did not apply $sysctl_dropin: net.core.rmem_max = $rmem_max_now"
else
    echo "skip: net.core.rmem_max not applied ($rmem_max_now; /proc/sys read-only or overridden in /etc)"
fi

# 7. bash completion, through bash-completion itself.
if [ -f /usr/share/bash-completion/bash_completion ]; then
    if bash "$here/completion-check.bash" >"$work/completion.log" 2>&1; then
        pass "bash completion: $(tr '\n' ' ' <"$work/completion.log")"
    else
        cat "$work/completion.log"
        fail "bash completion"
    fi
else
    echo "skip: bash completion (bash-completion not installed)"
fi

# 8. Purge, and nothing of it left.
dpkg --purge pickcell >"$work/purge.log" 2>&1 || { cat "$work/purge.log"; fail "dpkg --purge pickcell"; }
installed=no
for path in /etc/pickcell /usr/bin/pickcelld /lib/systemd/system/pickcelld.service /usr/share/doc/pickcell "$sysctl_dropin"; do
    [ -e "$path" ] && fail "$path left after dpkg --purge"
done
pass "dpkg --purge pickcell"

if [ "$failures" -ne 0 ]; then
    echo "check-package: $failures check(s) failed"
    exit 1
fi
echo "check-package: all checks passed"
