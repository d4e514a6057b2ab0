#!/usr/bin/env bash
# Set up (first run) and run the whole test suite: linters, Python tests, firmware host tests,
# emulator and browser tests. Extra args go to pytest (e.g. tests/kinematics -k table2).
bash "$(dirname "$0")/apt-deps.sh"
. "$(dirname "$0")/setup-env.sh" "test"
echo "== ruff"
.venv/bin/ruff check . || exit 1
.venv/bin/ruff format --check . || exit 1
echo "== pytest"
start=$(date +%s)
status=0
.venv/bin/python -m pytest "$@" || status=$?
elapsed=$(($(date +%s) - start))
printf '== wall time of the suite: %d min %02d s (%d s)\n' $((elapsed / 60)) $((elapsed % 60)) "$elapsed"
exit "$status"
