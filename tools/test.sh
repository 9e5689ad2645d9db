#!/usr/bin/env bash
# The project's test command (README, .ci/run): the whole suite outside, then the tests that need a
# kernel SocketCAN vcan0 inside a guest kernel (tools/kernel_can_run.py), which must pass, not skip.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-.venv/bin/python}"

SITE="$(mktemp -d)"; "$PY" -m mkdocs build --strict --site-dir "$SITE"; rm -rf "$SITE"  # docs/: a broken link or page fails (no --quiet: it hides the warnings --strict counts)
# On every core (pytest-xdist; AUV_TEST_WORKERS=0 runs in this process); a file stays on one worker,
# so its module fixtures (SIL runs shared by several tests) are flown once.
"$PY" -m pytest -m "not vcan" -p no:cacheprovider -n "${AUV_TEST_WORKERS:-auto}" --dist loadfile "$@"

# The vcan tests run wherever a kernel vcan0 can be had: the host, User-Mode Linux or QEMU
# (tools/kernel_can_run.py picks the first route that works and prints why the others did not).
# No route is a failure, never a silent skip; AUV_KERNEL_CAN_ROUTE=none skips them on purpose.
if [ "${AUV_KERNEL_CAN_ROUTE:-}" = "none" ]; then
    if [ "${CI:-}" = "true" ]; then
        echo "AUV_KERNEL_CAN_ROUTE=none is refused in CI: the vcan tests must run" >&2
        exit 1
    fi
    echo "== vcan tests not run (AUV_KERNEL_CAN_ROUTE=none) =="
    exit 0
fi
echo "== vcan tests on a kernel SocketCAN vcan0 =="
"$PY" tools/kernel_can_run.py --timeout 400 -- "$PY" -m pytest -m vcan -p no:cacheprovider -rA tests/test_can_vcan.py tests/test_sil.py \
    tests/test_dronecan_vcan.py
