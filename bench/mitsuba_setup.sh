#!/usr/bin/env bash
# A Python environment with Mitsuba 3 (PyPI) for bench/mitsuba_compare.py, in build/mitsuba-venv:
# its LLVM variants need a libLLVM newer than Debian 12's default, so Debian's libllvm19 package
# is unpacked beside it (dpkg-deb -x, nothing installed system-wide); mitsuba_compare.py points
# DRJIT_LIBLLVM_PATH at it.
# Usage: bench/mitsuba_setup.sh   (needs network access to PyPI and the Debian mirror)
set -euo pipefail
venv=${MITSUBA_VENV:-build/mitsuba-venv}
python3 -m venv "$venv"
"$venv/bin/pip" install -q --upgrade pip
"$venv/bin/pip" install -q "mitsuba>=3.5" numpy
if [ ! -e "$venv/llvm/usr/lib/x86_64-linux-gnu/libLLVM-19.so" ]; then
  tmp=$(mktemp -d)
  (cd "$tmp" && apt-get download libllvm19)
  dpkg-deb -x "$tmp"/libllvm19_*.deb "$venv/llvm"
  rm -rf "$tmp"
fi
echo "mitsuba: $("$venv/bin/python" -c 'import mitsuba; print(mitsuba.__version__)') in $venv"
