#!/bin/sh
# cli_builddeps.sh BUILD — the build never goes stale: for every object and
# test program and every project header (or included .c / .inc) it reads,
# directly or through another header, `make -W HEADER` (make's "pretend this
# file was just changed", which touches nothing) remakes it.  The headers an
# output reads are found here independently of the compiler's .d files: by
# following the quoted #include lines with the include path of its compile
# rule (the including file's folder first, as the preprocessor does).
# Needs an up-to-date BUILD (run after `make test` builds it).  Prints ok/FAIL
# lines for tests/run.sh; the check is also run once with the .d files left
# out (DEPFILES=), and must then find the object stale-proof no more.
build=${1:-build}
cd "$(dirname "$0")/.." || exit 1
unset MAKEFLAGS MFLAGS MAKELEVEL # a make of our own, not the caller's jobserver
MAKE=${MAKE:-make}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# targets: "OUTPUT SOURCE INCLUDE-DIRS" (the -I of each compile rule of the Makefile)
for f in arch/*.c; do echo "$build/${f%.c}.o $f arch"; done > "$tmp/targets"
for f in fixed/*.c; do echo "$build/${f%.c}.o $f arch"; done >> "$tmp/targets"
for f in ref/*/*.c quant/*.c conform/*.c cli/*.c; do echo "$build/${f%.c}.o $f ref:arch"; done >> "$tmp/targets"
for f in tests/test_*.c; do echo "$build/tests/$(basename "$f" .c) $f ref:arch:fixed:tests"; done >> "$tmp/targets"

# pairs: "HEADER OUTPUT SPELLING..." for every output and every project file it reads,
# with every spelling the preprocessor writes for it ("cli/../fixed/model.h": make tells
# files apart by name, so -W is given each).  One awk over all the sources.
find arch fixed ref quant conform cli tests -name '*.[ch]' -o -name '*.inc' | sort > "$tmp/files"
awk '
  function norm(p,   n, i, k, a, out) {  # "a/b/../c" -> "a/c"
    n = split(p, a, "/"); k = 0
    for (i = 1; i <= n; i++) {
      if (a[i] == "." || a[i] == "") continue
      if (a[i] == ".." && k > 0 && st[k] != "..") { k--; continue }
      st[++k] = a[i]
    }
    out = st[1]; for (i = 2; i <= k; i++) out = out "/" st[i]
    return out
  }
  function dir(p) { return p ~ /\// ? substr(p, 1, match(p, /\/[^\/]*$/) - 1) : "." }
  # visit WRITTEN (the path as the preprocessor names it) of the output being walked
  function visit(w, dirs,   f, i, n, d, nd, c, j) {
    f = norm(w)
    if (index(seenw[f], " " w " ") == 0) seenw[f] = seenw[f] " " w " "
    if (f in seen) return
    seen[f] = 1; order[++norder] = f
    n = ninc[f]
    for (i = 1; i <= n; i++) {
      nd = split(dir(w) ":" dirs, d, ":")
      for (j = 1; j <= nd; j++) {
        c = (d[j] == "." ? "" : d[j] "/") inc[f, i]
        if (norm(c) in isfile) { visit(c, dirs); break }
      }
    }
  }
  FNR == NR { isfile[$0] = 1; next }          # the project files
  FILENAME == tf {                            # "OUTPUT SOURCE DIRS"
    delete seen; delete seenw; norder = 0
    visit($2, $3)
    for (i = 2; i <= norder; i++) {
      f = order[i]; sp = seenw[f]; gsub(/  +/, " ", sp); sub(/^ /, "", sp); sub(/ $/, "", sp)
      print f, $1, sp
    }
    next
  }
  /^[ \t]*#[ \t]*include[ \t]*"/ {           # a project file: its quoted includes
    s = $0; sub(/^[^"]*"/, "", s); sub(/".*$/, "", s)
    inc[FILENAME, ++ninc[FILENAME]] = s
  }
' "$tmp/files" $(cat "$tmp/files") tf="$tmp/targets" "$tmp/targets" | sort > "$tmp/pairs"
npairs=$(wc -l < "$tmp/pairs"); nout=$(wc -l < "$tmp/targets")
nhdr=$(cut -d' ' -f1 "$tmp/pairs" | sort -u | wc -l)

outs=$(cut -d' ' -f1 "$tmp/targets" | tr '\n' ' ')
if ! $MAKE -q BUILD="$build" $outs >/dev/null 2>&1; then
  echo "FAIL builddeps: $build is not up to date (build it first: make test builds it)"; exit 1
fi

# check [MAKE-ARGS...] (pairs in pairs.in) -> the pairs whose output `make -W HEADER` would not remake
check() {
  cut -d' ' -f1 "$tmp/pairs.in" | sort -u | while read -r h; do
    want=$(awk -v h="$h" '$1 == h { print $2 }' "$tmp/pairs.in")
    ws=$(awk -v h="$h" '$1 == h { for (i = 3; i <= NF; i++) print "-W", $i }' "$tmp/pairs.in" | sort -u)
    # shellcheck disable=SC2086
    $MAKE -n $ws BUILD="$build" "$@" $want 2>/dev/null > "$tmp/n"
    for o in $want; do
      grep -q -- "-o $o\( \|$\)" "$tmp/n" || echo "$h $o"
    done
  done
}

rc=0
cp "$tmp/pairs" "$tmp/pairs.in"
check > "$tmp/missed"
if [ ! -s "$tmp/missed" ]; then
  echo "ok builddeps (each of $nhdr headers remakes every one of the $nout outputs that read it: $npairs pairs)"
else
  sed 's/^\([^ ]*\) \(.*\)$/FAIL builddeps: \2 is not remade when \1 changes/' "$tmp/missed" | head -20
  echo "FAIL builddeps: $(wc -l < "$tmp/missed") of $npairs header/output pairs go stale"; rc=1
fi

# the check must be able to fail: without the .d files, an object goes stale on its headers
awk -v o="$build/ref/infer/vae.o" '$2 == o' "$tmp/pairs" > "$tmp/pairs.in"
check DEPFILES= > "$tmp/missed"
n=$(wc -l < "$tmp/missed"); m=$(wc -l < "$tmp/pairs.in")
if [ "$m" -gt 0 ] && [ "$n" -eq "$m" ]; then
  echo "ok builddeps-selftest (without the .d files all $m headers of ref/infer/vae.o go stale, and are caught)"
else
  echo "FAIL builddeps-selftest: $n of $m stale pairs caught"; rc=1
fi
exit $rc
