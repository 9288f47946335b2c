#!/usr/bin/env bash
# Idempotent set-up: Debian packages Blender's bpy wheel needs for a headless GPU context
# (Mesa EGL/GL and the X libraries it links against), Python 3.11, and .venv with
# requirements.txt (with `lts`: also .venv-4.2 and .venv-4.5, see the end).  Fast when everything
# is already there (checks, then returns).
set -euo pipefail
cd "$(dirname "$0")/.."

DEB_PACKAGES=(libegl1 libegl-mesa0 libgl1-mesa-dri libglx-mesa0 libx11-6 libxi6 libxkbcommon0 libsm6
              libxrender1 libxfixes3 libxext6 libxxf86vm1 libgomp1)
missing=()
if command -v dpkg-query >/dev/null 2>&1; then
  for p in "${DEB_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
fi
find_python() {
  for c in python3.11 "$HOME/.pyenv/versions/3.11"*/bin/python3.11 /usr/bin/python3.11; do
    if command -v "$c" >/dev/null 2>&1 && "$c" -c 'import sys, venv; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
      command -v "$c"; return 0
    fi
  done
  return 1
}
PY=$(find_python || true)
if [ -z "$PY" ]; then missing+=(python3.11 python3.11-venv); fi
if [ ${#missing[@]} -gt 0 ]; then
  echo "bootstrap: installing Debian packages: ${missing[*]}" >&2
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
  PY=${PY:-$(find_python)}
fi

# make_venv DIR REQUIREMENTS: DIR is a Python 3.11 venv holding REQUIREMENTS (a stamp file remembers
# which; nothing is installed when it matches).
make_venv() {
  local dir=$1 req=$2 stamp want
  stamp=$dir/.requirements.sha256
  want=$(sha256sum "$req" | cut -d' ' -f1)
  if [ ! -x "$dir/bin/python" ] || ! "$dir/bin/python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
    echo "bootstrap: creating $dir with $PY" >&2
    rm -rf "$dir"
    "$PY" -m venv "$dir"
  fi
  if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
    echo "bootstrap: installing $req into $dir (bpy is about 820 MB the first time)" >&2
    "$dir/bin/python" -m pip install -q --disable-pip-version-check -r "$req"
    echo "$want" > "$stamp"
  fi
}

# .venv: the project's environment (Blender 5.0).  `bootstrap.sh lts` also makes .venv-4.2 and
# .venv-4.5 (Blender 4.2 LTS and 4.5 LTS, requirements-4.X.txt) for the version matrix.
make_venv .venv requirements.txt
if [ "${1:-}" = "lts" ]; then
  for v in 4.2 4.5; do make_venv ".venv-$v" "requirements-$v.txt"; done
fi
