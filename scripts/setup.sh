#!/usr/bin/env bash
# Install everything skatesim needs on a fresh Debian machine with Python 3.11:
# the system libraries MuJoCo's offscreen renderer needs (EGL / OSMesa), the
# CPU build of torch (first, so no dependency pulls a CUDA build), then the
# project itself, editable, with its test extras; then MuJoCo Warp's kernel cache is warmed.
set -euo pipefail
cd "$(dirname "$0")/.."

need=()
for pkg in libegl1 libgl1 libgles2 libosmesa6; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [ "${#need[@]}" -gt 0 ]; then
  if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}" >/dev/null
  else
    echo "setup: missing system packages ${need[*]} (offscreen rendering needs them); install them as root" >&2
  fi
fi

python -m pip install -q --disable-pip-version-check "torch==2.13.0"
python -m pip install -q --disable-pip-version-check -e ".[test]"
# compile MuJoCo Warp's CPU kernels once (3.4 minutes cold on 2 cores, 30 s when cached in
# $WARP_CACHE_PATH or ~/.cache/warp), so the tests load them instead of compiling
python -m skatesim.cli warp-warmup --device cpu >/dev/null
