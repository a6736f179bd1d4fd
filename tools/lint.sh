#!/usr/bin/env bash
# The lint gate of `make test`, configured in pyproject.toml:
#   ruff check + ruff format --check (style, on PATHs);
#   lint-imports: the packages' dependency order and the ROS-free cores (import-linter);
#   tools/check_layers.py: the same order for the tests and benchmarks;
#   mypy: type check of the pure cores.
# Usage: tools/lint.sh [PATH...]   (default: the whole tree; the import and type checks always
# run on the whole tree)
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
# import-linter imports the packages: run it in the workspace's environment
if ! contracts="$(cd "$root" && MRR_SKIP_SETUP=1 "$root/mrr" exec -- lint-imports --config pyproject.toml --no-cache 2>&1)"; then
  printf '%s\n' "$contracts" | sed -n '/Broken contracts/,$p' >&2
  echo "lint: import contracts broken (pyproject.toml [tool.importlinter])" >&2
  status=1
fi
"$root/.venv/bin/python" "$root/tools/check_layers.py" || status=1
(cd "$root" && "$root/.venv/bin/mypy" --config-file pyproject.toml --no-error-summary) || {
  echo "lint: type check failed (mypy, pyproject.toml [tool.mypy])" >&2
  status=1
}
if [ $status -ne 0 ]; then
  echo "lint: failed (fix with: .venv/bin/ruff format <files> && .venv/bin/ruff check --fix <files>)" >&2
fi
exit $status
