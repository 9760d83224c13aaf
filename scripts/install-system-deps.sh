#!/usr/bin/env bash
# Debian packages the test suite needs: Chromium (studio end-to-end test), a threaded OpenBLAS and Mesa EGL;
# SuiteSparse headers (and a C compiler) for the optional CHOLMOD backend (scikit-sparse builds from source).
# Installs only what is missing; does nothing (with a note) where apt-get or root is not available.
# With --render (make demo) only what offscreen rendering needs.
set -u
need=()
if [ "${1:-}" != "--render" ]; then
  [ -x /usr/bin/chromium ] || need+=(chromium)
  dpkg -s libopenblas0-pthread >/dev/null 2>&1 || need+=(libopenblas0-pthread)
fi
# CHOLMOD: the Makefile then installs the `cholmod` extra (best effort; meshseq falls back to cholespy without it)
dpkg -s libsuitesparse-dev >/dev/null 2>&1 || need+=(libsuitesparse-dev)
command -v gcc >/dev/null 2>&1 || need+=(gcc)
# offscreen rendering (meshseq render): VTK draws through Mesa's EGL software renderer without a display
for pkg in libegl1 libegl-mesa0 libgl1-mesa-dri; do dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg"); done
[ ${#need[@]} -eq 0 ] && exit 0
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then
  echo "note: cannot install ${need[*]} (needs root and apt-get); the tests that need them will skip" >&2
  exit 0
fi
echo "installing Debian packages: ${need[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq >/dev/null 2>&1 || true
apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null 2>&1 \
  || echo "note: apt-get install ${need[*]} failed; the tests that need them will skip" >&2
exit 0
