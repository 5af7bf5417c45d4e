#!/usr/bin/env bash
# Run each kernel test binary given as an argument; print the totals as the closing line.
set -u
passed=0 failed=0 status=0
for t in "$@"; do
  out=$("$t" 2>&1); rc=$?
  echo "$out"
  line=$(echo "$out" | grep -E '[0-9]+ passed, [0-9]+ failed' | tail -n 1)
  p=$(echo "$line" | sed -E 's/.* ([0-9]+) passed.*/\1/'); f=$(echo "$line" | sed -E 's/.* ([0-9]+) failed.*/\1/')
  [ -n "$line" ] || { p=0; f=1; echo "$t: no result line (exit $rc)"; }
  passed=$((passed + p)); failed=$((failed + f))
  [ "$rc" = 0 ] || status=1
done
[ "$passed" -gt 0 ] || status=1
echo "kernel: $passed passed, $failed failed"
exit $status
