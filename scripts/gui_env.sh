#!/usr/bin/env bash
# The real-window test environment: a Debian 13 (trixie) root holding Blender 4.3.2, Xvfb, xdotool and ImageMagick,
# made once with debootstrap and kept outside the clone (so every clone on the machine reuses it), because Debian 12
# packages no Blender that runs the add-on and the bpy wheel has no window.  See docs/addon.md, "The real window".
#
#   scripts/gui_env.sh                make the root if needed (5-8 minutes and about 1.5 GB the first time; a later
#                                     run only checks the stamp); the last line on stdout is `gui_env: ready ROOT` or
#                                     `gui_env: unavailable: WHY` (one line saying what it could not do), and the same
#                                     line is written to the status file the tests read (exit 0 / 1).
#   scripts/gui_env.sh --check        only check (never builds); same last line and exit code.
#   scripts/gui_env.sh run CMD ARG..  run CMD inside the root with /proc, /dev and /sys bound into it.  The binds live
#                                     in a private mount namespace (unshare) and a trap releases them, so nothing is
#                                     left mounted on the host and concurrent runs from other clones do not collide.
#
# Environment: SHADOW_GUI_ROOT (default ~/.cache/shadow-toolkit/trixie-root), SHADOW_GUI_MIRROR (default: the first
# Debian mirror this machine's apt sources name).
set -euo pipefail

CACHE=${XDG_CACHE_HOME:-$HOME/.cache}/shadow-toolkit
ROOT=${SHADOW_GUI_ROOT:-$CACHE/trixie-root}
STATUS_FILE=$ROOT.status
LOCK=$ROOT.lock
SUITE=trixie
# python3-numpy: Debian's blender only recommends it, and the add-on (like Blender's own builds) needs it
PACKAGES=(blender python3-numpy xvfb xauth libgl1-mesa-dri x11-utils xdotool imagemagick)
# the stamp says which package set the root holds; a changed list rebuilds the packages (not the base system)
WANT="$SUITE ${PACKAGES[*]}"
STAMP=$ROOT/.shadow-toolkit-ready

say() { echo "gui_env: $*" >&2; }

# finish STATUS: the one result line (stdout and the status file), exit 0 for ready, 1 otherwise
finish() {
  local line=$1
  mkdir -p "$(dirname "$STATUS_FILE")" 2>/dev/null && echo "$line" > "$STATUS_FILE" 2>/dev/null || true
  echo "$line"
  case $line in "gui_env: ready "*) exit 0 ;; *) exit 1 ;; esac
}
fail() { finish "gui_env: unavailable: $*"; }

is_ready() { [ "$(cat "$STAMP" 2>/dev/null)" = "$WANT" ] && [ -x "$ROOT/usr/bin/blender" ] && [ -x "$ROOT/usr/bin/Xvfb" ]; }

# run_in ROOT CMD...: CMD in chroot ROOT with /proc, /dev (with /dev/pts, /dev/shm) and /sys bound in, inside a
# private mount namespace; the trap unmounts them (the namespace would drop them anyway when it ends).
run_in() {
  local root=$1; shift
  unshare --mount --propagation private -- /bin/bash -c '
    set -eu
    root=$1; shift
    mounted=()
    release() { for ((i=${#mounted[@]}-1; i>=0; i--)); do umount -l "${mounted[i]}" 2>/dev/null || true; done; }
    trap release EXIT
    trap "exit 130" INT TERM
    for d in proc dev sys; do
      mkdir -p "$root/$d"
      mount --rbind "/$d" "$root/$d"; mounted+=("$root/$d")
      mount --make-rslave "$root/$d"
    done
    [ -e /etc/resolv.conf ] && cp -L /etc/resolv.conf "$root/etc/resolv.conf" 2>/dev/null || true
    chroot "$root" /usr/bin/env -i PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
      HOME=/root LANG=C.UTF-8 TERM=dumb DEBIAN_FRONTEND=noninteractive ${GUI_ENV_PASS:-} "$@"
  ' run_in "$root" "$@"
}

# the mirror this machine's apt already uses (deb822 .sources or one-line sources.list), not a security archive
pick_mirror() {
  if [ -n "${SHADOW_GUI_MIRROR:-}" ]; then echo "$SHADOW_GUI_MIRROR"; return; fi
  local m
  m=$( { cat /etc/apt/sources.list.d/*.sources 2>/dev/null | awk '/^URIs:/ {for (i=2;i<=NF;i++) print $i}';
         cat /etc/apt/sources.list /etc/apt/sources.list.d/*.list 2>/dev/null |
           awk '$1=="deb" {u=$2; if (u ~ /^\[/) u=$3; print u}'; } |
       grep -E '/debian/?$' | grep -v -- '-security' | head -n1 || true)
  echo "${m:-http://deb.debian.org/debian}"
}

case ${1:-} in
  run)
    shift
    is_ready || fail "$ROOT is not made yet (run scripts/gui_env.sh)"
    [ "$(id -u)" -eq 0 ] || fail "needs root to chroot into $ROOT"
    run_in "$ROOT" "$@"
    exit $?
    ;;
  --check)
    is_ready && finish "gui_env: ready $ROOT"
    fail "$ROOT is not made yet (run scripts/gui_env.sh)"
    ;;
  "") ;;
  *) echo "usage: scripts/gui_env.sh [--check | run CMD ARG...]" >&2; exit 2 ;;
esac

is_ready && finish "gui_env: ready $ROOT"

# --- making the root -----------------------------------------------------------------------------------------------
[ "$(uname -s)" = Linux ] || fail "needs Linux (debootstrap, chroot)"
[ "$(uname -m)" = x86_64 ] || fail "needs an x86_64 machine (found $(uname -m))"
[ "$(id -u)" -eq 0 ] || fail "needs root for debootstrap and chroot (run as root, e.g. in CI)"
for tool in unshare chroot mount flock; do command -v $tool >/dev/null || fail "needs $tool"; done
unshare --mount --propagation private -- true 2>/dev/null || fail "cannot make a private mount namespace here"
mkdir -p "$(dirname "$ROOT")" || fail "cannot create $(dirname "$ROOT")"

exec 9>"$LOCK"
flock -n 9 || { say "waiting for $LOCK (another clone is making the root)"; flock 9; }
is_ready && finish "gui_env: ready $ROOT"

if ! command -v debootstrap >/dev/null; then
  say "installing debootstrap"
  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap >/dev/null; } \
    || fail "apt-get install debootstrap failed"
fi

PART=$ROOT.partial
MIRROR=$(pick_mirror)
if [ ! -e "$ROOT/.debootstrap-done" ]; then
  if [ -e "$PART" ] && [ ! -e "$PART/.debootstrap-done" ]; then
    # a debootstrap that died half-way: never delete through a mount point
    if grep -q " $PART/" /proc/self/mounts; then fail "$PART has mounts inside it; unmount them first"; fi
    say "removing the unfinished $PART"
    rm -rf --one-file-system "$PART"
  fi
  if [ ! -e "$PART/.debootstrap-done" ]; then
    say "debootstrap $SUITE into $PART from $MIRROR (about 3 minutes)"
    debootstrap --variant=minbase "$SUITE" "$PART" "$MIRROR" > "$CACHE/debootstrap.log" 2>&1 \
      || fail "debootstrap $SUITE from $MIRROR failed (see $CACHE/debootstrap.log)"
    touch "$PART/.debootstrap-done"
  fi
  mv "$PART" "$ROOT"
fi

say "installing ${PACKAGES[*]} into $ROOT (about 1.4 GB, 3-5 minutes)"
# no services start in the root
printf '#!/bin/sh\nexit 101\n' > "$ROOT/usr/sbin/policy-rc.d"; chmod +x "$ROOT/usr/sbin/policy-rc.d"
# minbase has no /etc/mtab; Blender's file browser lists mounts through it
[ -e "$ROOT/etc/mtab" ] || ln -s ../proc/self/mounts "$ROOT/etc/mtab"
run_in "$ROOT" /bin/sh -c "apt-get update -qq && apt-get install -y -qq --no-install-recommends ${PACKAGES[*]} \
  && apt-get clean" > "$CACHE/apt.log" 2>&1 \
  || fail "apt-get install ${PACKAGES[*]} in $ROOT failed (see $CACHE/apt.log)"
version=$(run_in "$ROOT" blender --version 2>/dev/null | head -n1 || true)
case $version in Blender\ 4.*|Blender\ 5.*) ;; *) fail "blender in $ROOT does not run (blender --version said: ${version:-nothing})" ;; esac
echo "$WANT" > "$STAMP"
say "made $ROOT ($version)"
finish "gui_env: ready $ROOT"
