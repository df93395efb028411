#!/bin/sh
# run.sh BUILD [NAME] — run every test program and CLI script (or only NAME:
# a cmocka program test_x or a script cli_x, with or without .sh; `make test
# T=NAME`); print one summary line.  Each cmocka program prints its own
# report; scripts tests/cli_*.sh print "ok NAME" / "FAIL NAME" lines.  The
# last line is "N passed, N failed".
build=${1:-build}
only=${2:-}
only=${only%.sh}
export MOLA="$build/mola"
if [ -n "$only" ] && [ ! -x "$build/tests/$only" ] && [ ! -f "tests/$only.sh" ]; then
  echo "run.sh: no test $only (a program $build/tests/test_* or a script tests/cli_*.sh)" >&2
  exit 2
fi
pass=0; fail=0; failed=""
for t in "$build"/tests/test_*; do
  [ -x "$t" ] || continue
  case "$t" in *.d) continue ;; esac
  [ -z "$only" ] || [ "$(basename "$t")" = "$only" ] || continue
  out=$("$t" 2>&1); rc=$?
  printf '%s\n' "$out"
  p=$(printf '%s\n' "$out" | sed -n 's/^\[  PASSED  \] \([0-9]*\) test.*/\1/p' | awk '{s+=$1} END {print s+0}')
  f=$(printf '%s\n' "$out" | sed -n 's/^\[  FAILED  \] \([0-9]*\) test.*/\1/p' | awk '{s+=$1} END {print s+0}')
  if [ "$rc" -ne 0 ] && [ "$f" -eq 0 ]; then f=1; fi
  pass=$((pass + p)); fail=$((fail + f))
  [ "$f" -gt 0 ] && failed="$failed $(basename "$t")"
done
for s in tests/cli_*.sh; do
  [ -f "$s" ] || continue
  [ -z "$only" ] || [ "$(basename "$s" .sh)" = "$only" ] || continue
  out=$(sh "$s" "$build" 2>&1); rc=$?
  printf '%s\n' "$out"
  p=$(printf '%s\n' "$out" | grep -c '^ok ')
  f=$(printf '%s\n' "$out" | grep -c '^FAIL ')
  if [ "$rc" -ne 0 ] && [ "$f" -eq 0 ]; then f=1; fi
  pass=$((pass + p)); fail=$((fail + f))
  [ "$f" -gt 0 ] && failed="$failed $(basename "$s")"
done
[ -n "$failed" ] && echo "failing:$failed"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
