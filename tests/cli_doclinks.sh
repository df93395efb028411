#!/bin/sh
# cli_doclinks.sh — the documentation's citations of code must exist.
# Checks every `path/file.ext` and `path/file.ext:function` mentioned in
# README.md and doc/*.md (paths under arch/ ref/ quant/ conform/ fixed/ cli/ tools/ tests/
# bench/ vectors/ doc/ models/): the file must exist, and a cited C function
# must be defined in it (a line starting with its return type and "name(")
# or, for Python, a "def name(".  Relative Markdown links to local files
# must resolve too.  Prints ok/FAIL lines for tests/run.sh.
cd "$(dirname "$0")/.." || exit 1

# check_docs FILE... : prints FAIL lines, returns the number of bad citations (capped)
check_docs() {
bad=0
tmp=$(mktemp)
for md in "$@"; do
  [ -f "$md" ] || continue
  # (a path that continues another one, e.g. the release's MoLA/models/x.py, is not the repository's)
  grep -oE '(^|[^A-Za-z0-9_./-]|\.\./)(arch|ref|quant|conform|fixed|cli|tools|tests|bench|vectors|doc|models|cortexm)/[A-Za-z0-9_./-]+\.(c|h|py|sh|md|npy|tsv|json|svg|png|safetensors|txt)(:[A-Za-z_][A-Za-z0-9_]*)?' "$md" |
    sed -E 's/^(\.\.\/|[^a-z])//' |
    sort -u | while read -r ref; do echo "$md $ref"; done
  # Markdown links [text](path) to local files (not http, not #anchors)
  grep -oE '\]\([^)#:]+(#[^)]*)?\)' "$md" | sed -E 's/^\]\(([^)#]+).*$/\1/' | sort -u |
    while read -r link; do echo "$md LINK:$link"; done
done > "$tmp"
while read -r md ref; do
  case "$ref" in
    LINK:*)
      link=${ref#LINK:}
      base=$(dirname "$md")
      if [ -e "$base/$link" ] || [ -e "$link" ]; then :; else
        echo "FAIL doclinks: $md links to missing $link"; bad=$((bad + 1)); fi
      continue ;;
  esac
  file=${ref%%:*}
  func=""
  case "$ref" in *:*) func=${ref#*:} ;; esac
  if [ ! -e "$file" ]; then
    echo "FAIL doclinks: $md cites missing file $file"; bad=$((bad + 1)); continue
  fi
  if [ -n "$func" ]; then
    case "$file" in
      *.py) pat="^[[:space:]]*(def|class)[[:space:]]+$func\\b" ;;
      *.sh) pat="^[[:space:]]*$func[[:space:]]*\\(\\)" ;;
      *) pat="^[A-Za-z_][A-Za-z0-9_ \\*]*[ \\*]$func\\(|^#define[[:space:]]+$func\\b|^MOLA_COMMAND\\($func\\)" ;;
    esac
    if ! grep -Eq "$pat" "$file"; then
      echo "FAIL doclinks: $md cites $file:$func, which is not defined there"; bad=$((bad + 1))
    fi
  fi
done < "$tmp"
rm -f "$tmp"
return $bad
}

check_docs README.md doc/*.md && echo "ok doclinks (every cited file and function exists)"
rc=$?
# The checker must be able to fail: a page citing a missing function and file.
probe=doc/.doclinks-probe.md
printf 'See `ref/io/util.c:no_such_function_here` and `ref/no_such_file.c`.\n' > "$probe"
if check_docs "$probe" >/dev/null; then echo "FAIL doclinks-selftest: a bogus citation passed"; rc=1
else echo "ok doclinks-selftest (a bogus citation is caught)"; fi
rm -f "$probe"
exit $rc
