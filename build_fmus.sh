#!/usr/bin/env bash
# Build every FMU of the project into dist/ (or the folder given): dist/WDPRPlant.fmu, ...
# Needs the project installed in the running Python (see README); `wdpr-cosim build` does the same.
set -euo pipefail
cd "$(dirname "$0")"
PYTHON="${PYTHON:-$( [ -x .venv/bin/python ] && echo .venv/bin/python || echo python3 )}"
exec "$PYTHON" -m fmu_runtime.build_all --dest "${1:-dist}"
