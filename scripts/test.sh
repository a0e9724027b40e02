#!/usr/bin/env bash
# The README's test command: set up everything the tests need, then run the whole suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --test
PY=$(cat .venv-python 2>/dev/null || echo "${PYTHON:-python3}")
$PY -m ruff check .
$PY -m ruff format --check .  # the one code format (pyproject [tool.ruff.format])
# what pyproject's [tool.mypy] names.  Its cache is kept outside the checkout, so that a fresh
# clone (CI) checks in seconds instead of about a minute: mypy revalidates each cached module by
# the hash of its source, whatever the clone's path (MYPY_CACHE_DIR picks another folder).
cache=${MYPY_CACHE_DIR:-${XDG_CACHE_HOME:-${HOME:-.}/.cache}/decface-mypy}
mkdir -p "$cache" 2>/dev/null || cache=.mypy_cache
$PY -m mypy --cache-dir "$cache"
exec $PY -m pytest "$@"
