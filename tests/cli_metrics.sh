#!/bin/sh
# cli_metrics.sh BUILD — `mola metrics` against the numpy/scipy figures of
# tools/metrics_oracle.py (tests/data/metrics/*/expected.txt), and its
# refusals of malformed input (exit 2, one line on stderr, no output file).
# Prints "ok NAME" / "FAIL NAME" lines.
build=${1:-build}
MOLA=${MOLA:-$build/mola}
V=tests/data/metrics
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT INT TERM

. tests/lib_cli.sh
fail() { echo "FAIL $1${2:+: $2}"; }

# value KEY FILE: the number(s) of KEY in the JSON written by mola metrics,
# space separated; keys "real.X" are looked up inside the "real" object.
value() {
  flat=$(tr -d ' \n' < "$2")
  case $1 in
    real.*) part=$(printf '%s' "$flat" | sed -n 's/.*"real":{\([^}]*\)}.*/\1/p'); key=${1#real.} ;;
    *) part=$(printf '%s' "$flat" | sed 's/"real":{[^}]*}//'); key=$1 ;;
  esac
  printf '%s' "$part" | sed -n "s/.*\"$key\":\(\[[^]]*\]\|[^,}]*\).*/\1/p" | tr -d '[]' | tr ',' ' '
}

# close "A B C" "X Y Z" TOL: every pair within TOL relative (absolute below 1e-9)
close() {
  awk -v a="$1" -v b="$2" -v tol="$3" 'BEGIN {
    na = split(a, x, " "); nb = split(b, y, " ");
    if (na != nb || na == 0) exit 1;
    for (i = 1; i <= na; i++) {
      d = x[i] - y[i]; if (d < 0) d = -d;
      m = y[i]; if (m < 0) m = -m;
      if (m < 1e-9) { if (d > 1e-9) exit 1 } else if (d / m > tol) exit 1;
    }
    exit 0 }'
}

# 1. every oracle case: all figures within 1e-5 relative (FID 1e-4)
for dir in "$V"/*/; do
  c=$(basename "$dir")
  [ -f "$dir/expected.txt" ] || continue
  seed=$(awk 'NR == 1' "$dir/seed.txt" 2>/dev/null)
  mm=""
  [ -f "$dir/mm.npy" ] && mm="--mm $dir/mm.npy"
  out="$tmp/$c.json"
  # shellcheck disable=SC2086
  if ! "$MOLA" metrics --real "$dir/real.npy" --gen "$dir/gen.npy" --text "$dir/text.npy" $mm \
       --seed "$seed" --out "$out" 2>"$tmp/err"; then
    fail "metrics_$c" "$(cat "$tmp/err")"; continue
  fi
  bad=""
  while read -r key rest; do
    tol=1e-5; [ "$key" = fid ] && tol=1e-4
    got=$(value "$key" "$out")
    close "$got" "$rest" "$tol" || bad="$bad $key(got $got want $rest)"
  done < "$dir/expected.txt"
  if [ -z "$bad" ]; then ok "metrics_$c"; else fail "metrics_$c" "$bad"; fi
done

S=$V/small
# 2. MModality absent -> null; real block present
if "$MOLA" metrics --real $S/real.npy --gen $S/gen.npy --text $S/text.npy --out "$tmp/nomm.json" 2>/dev/null &&
   grep -q '"mmodality": null' "$tmp/nomm.json" && [ -n "$(value real.diversity "$tmp/nomm.json")" ]; then
  ok metrics_no_mm
else fail metrics_no_mm; fi

# 3. deterministic for a seed, and the seed matters
"$MOLA" metrics --real $S/real.npy --gen $S/gen.npy --text $S/text.npy --seed 7 --out "$tmp/s7a.json" 2>/dev/null
"$MOLA" metrics --real $S/real.npy --gen $S/gen.npy --text $S/text.npy --seed 7 --out "$tmp/s7b.json" 2>/dev/null
"$MOLA" metrics --real $S/real.npy --gen $S/gen.npy --text $S/text.npy --seed 8 --out "$tmp/s8.json" 2>/dev/null
if cmp -s "$tmp/s7a.json" "$tmp/s7b.json" &&
   [ "$(value diversity "$tmp/s7a.json")" != "$(value diversity "$tmp/s8.json")" ] &&
   [ "$(value fid "$tmp/s7a.json")" = "$(value fid "$tmp/s8.json")" ]; then
  ok metrics_seed
else fail metrics_seed; fi

# 4. refusals: exit 2, "mola metrics: <one line>", the existing output untouched
B=$V/bad
refuse() { # NAME EXPECTED_SUBSTRING ARGS...
  name=$1; want=$2; shift 2
  printf 'old\n' > "$tmp/keep.json"
  "$MOLA" metrics "$@" > "$tmp/stdout" 2> "$tmp/err"; rc=$?
  lines=$(wc -l < "$tmp/err")
  if [ "$rc" -eq 2 ] && [ "$lines" -eq 1 ] && grep -q "^mola metrics: .*$want" "$tmp/err" &&
     [ "$(cat "$tmp/keep.json")" = old ] && [ -z "$(ls "$tmp" | grep '\.tmp\.')" ]; then
    ok "metrics_refuse_$name"
  else
    fail "metrics_refuse_$name" "rc $rc: $(head -c 300 "$tmp/err")"
  fi
}
O="--out $tmp/keep.json"
refuse rows_differ "row counts differ" --real $S/real.npy --gen $V/partial/gen.npy --text $S/text.npy $O
refuse width_differs "feature widths differ" --real $S/real.npy --gen $V/same/gen.npy --text $S/text.npy $O
refuse too_few_rows "need at least 32" --real $B/rows16.npy --gen $B/rows16.npy --text $B/rows16.npy $O
refuse rank1 "rank 1" --real $S/real.npy --gen $B/rank1.npy --text $S/text.npy $O
refuse float64 "float32" --real $S/real.npy --gen $S/gen.npy --text $B/f64.npy $O
refuse nan "NaN" --real $B/nan.npy --gen $S/gen.npy --text $S/text.npy $O
refuse mm_width "feature width 4" --real $S/real.npy --gen $S/gen.npy --text $S/text.npy --mm $B/mm_d4.npy $O
refuse mm_repeats "10 motions per text" --real $S/real.npy --gen $S/gen.npy --text $S/text.npy --mm $B/mm_r10.npy $O
refuse mm_rank "rank 2" --real $S/real.npy --gen $S/gen.npy --text $S/text.npy --mm $B/mm_rank2.npy $O
refuse missing_file "nonexistent" --real $tmp/nonexistent.npy --gen $S/gen.npy --text $S/text.npy $O
refuse missing_out "missing --out" --real $S/real.npy --gen $S/gen.npy --text $S/text.npy
refuse unknown_flag "unknown option --bogus" --real $S/real.npy --gen $S/gen.npy --text $S/text.npy --bogus $O
refuse bad_seed "--seed" --real $S/real.npy --gen $S/gen.npy --text $S/text.npy --seed -1 $O
refuse not_npy "" --real tests/cli_metrics.sh --gen $S/gen.npy --text $S/text.npy $O

# 5. an output path in a missing directory fails cleanly
if ! "$MOLA" metrics --real $S/real.npy --gen $S/gen.npy --text $S/text.npy --out "$tmp/no/such/dir/m.json" \
     2>/dev/null && [ ! -e "$tmp/no" ]; then
  ok metrics_out_dir_missing
else fail metrics_out_dir_missing; fi

# 6. --help
if "$MOLA" metrics --help | grep -q "usage: mola metrics"; then ok metrics_help; else fail metrics_help; fi
exit 0
