# lib_cli.sh — shared by the tests/cli_*.sh scripts (sourced from the repository root,
# after the script has made its scratch directory $T).
#
#   ok NAME / pass NAME                 prints "ok NAME"
#   bad NAME [WHY] / failt NAME [WHY]   prints "FAIL NAME: WHY"
#   expect_fail NAME NEEDLE OUT -- CMD ARGS...
#       runs CMD; passes when it exits 2 with exactly one stderr line containing NEEDLE
#       and leaves no output OUT and no temporary file (OUT.tmp.*, OUT/*.tmp.*) behind:
#       the project's rule for every bad input. With EXPECT_FAIL_EMPTY_DIR_OK=1 an
#       empty directory OUT is accepted (commands that make their output folder first).
ok() { echo "ok $1"; }
pass() { ok "$@"; }
bad() { echo "FAIL $1${2:+: $2}"; }
failt() { bad "$@"; }

expect_fail() {
  name=$1 needle=$2 out=$3
  shift 4
  rm -rf "$out"
  "$@" >"$T/stdout" 2>"$T/stderr"
  rc=$?
  lines=$(wc -l <"$T/stderr")
  if [ "$rc" -ne 2 ]; then bad "$name" "exit $rc"; return; fi
  if [ "$lines" -ne 1 ]; then bad "$name" "$lines stderr lines: $(head -c 300 "$T/stderr")"; return; fi
  if ! grep -qF -- "$needle" "$T/stderr"; then bad "$name" "message lacks '$needle': $(cat "$T/stderr")"; return; fi
  if [ "${EXPECT_FAIL_EMPTY_DIR_OK:-0}" = 1 ] && [ -d "$out" ]; then
    if [ -n "$(ls -A "$out")" ]; then bad "$name" "output $out not empty"; return; fi
  elif [ -e "$out" ]; then
    bad "$name" "output $out exists"; return
  fi
  if ls "$out".tmp.* >/dev/null 2>&1; then bad "$name" "temporary output left"; return; fi
  if ls "$out"/*.tmp.* >/dev/null 2>&1; then bad "$name" "temporary output left"; return; fi
  ok "$name"
}
