#!/bin/sh
# fuzz.sh [SECONDS] [TARGET...] — build and run the libFuzzer targets for a bounded time.
#
# Every tests/fuzz/fuzz_<name>.c is a target; its "fuzz-sources:" comment line
# lists the C files it links (so a target does not depend on the rest of the
# tree building).  Each runs for SECONDS (default 60) with ASan + UBSan,
# one after the other (one core), starting from the committed seeds in
# tests/fuzz/corpus/<name>/ plus the regression inputs tests/fuzz/regress/<name>-*,
# with the dictionary tests/fuzz/<name>.dict when there is one; inputs up to
# 4096 bytes, or the target's "fuzz-max-len: N" comment (the .q8 target: whole models);
# the growing corpus and any crash artifacts stay in $FUZZ_BUILD (build-fuzz/).
# Prints one "fuzz <name>: N executions in S s, corpus C, OK|FAILED" line per
# target, then the same figures as a Markdown table (also appended to
# $FUZZ_BUILD/fuzz_table.md, one row per target run, with the date: the rows of
# doc/reliability.md); exits 1 if any target found a crash, leak, timeout or UB.
# A crash input found here belongs in tests/fuzz/regress/<name>-<what> (replayed by tests/test_io.c).
set -u
secs=${1:-60}
[ $# -gt 0 ] && shift
targets=${*:-$(ls tests/fuzz/fuzz_*.c | sed 's|tests/fuzz/fuzz_||; s|\.c$||')}
out=${FUZZ_BUILD:-build-fuzz}
CLANG=${CLANG:-clang}
command -v "$CLANG" >/dev/null 2>&1 || sh tools/deps.sh fuzz
mkdir -p "$out"
status=0
table=""
for t in $targets; do
  src=tests/fuzz/fuzz_$t.c
  [ -f "$src" ] || { echo "fuzz $t: no $src" >&2; status=1; continue; }
  srcs=$(sed -n 's|^.*fuzz-sources:\(.*\)$|\1|p' "$src" | sed 's|\*/||')
  bin=$out/fuzz_$t
  if ! $CLANG -std=c11 -g -O1 -fno-omit-frame-pointer -fsanitize=fuzzer,address,undefined \
      -fno-sanitize-recover=undefined -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE \
      -Iref -Iarch "$src" $srcs -lm -o "$bin"; then
    echo "fuzz $t: build FAILED"; status=1; continue
  fi
  corpus=$out/corpus_$t
  mkdir -p "$corpus" "$out/artifacts"
  [ -d "tests/fuzz/corpus/$t" ] && cp -n tests/fuzz/corpus/$t/* "$corpus"/ 2>/dev/null
  for r in tests/fuzz/regress/$t-*; do [ -f "$r" ] && cp -n "$r" "$corpus"/; done
  log=$out/fuzz_$t.log
  dict=""; [ -f "tests/fuzz/$t.dict" ] && dict="-dict=tests/fuzz/$t.dict"
  maxlen=$(sed -n 's|^.*fuzz-max-len: *\([0-9][0-9]*\).*$|\1|p' "$src" | head -1)
  "$bin" "$corpus" $dict -max_total_time="$secs" -max_len="${maxlen:-4096}" -timeout=10 -rss_limit_mb=2048 \
    -artifact_prefix="$out/artifacts/$t-" -print_final_stats=1 >"$log" 2>&1
  rc=$?
  runs=$(sed -n 's/^stat::number_of_executed_units: *\([0-9]*\).*/\1/p' "$log" | tail -1)
  took=$(sed -n 's/^Done [0-9]* runs in \([0-9]*\) second.*/\1/p' "$log" | tail -1)
  ncorp=$(ls "$corpus" | wc -l)
  if [ "$rc" -eq 0 ]; then verdict=OK; else verdict="FAILED (see $log, artifacts in $out/artifacts/)"; status=1; fi
  kib=$(du -sk "$corpus" | cut -f1)
  echo "fuzz $t: ${runs:-?} executions in ${took:-$secs} s, corpus $ncorp, $verdict"
  row="| $t | ${took:-$secs} s | ${runs:-?} | $ncorp files, $kib KiB | ${verdict%% (*} |"
  table="$table$row
"
  echo "$row $(date -u '+%Y-%m-%d %H:%M') UTC" >>"$out/fuzz_table.md"
done
printf '\n| target | time | executions | corpus | result |\n|---|---|---|---|---|\n%s' "$table"
exit $status
