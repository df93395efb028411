#!/bin/sh
# cli_suite_files.sh BUILD — the suite covers every file it ships (doc/vectors.md "Shipped files"):
#   - every file under vectors/ (MANIFEST.tsv aside) is listed in vectors/MANIFEST.tsv, and
#     its SHA-256 there is the file's;
#   - one changed byte (in a copy of vectors/) in each file of the hash-only rows (stage
#     sha256) fails `mola conform` for its row, by name, naming the file: a hash check per
#     file (--filter runs that one row), not a rerun of the suite per file.  The files of
#     the other rows get the same proof in process: tests/test_conform_every.c changes one
#     byte of every distinct file of the manifest, these rows' files included.
# Prints "ok NAME" / "FAIL NAME" lines.
build=${1:-build}
MOLA=${MOLA:-$build/mola}
V=vectors
T=$(mktemp -d "${TMPDIR:-/tmp}/mola-suitefiles.XXXXXX")
trap 'rm -rf "$T"' EXIT INT TERM
. tests/lib_cli.sh

# path<TAB>sha<TAB>first row id, one line per distinct listed path
grep -v '^#' $V/MANIFEST.tsv | awk -F'\t' '{
  n = split($11 "," $12, it, ",")
  for (i = 1; i <= n; i++) {
    if (it[i] == "-") continue
    split(it[i], f, ":")
    if (!(f[2] in seen)) { seen[f[2]] = 1; print f[2] "\t" f[3] "\t" $1 }
  }
}' | sort >"$T/listed"
(cd $V && find . -type f) | sed 's|^\./||' | grep -vx MANIFEST.tsv | sort >"$T/shipped"
cut -f1 "$T/listed" >"$T/listed.paths"
missing=$(comm -23 "$T/shipped" "$T/listed.paths")
gone=$(comm -13 "$T/shipped" "$T/listed.paths")
nship=$(wc -l <"$T/shipped")
if [ -z "$missing" ] && [ -z "$gone" ] && [ "$nship" -gt 1000 ]; then
  ok "suite-every-file-listed ($nship files)"
else
  bad "suite-every-file-listed" "not listed: $(echo $missing | head -c 300); listed, absent: $(echo $gone | head -c 200)"
fi

# the manifest's SHA-256 is the file's, for every file
(cd $V && cut -f1 "$T/listed" | xargs sha256sum) | awk '{print $2 "\t" $1}' | sort >"$T/actual"
cut -f1,2 "$T/listed" | sort >"$T/want"
if cmp -s "$T/actual" "$T/want"; then ok "suite-every-sha (the manifest's SHA-256 of all $nship files)"
else bad "suite-every-sha" "$(diff "$T/want" "$T/actual" | head -3)"; fi

# one changed byte in each file fails its first row by name
cp -R $V "$T/v"
flip() {
  b=$(od -An -tu1 -j "$2" -N1 "$1" | tr -d ' ')
  printf "$(printf '\\%03o' $((b ^ 1)))" | dd of="$1" bs=1 seek="$2" conv=notrunc 2>/dev/null
}
grep '	sha256	' $V/MANIFEST.tsv | cut -f1 >"$T/hashrows"
grep -F -f "$T/hashrows" "$T/listed" >"$T/hashonly"
n=0; nbad=0; i=0
while IFS="$(printf '\t')" read -r f sha id; do
  size=$(wc -c <"$V/$f")
  off=$(( (i * 7919) % size )); i=$((i + 1))
  flip "$T/v/$f" $off
  "$MOLA" conform --filter "$id" "$T/v" >"$T/out" 2>&1; rc=$?
  if [ $rc -eq 0 ] || ! grep -qF "FAIL $id " "$T/out" || ! grep -qF "SHA-256 of $f differs" "$T/out"; then
    nbad=$((nbad + 1)); [ $nbad -le 5 ] && bad "suite-byteflip $f" "$id: $(head -c 200 "$T/out")"
  fi
  cp "$V/$f" "$T/v/$f"
  n=$((n + 1))
done <"$T/hashonly"
nh=$(wc -l <"$T/hashonly")
[ $nbad -eq 0 ] && [ $n -eq "$nh" ] && [ $n -gt 150 ] && ok "suite-byteflip-hash-only-files ($n files, each fails its row by name)" ||
  bad "suite-byteflip-every-file" "$nbad of $n not caught"

# the hash-only rows pass on the pristine suite, and a run of them names each row
"$MOLA" conform --filter .files. $V >"$T/files.out" 2>&1; rc=$?
nrows=$(grep -c '	sha256	' $V/MANIFEST.tsv)
[ $rc -eq 0 ] && [ "$(tail -n 1 "$T/files.out")" = "$nrows passed, 0 failed" ] && ok "suite-files-rows-pass ($nrows rows)" ||
  bad "suite-files-rows-pass" "$(tail -n 2 "$T/files.out")"
