#!/bin/sh
# Run C test binaries; print a closing 'N passed, N failed' line.
pass=0; fail=0; failed=""
for t in "$@"; do
  if "$t"; then pass=$((pass+1)); else fail=$((fail+1)); failed="$failed $t"; fi
done
echo "C test binaries: $pass passed, $fail failed"
[ $fail -eq 0 ] || { echo "failed:$failed"; exit 1; }
