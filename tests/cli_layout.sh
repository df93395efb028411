#!/bin/sh
# cli_layout.sh BUILD — the rooms of the source tree and which way they depend
# (README "Layout", doc/img/layout.svg), checked on the #include lines:
#   - fixed/ includes only fixed/ and arch/ (it never sees ref/);
#   - ref/ includes only ref/ and arch/ (it never sees fixed/, quant/ or conform/);
#   - a ref/ room includes only itself (a bare "x.h" of its own folder) and the
#     rooms below it ("room/x.h"), in the order of ROOMS below;
#   - arch/ includes only arch/ and the C library;
#   - each network is written once in ref/: one file runs the DiT blocks, one
#     walks the VAE layer lists, and conv1d / conv1d_naive are defined once;
#   - doc/img/layout.svg is what tools/draw_layout.sh draws from these lines.
# quant/ and conform/ (the bridges) and cli/ may include anything.
# Prints ok/FAIL lines for tests/run.sh; the checker is also run on a probe
# tree with one wrong include of each kind, which it must reject.
cd "$(dirname "$0")/.." || exit 1

# ref/ rooms, lowest first: a room may include the rooms of a lower rank.
# data and draw share a rank (neither includes the other).
ROOMS="io:0 kernels:1 grad:2 text:3 infer:4 data:5 draw:5 eval:6 train:7"

rank() { # rank ROOM -> its rank, or nothing for an unknown room
  for r in $ROOMS; do [ "${r%%:*}" = "$1" ] && { echo "${r#*:}"; return; }; done
}

# includes FILE -> the quoted #include targets, one a line
includes() { sed -n 's/^[[:space:]]*#[[:space:]]*include[[:space:]]*"\([^"]*\)".*/\1/p' "$1"; }

# check ROOT : prints one FAIL line per bad include under ROOT; returns their count (capped)
check() {
  root=$1
  bad=0
  for f in $(cd "$root" && find fixed arch ref -name '*.[ch]' -o -name '*.inc' 2>/dev/null | sort); do
    top=${f%%/*}
    dir=$(dirname "$f")
    for i in $(includes "$root/$f"); do
      why=""
      case $top in
        fixed)
          case $i in */*) why="fixed/ includes its own and arch/'s headers by bare name only" ;; esac
          [ -n "$why" ] || [ -f "$root/fixed/$i" ] || [ -f "$root/arch/$i" ] || why="fixed/ may include only fixed/ and arch/" ;;
        arch)
          case $i in */*) why="arch/ includes its own headers by bare name only" ;; esac
          [ -n "$why" ] || [ -f "$root/arch/$i" ] || why="arch/ may include only arch/" ;;
        ref)
          case $i in
            ../*|*/../*) why="ref/ may not climb out of ref/ (../)" ;;
            */*)
              other=${i%%/*}
              me=$(echo "$f" | cut -d/ -f2)
              ro=$(rank "$other"); rm_=$(rank "$me")
              if [ -z "$ro" ] || [ ! -f "$root/ref/$i" ]; then why="no ref/ room holds $i"
              elif [ "$ro" -ge "$rm_" ]; then why="room $me includes room $other, which is not below it"; fi ;;
            *)
              [ -f "$root/$dir/$i" ] || [ -f "$root/arch/$i" ] || why="$i is neither in $dir/ nor in arch/" ;;
          esac ;;
      esac
      if [ -n "$why" ]; then
        echo "FAIL layout: $f includes \"$i\": $why"
        bad=$((bad + 1))
      fi
    done
  done
  [ $bad -gt 100 ] && bad=100
  return $bad
}

rc=0
if check .; then echo "ok layout (fixed/ and ref/ never include each other; every ref/ room includes only the rooms below it)"
else rc=1; fi

# every ref/ source sits in a known room, none at the top of ref/
stray=$(find ref -maxdepth 1 -type f -name '*.[ch]' | tr '\n' ' ')
unknown=""
for d in ref/*/; do d=${d%/}; d=${d#ref/}; [ -n "$(rank "$d")" ] || unknown="$unknown $d"; done
if [ -z "$stray$unknown" ]; then echo "ok layout-rooms (every ref/ file is in one of: $(echo "$ROOMS" | sed 's/:[0-9]//g'))"
else echo "FAIL layout-rooms: files at the top of ref/: ${stray:-none}; folders not in ROOMS:${unknown:- none}"; rc=1; fi

# each network is written once on the float side: the files of ref/ (the kernels that define
# them aside) that run a DiT block (attention), walk a VAE layer list forward (upsample2),
# and define a conv1d
once() { # once ROOT NAME PATTERN -> FAIL line unless exactly one file matches; else the file
  hits=$(cd "$1" && grep -l -E "$3" $(find ref -name '*.c' ! -path 'ref/kernels/*' | sort) 2>/dev/null)
  n=$(printf '%s\n' "$hits" | grep -c .)
  if [ "$n" -eq 1 ]; then echo "$hits"; else echo "FAIL layout-once: $2 in $n files of ref/ (expected 1):" $hits; fi
}
one_dit=$(once . "the DiT forward (attention())" '(^|[^_a-z])attention[(]')
one_vae=$(once . "the VAE walker (upsample2())" '(^|[^_a-z])upsample2[(]')
conv_defs=$(grep -l -E '^void conv1d(_naive)?[(]' $(find ref -name '*.c'))
case "$one_dit$one_vae" in
  *FAIL*) printf '%s\n%s\n' "$one_dit" "$one_vae" | grep FAIL; rc=1 ;;
  *) if [ "$conv_defs" = "ref/kernels/kernels.c" ]; then
       echo "ok layout-once (the DiT forward: $one_dit; the VAE layer walker: $one_vae; conv1d and conv1d_naive: $conv_defs)"
     else echo "FAIL layout-once: conv1d / conv1d_naive defined in:" $conv_defs; rc=1; fi ;;
esac

# the checker must be able to fail: a probe tree with one wrong include of each kind
probe=$(mktemp -d)
mkdir -p "$probe/fixed" "$probe/arch" "$probe/ref/io" "$probe/ref/infer"
printf '#include "../ref/infer/model.h"\n' > "$probe/fixed/a.c"
printf '#include "x.h"\n' > "$probe/fixed/b.c"
printf '#include "../fixed/model.h"\n' > "$probe/ref/infer/model.h"
printf '#include "infer/model.h"\n' > "$probe/ref/io/util.c"
printf '#include "fixed_kernels.h"\n' > "$probe/ref/io/npy.c"
printf '#include "model.h"\n#include "mola_arch.h"\n' > "$probe/ref/infer/vae.c"
touch "$probe/arch/mola_arch.h"
out=$(check "$probe"); n=$?
rm -rf "$probe"
if [ "$n" -eq 5 ]; then echo "ok layout-selftest (5 wrong includes of a probe tree caught, its 2 right ones passed)"
else printf '%s\n' "$out" | sed 's/^/# /'; echo "FAIL layout-selftest: $n of the probe's 5 wrong includes caught"; rc=1; fi
probe=$(mktemp -d)
mkdir -p "$probe/ref/infer" "$probe/ref/train"
printf 'static void f(void) { attention(o, q, c, s, 1, 8, 1, 8, w); }\n' > "$probe/ref/infer/dit.c"
cp "$probe/ref/infer/dit.c" "$probe/ref/train/dit_train.c"
case $(once "$probe" probe '(^|[^_a-z])attention[(]') in
  FAIL*) echo "ok layout-once-selftest (a second DiT forward is caught)" ;;
  *) echo "FAIL layout-once-selftest: two files running attention() passed"; rc=1 ;;
esac
rm -rf "$probe"

# the picture of README "Layout" is what tools/draw_layout.sh draws from the #include lines
pic=$(mktemp)
if ! sh tools/draw_layout.sh > "$pic"; then echo "FAIL layout-picture: tools/draw_layout.sh failed"; rc=1
elif cmp -s "$pic" doc/img/layout.svg; then
  echo "ok layout-picture (doc/img/layout.svg: $(grep -c '<path class=' "$pic") arrows, as tools/draw_layout.sh draws them from the #include lines)"
else echo "FAIL layout-picture: doc/img/layout.svg is not what tools/draw_layout.sh draws (run sh tools/draw_layout.sh doc/img/layout.svg)"; rc=1; fi
# ... and a picture with one arrow less is caught
if sed '/<path class="r"/{x;s/^/./;/^.$/{x;d;};x;}' doc/img/layout.svg | cmp -s - "$pic"; then
  echo "FAIL layout-picture-selftest: a picture with one arrow less passed"; rc=1
else echo "ok layout-picture-selftest (a picture with one arrow less is caught)"; fi
rm -f "$pic"
exit $rc
