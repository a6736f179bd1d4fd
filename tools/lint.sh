#!/usr/bin/env bash
# The lint gate of `make test`: ruff check + ruff format --check, configured in pyproject.toml.
# Usage: tools/lint.sh [PATH...]   (default: the whole tree)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ruff="$root/.venv/bin/ruff"
if [ $# -eq 0 ]; then
  for path in src urdf test tools conftest.py; do
    if [ -e "$root/$path" ]; then set -- "$@" "$root/$path"; fi
  done
fi
status=0
"$ruff" check --config "$root/pyproject.toml" "$@" || status=1
"$ruff" format --check --config "$root/pyproject.toml" "$@" || status=1
if [ $status -ne 0 ]; then
  echo "lint: failed (fix with: .venv/bin/ruff format <files> && .venv/bin/ruff check --fix <files>)" >&2
fi
exit $status
