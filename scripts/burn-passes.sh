#!/usr/bin/env bash
# The whole suite as CI runs it (a fresh clone of this checkout's HEAD, CI=true bash .ci/run),
# N passes back to back under two CPU burners, stopping at the first failure (issue 11 item 7).
# Usage: bash scripts/burn-passes.sh [N] (default 3); logs in /tmp/burnpass<i>.log.
set -u
repo=$(git -C "$(dirname "$0")/.." rev-parse --show-toplevel)
n=${1:-3}
yes > /dev/null & b1=$!
yes > /dev/null & b2=$!
trap 'kill $b1 $b2 2>/dev/null' EXIT
for i in $(seq 1 "$n"); do
  cd / && rm -rf /tmp/burnrun && git clone -q "$repo" /tmp/burnrun && cd /tmp/burnrun || exit 1
  echo "== pass $i: $(git log --oneline -1 | cut -c1-60) at $(date -u +%H:%M:%S)"
  start=$(date +%s)
  CI=true PYTEST_ADDOPTS="--durations=100 --junitxml=/tmp/burn$i.xml" timeout 6000 \
    bash .ci/run > "/tmp/burnpass$i.log" 2>&1
  rc=$?
  echo "== pass $i: rc=$rc after $(( $(date +%s) - start )) s; $(tail -1 "/tmp/burnpass$i.log")"
  [ "$rc" -eq 0 ] || exit "$rc"
done
