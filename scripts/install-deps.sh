#!/usr/bin/env bash
# Installs the Debian 12 packages Pyroclast builds with, only those missing.
# openimageio-tools is needed at configure time: the OpenImageIO CMake package refers to its
# programs (iconvert, oiiotool). chromium is the browser the tests of `pyroclast serve` drive
# (Playwright's own download is not reachable everywhere). Uses sudo when not root. Safe to run again: it does nothing when all are present.
set -euo pipefail

packages=(
  g++ cmake ninja-build pkg-config make
  libopenimageio-dev openimageio-tools libopenvdb-dev libboost-iostreams-dev libtbb-dev
  libtomlplusplus-dev libcli11-dev libgtest-dev libbenchmark-dev libhwy-dev libopencolorio-dev
  python3-imath python3-dev python3-venv
  chromium
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
[ ${#missing[@]} -eq 0 ] && exit 0

if [ "$(id -u)" -eq 0 ]; then
  sudo=()
elif command -v sudo >/dev/null 2>&1; then
  sudo=(sudo)
else
  echo "install-deps: missing packages ${missing[*]}, and not root and no sudo to install them" >&2
  exit 1
fi

echo "install-deps: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
"${sudo[@]}" apt-get update -qq
"${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
