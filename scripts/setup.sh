#!/usr/bin/env bash
# Install everything skatesim needs, then run the command given after it (if any)
# with that environment's programs first on PATH:
#
#     bash scripts/setup.sh [COMMAND [ARGS...]]
#
# - the Debian libraries MuJoCo's offscreen renderer needs (EGL / OSMesa) and, on
#   a stock system Python, python3-venv (installed when run as root);
# - the Python environment: the active virtual environment if there is one,
#   otherwise `.venv` in the checkout, created with `python3 -m venv` (Debian's
#   system Python refuses pip installs outside one, PEP 668);
# - into it: the CPU build of torch first (so no dependency pulls a CUDA build),
#   then this project, editable, with its test extras;
# - then MuJoCo Warp's CPU kernels are compiled once (cached in ~/.cache/warp).
# COMMAND runs from the directory setup.sh was called from.
set -euo pipefail
caller_dir="$PWD"
cd "$(dirname "$0")/.."
root="$PWD"

if [ -n "${VIRTUAL_ENV:-}" ]; then
  env_dir="$VIRTUAL_ENV"
  py="$VIRTUAL_ENV/bin/python"
else
  env_dir="$root/.venv"
  py="$env_dir/bin/python"
fi

need=()
for pkg in libegl1 libgl1 libgles2 libosmesa6; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [ ! -x "$py" ] && ! python3 -c "import ensurepip" >/dev/null 2>&1; then
  need+=(python3-venv)
fi
if [ "${#need[@]}" -gt 0 ]; then
  if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}" >/dev/null
  else
    echo "setup: missing system packages ${need[*]}; install them as root (apt-get install ${need[*]})" >&2
  fi
fi

if [ ! -x "$py" ]; then
  command -v python3 >/dev/null 2>&1 || { echo "setup: python3 not found (Python >= 3.11 is needed)" >&2; exit 1; }
  echo "setup: creating the virtual environment $env_dir" >&2
  python3 -m venv "$env_dir"
fi
# torch first, pinned: a bare torch requirement would pull a multi-GB CUDA build. A local
# folder of wheels (PIP_FIND_LINKS, or /opt/wheels where the machine keeps its CPU build) is
# searched too, so a clean environment (env -i, a fresh HOME without pip's user config)
# still finds the CPU wheel: 2.13.0+cpu outranks PyPI's 2.13.0.
links=()
for d in ${PIP_FIND_LINKS:-} /opt/wheels; do
  [ -d "$d" ] && links+=(--find-links "$d")
done
"$py" -m pip install -q --disable-pip-version-check "${links[@]}" "torch==2.13.0"
"$py" -c "import torch; b = torch.__version__; print(f'setup: torch {b}' + ('' if '+cpu' in b else
  ' (not the CPU build: no CPU wheel was reachable; it works, at the size of a CUDA install)'))" >&2
"$py" -m pip install -q --disable-pip-version-check -e ".[test]"
# compile MuJoCo Warp's CPU kernels once (3.4 minutes cold on 2 cores, 30 s when cached in
# $WARP_CACHE_PATH or ~/.cache/warp), so the tests load them instead of compiling
"$py" -m skatesim.cli warp-warmup --device cpu >/dev/null

if [ "$#" -gt 0 ]; then
  cd "$caller_dir"
  export VIRTUAL_ENV="$env_dir"
  export PATH="$env_dir/bin:$PATH"
  exec "$@"
fi
