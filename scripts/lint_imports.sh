#!/usr/bin/env bash
# The layers of ARCHITECTURE.md, checked by import-linter (contracts in pyproject.toml) on a
# plain install: the editable install maps backends/, robots/, terrain/ and train/ into
# skatesim through a finder that the import graph builder (grimp) does not follow. The
# install is built from a copy of the checkout's files, so no stale build/ folder leaks in.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
mkdir "$tmp/src"
(cd "$root" && git ls-files -z --cached --others --exclude-standard | xargs -0 cp --parents -t "$tmp/src" 2>/dev/null || true)
python -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation --target "$tmp/site" "$tmp/src" \
  2> >(grep -v "^WARNING: Location" >&2)
cd "$tmp"
PYTHONPATH="$tmp/site" lint-imports --no-cache "$root/pyproject.toml"
