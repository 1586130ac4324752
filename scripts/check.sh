#!/usr/bin/env bash
# The checks that run besides the tests, in CI (.ci/run) and before a commit (pre-commit):
# lint, format and types, each configured in pyproject.toml. Needs the test extra installed
# (pip install -e '.[test]'); VENV names another environment than .venv.
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${VENV:-.venv}/bin"
echo "+ ruff check ." && "$bin/ruff" check .
echo "+ ruff format --check ." && "$bin/ruff" format --check .
echo "+ mypy" && "$bin/mypy"
