#!/usr/bin/env bash
# Stress check (not part of `make test`): run the killed-parent tests N times in a row (default 30)
# and count the passes. A node must end with its parent every time, on a loaded machine too.
#   bash bench/stress/killed_parent.sh [N]
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
N="${1:-30}"
passed=0
for i in $(seq 1 "$N"); do
  if bash "$ROOT/scripts/run.sh" pytest -q \
      "$ROOT/test/test_foundation_harness.py::test_node_ends_when_the_test_process_is_killed_outright" \
      "$ROOT/test/test_node_runtime.py::test_node_ends_with_a_parent_that_is_not_the_launcher" >/tmp/killed_parent_$$.log 2>&1; then
    passed=$((passed + 1))
    echo "run $i/$N: pass"
  else
    echo "run $i/$N: FAIL"
    tail -40 /tmp/killed_parent_$$.log
  fi
done
rm -f /tmp/killed_parent_$$.log
echo "killed-parent stress: $passed of $N passed"
[[ $passed -eq $N ]]
