#!/usr/bin/env bash
# The project's test command (README, .ci/run): the whole suite outside, then the tests that need a
# kernel SocketCAN vcan0 inside User-Mode Linux (tools/uml_run.py), which must pass, not skip.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-.venv/bin/python}"

"$PY" -m pytest -m "not vcan" -p no:cacheprovider "$@"

if [ -x /usr/bin/linux.uml ] || [ -x /usr/bin/linux ]; then
    echo "== vcan tests inside User-Mode Linux =="
    "$PY" tools/uml_run.py --timeout 400 -- "$PY" -m pytest -m vcan -p no:cacheprovider -rA tests/test_can_vcan.py tests/test_sil.py
elif [ "${CI:-}" = "true" ]; then
    echo "CI without user-mode-linux: the vcan tests cannot run" >&2
    exit 1
else
    echo "== vcan tests not run: install Debian's user-mode-linux and kmod (see README) =="
fi
