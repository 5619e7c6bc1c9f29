#!/usr/bin/env bash
# Run the test command inside a chroot of another Debian release (DOLFINx 0.5.2 on Debian 12
# "bookworm", 0.9.0 on Debian 13 "trixie"), built once with mmdebstrap and cached.
#
#   tools/debian-chroot.sh SUITE [COMMAND...]      default command: make test
#
# The chroot lives in $PWR_CHROOT_CACHE (default /var/cache/pwr-fem, outside the repo) and is
# rebuilt only when the package list below changes. The working tree is copied in fresh.
set -euo pipefail

suite=${1:?usage: tools/debian-chroot.sh SUITE [COMMAND...]}
shift
command=${*:-make test}
repo=$(cd "$(dirname "$0")/.." && pwd)
cache=${PWR_CHROOT_CACHE:-/var/cache/pwr-fem}
root=$cache/$suite
packages="$(make -s -C "$repo" packages | tr -s ' ' ','),make,mount"  # the Makefile's, make, mount (tests fill a tmpfs)
stamp="$suite $packages"

if [ "$(id -u)" != 0 ]; then
    echo "debian-chroot: needs root (mmdebstrap, chroot and mounts)" >&2
    exit 1
fi
if ! command -v mmdebstrap >/dev/null; then
    echo "installing mmdebstrap"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq mmdebstrap >/dev/null
fi
if [ ! -f "$root/.pwr-stamp" ] || [ "$(cat "$root/.pwr-stamp")" != "$stamp" ]; then
    echo "building a Debian $suite chroot in $root (about 2 GB, a few minutes)"
    rm -rf "$root"
    mkdir -p "$cache"
    mmdebstrap --quiet --variant=apt --include="$packages" "$suite" "$root" \
        http://deb.debian.org/debian
    echo "$stamp" > "$root/.pwr-stamp"
fi

# one run at a time in the chroot (its mounts are shared), each in a folder of its own
exec 9>"$cache/.lock-$suite"
flock 9
work=$root/root/pwr-fem.$$
mounted=()
cleanup() {
    rm -rf "$work"
    for ((i = ${#mounted[@]} - 1; i >= 0; i--)); do umount -l "${mounted[$i]}" 2>/dev/null || true; done
}
trap cleanup EXIT
for fs in proc sys dev; do
    if ! mountpoint -q "$root/$fs"; then
        if [ "$fs" = proc ]; then mount -t proc proc "$root/proc"; else mount --rbind "/$fs" "$root/$fs"; fi
        mounted+=("$root/$fs")
    fi
done

mkdir -p "$work"
if git -C "$repo" rev-parse --is-inside-work-tree >/dev/null 2>&1; then
    (cd "$repo" && git ls-files --cached --others --exclude-standard -z \
        | tar --null -T - -cf - 2>/dev/null) | tar -xf - -C "$work"
else
    tar -C "$repo" --exclude=./out --exclude=__pycache__ -cf - . | tar -xf - -C "$work"
fi

version=$(chroot "$root" /usr/bin/python3 -c "import dolfinx; print(dolfinx.__version__)")
echo "== Debian $suite chroot: DOLFINx $version; running: $command"
chroot "$root" /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin HOME=/root LANG=C.UTF-8 \
    OMPI_MCA_btl_tcp_if_include=lo OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 \
    /bin/bash -c "cd /root/$(basename "$work") && $command"
