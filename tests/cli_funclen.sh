#!/bin/sh
# cli_funclen.sh BUILD — no C function is longer than MAX lines (from the
# line that starts its signature to its closing brace), so every function
# reads in one or two screens.  A function is what the project's style
# writes: a signature starting in column 0, "{" alone in column 0, and its
# "}" in column 0.  Checked in DIRS; the longest function there is printed.
# Prints ok/FAIL lines for tests/run.sh; the scan also runs on a probe file
# of a MAX-line and a MAX+1-line function, and must flag exactly the second.
cd "$(dirname "$0")/.." || exit 1
MAX=250
DIRS="ref arch cli quant conform fixed"

# lengths FILE... -> "LINES FILE:LINE NAME" for every function
lengths() {
  awk '
    FNR == 1 { inf = 0; sig = ""; sigline = 0 }
    !inf && /^[A-Za-z_]/ { sig = $0; sigline = FNR }
    !inf && /^\{/ { inf = 1; start = sigline }
    inf && /^\}/ {
      n = FNR - start + 1; name = sig; sub(/\(.*/, "", name); sub(/.*[ *]/, "", name)
      print n, FILENAME ":" start, name; inf = 0
    }' "$@"
}

rc=0
files=$(find $DIRS -name '*.c' | sort)
long=$(lengths $files | awk -v max=$MAX '$1 > max')
top=$(lengths $files | sort -rn | head -1)
if [ -z "$long" ]; then echo "ok funclen (no function in $DIRS over $MAX lines; the longest: $top)"
else printf '%s\n' "$long" | while read -r n where name; do echo "FAIL funclen: $where $name is $n lines (at most $MAX)"; done; rc=1; fi

# the scan must be able to fail: a probe of a MAX-line and a MAX+1-line function
probe=$(mktemp)
{
  for n in $MAX $((MAX + 1)); do
    printf 'static int f%d(int a,\n           int b)\n{\n' "$n"
    i=4; while [ $i -lt "$n" ]; do echo "    a += b;"; i=$((i + 1)); done
    printf '}\n\n'
  done
} > "$probe"
got=$(lengths "$probe" | awk -v max=$MAX '$1 > max { print $3 }' | tr '\n' ' ')
rm -f "$probe"
if [ "$got" = "f$((MAX + 1)) " ]; then echo "ok funclen-selftest (a $((MAX + 1))-line function caught, a $MAX-line one passed)"
else echo "FAIL funclen-selftest: flagged '$got', expected f$((MAX + 1))"; rc=1; fi
exit $rc
