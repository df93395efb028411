#!/bin/sh
# target.sh NAME COLUMN [TABLE] — one field of cortexm/targets.tsv ("-" prints nothing);
# target.sh --names [TABLE] — the target names, in table order.
# TABLE defaults to $TARGETS_TSV, then cortexm/targets.tsv.
# The columns are looked up by the names of the table's first non-comment line, so the
# Makefile and the runners keep working when a column is added.  An unknown target or
# column is an error (exit 2) naming it and the table.
if [ "$1" = --names ]; then
  table=${2:-${TARGETS_TSV:-cortexm/targets.tsv}}
  [ -f "$table" ] || { echo "target.sh: no table $table" >&2; exit 2; }
  exec awk -F'\t' '/^#/ || !NF {next} !h {h = 1; next} {print $1}' "$table"
fi
name=$1 col=$2 table=${3:-${TARGETS_TSV:-cortexm/targets.tsv}}
[ -f "$table" ] || { echo "target.sh: no table $table" >&2; exit 2; }
awk -F'\t' -v t="$name" -v c="$col" -v table="$table" '
  /^#/ || !NF {next}
  !h { for (i = 1; i <= NF; i++) if ($i == c) k = i; h = 1; n = NF
       if (!k) { printf "target.sh: %s has no column %s\n", table, c > "/dev/stderr"; bad = 1; exit 2 }
       next }
  $1 == t { if (NF != n) { printf "target.sh: %s: the row %s has %d fields, the header %d\n", table, t, NF, n > "/dev/stderr"; bad = 1; exit 2 }
            found = 1; if ($k != "-") print $k; exit }
  END { if (!bad && !found) { printf "target.sh: %s has no target %s\n", table, t > "/dev/stderr"; exit 2 } }' "$table"
