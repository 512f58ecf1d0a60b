#!/bin/sh
# Run C test binaries; print a closing 'N passed, N failed' line.
# Under ASan (ASAN=1 in the environment) leaks inside third-party libraries
# are suppressed (tests/tools/lsan.supp); terrascene's own are not.
here=$(cd "$(dirname "$0")" && pwd)
export LSAN_OPTIONS="suppressions=$here/lsan.supp:print_suppressions=0${LSAN_OPTIONS:+:$LSAN_OPTIONS}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"
pass=0; fail=0; failed=""
for t in "$@"; do
  if "$t"; then pass=$((pass+1)); else fail=$((fail+1)); failed="$failed $t"; fi
done
echo "C test binaries: $pass passed, $fail failed"
[ $fail -eq 0 ] || { echo "failed:$failed"; exit 1; }
