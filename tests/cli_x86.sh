#!/bin/sh
# cli_x86.sh BUILD — the x86-64 host SIMD kernels (fixed/kernels_x86.c; doc/fixed-point.md
# "Host SIMD"):
#   - float-free without -mgeneral-regs-only (the file needs vector registers):
#       * the source, comments stripped, names no float type and no float intrinsic;
#       * objdump of BUILD/fixed/kernels_x86.o shows no floating-point instruction (the
#         rejected mnemonic patterns are listed below with the reason), and the same filter
#         flags a small float function compiled here (so the check can fail); the object holds
#         the vector code (vpdpwssd, vpmaddwd) it claims to;
#   - MOLA_X86_LEVEL: a bad value is one error line and exit 2; each value sets the level
#     `mola info` reports (clamped to the CPU's);
#   - the whole generation of the bundled model (50 guided DDIM steps, the caption, seed and
#     length of cortexm/gen_data.sh) has the same latent + motion integers at every level the
#     CPU has and with fixed/ rebuilt as make MOLA_KERNELS=ref builds it.
# Prints "ok NAME" / "FAIL NAME".
build=${1:-build}
MOLA=${MOLA:-$build/mola}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/mola-x86.XXXXXX")
T=$tmp
trap 'rm -rf "$tmp"' EXIT INT TERM
. tests/lib_cli.sh
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 LC_ALL=C
unset MOLA_X86_LEVEL
CC=${CC:-cc}

if [ "$(uname -m)" != x86_64 ]; then
  ok "x86-skipped (not an x86-64 host: fixed/kernels_x86.c builds to the level stubs)"
  exit 0
fi

# ---- no float in the source ----
# float types and the intrinsics / vector types of float data (__m256 but not __m256i)
SRC_FLOAT='\<(float|double|_Float[0-9]+x?|_Complex|__bf16|_Float16)\>|\<__m(64|128|256|512)[dh]?\>|\<__m(128|256|512)bh\>|\<_mm[0-9]*_[a-z0-9_]*_(ps|pd|ss|sd|ph|sh|pbh)\>'
$CC -fpreprocessed -dD -E fixed/kernels_x86.c 2>/dev/null | grep -v '^#' >"$tmp/src.i"
if [ -s "$tmp/src.i" ] && ! grep -nE "$SRC_FLOAT" "$tmp/src.i" >"$tmp/src.hits"; then
  ok "x86-source-float-free (no float type or float intrinsic in fixed/kernels_x86.c)"
else
  head -3 "$tmp/src.hits" | sed 's/^/# /'; bad "x86-source-float-free"
fi
printf 'static float f(float a) { return a; }\n__m256 g;\n_mm256_add_ps(a, b);\n' | grep -cE "$SRC_FLOAT" >"$tmp/n"
[ "$(cat "$tmp/n")" = 3 ] && ok "x86-source-check-bites (it flags float, __m256, _mm256_add_ps)" || bad "x86-source-check-bites"

# ---- no floating-point instruction in the object ----
# mnemonics (objdump, AT&T) rejected, and why:
#   ^f                    x87: every x87 instruction (fld, fstp, fadd, fild, fistp, fnstcw, ...)
#   cvt                   every conversion with a float side (cvtsi2sd, cvttss2si, vcvtdq2ps,
#                         vcvtph2ps, vcvtne2ps2bf16): integer widening / narrowing is vpmov*
#   ^vf                   FMA (vfmadd231ps, vfnmsub*, vfmaddsub*) and vfpclass / vfixupimm
#   bf16, mxcsr           bf16 dot products; the float control / status register
#   ^v?(ARITH)(ss|sd|ps|pd|sh|ph)$, ARITH = add sub mul div sqrt rsqrt* rcp* min max round*
#                         rndscale range reduce getexp getmant scalef dp hadd hsub addsub:
#                         scalar / packed float arithmetic
#   ^v?(u?comi|cmp[a-z]*)(ss|sd|ps|pd|sh|ph)$   float compares (vcmpltps, comisd, ...)
# Allowed: integer vector instructions (vp*, vmovdq*, vinserti*, vextracti*, vperm2i128, k*) and
# the float-domain bit moves a compiler picks for register copies or zeroing (vmovapd, movups,
# vxorpd, ...): they copy or clear bits; they neither round, nor raise a float exception, nor
# read MXCSR.  (vpdpwssd ends in "sd" and vpminsd / vpabsd too: hence ^v? before ARITH, never
# a bare suffix match.)
FP_RE='^f|cvt|^vf|bf16|mxcsr|^v?(add|sub|mul|div|sqrt|rsqrt(14|28)?|rcp(14|28)?|min|max|round|rndscale|range|reduce|getexp|getmant|scalef|dp|hadd|hsub|addsub)(ss|sd|ps|pd|sh|ph)$|^v?(u?comi|cmp[a-z]*)(ss|sd|ps|pd|sh|ph)$'
mnemonics() { objdump -d --no-show-raw-insn "$1" | awk -F'\t' 'NF >= 2 { split($2, a, " "); if (a[1] != "") print a[1] }'; }
obj=$build/fixed/kernels_x86.o
if [ -f "$obj" ]; then
  mnemonics "$obj" >"$tmp/mn"
  nv=$(grep -cE '^(vpdpwssd|vpmaddwd)$' "$tmp/mn")
  if grep -E "$FP_RE" "$tmp/mn" | sort | uniq -c >"$tmp/fp"; [ ! -s "$tmp/fp" ] && [ "$nv" -gt 100 ]; then
    ok "x86-object-float-free ($(wc -l <"$tmp/mn") instructions, $nv vpdpwssd / vpmaddwd, none floating point)"
  else
    head -5 "$tmp/fp" | sed 's/^/# /'; bad "x86-object-float-free ($nv vpdpwssd / vpmaddwd)"
  fi
else
  bad "x86-object-float-free: no $obj"
fi
# the filter finds the float instructions of a small float function (x87, SSE, AVX, FMA)
cat >"$tmp/fp.c" <<'EOF'
double d(double a, int i) { return a * a + (double)i; }
long double x(long double a) { return a * 3; }
void v(float *o, const float *a, int n) { for (int i = 0; i < n; i++) o[i] = a[i] * a[i] + 1.0f; }
EOF
if $CC -O3 -mavx2 -mfma -c "$tmp/fp.c" -o "$tmp/fp.o" 2>/dev/null; then
  mnemonics "$tmp/fp.o" | grep -E "$FP_RE" | sort -u | tr '\n' ' ' >"$tmp/fp_hits"
  if grep -q '^f\|[ ]f' "$tmp/fp_hits" && grep -q 'cvt' "$tmp/fp_hits" && grep -q 'vfmadd\|mul' "$tmp/fp_hits"; then
    ok "x86-object-check-bites (flags $(cat "$tmp/fp_hits"))"
  else
    bad "x86-object-check-bites: the filter missed float instructions ($(cat "$tmp/fp_hits"))"
  fi
else
  bad "x86-object-check-bites: could not compile the control"
fi

# ---- MOLA_X86_LEVEL ----
expect_fail x86-level-bad "MOLA_X86_LEVEL" "$tmp/none" -- env MOLA_X86_LEVEL=7 "$MOLA" info models/mola-small.q8
top=$("$MOLA" info models/mola-small.q8 | sed -n 's/^integer kernels: x86-64 level \([0-9]\).*/\1/p')
if [ -z "$top" ]; then
  bad "x86-level: mola info names no x86 level"
  exit 0
fi
lv_ok=1
for l in 0 1 2; do
  want=$l; [ $l -gt "$top" ] && want=$top
  got=$(MOLA_X86_LEVEL=$l "$MOLA" info models/mola-small.q8 | sed -n 's/^integer kernels: x86-64 level \([0-9]\).*/\1/p')
  [ "$got" = "$want" ] || lv_ok=0
done
[ $lv_ok = 1 ] && ok "x86-level (MOLA_X86_LEVEL 0, 1, 2 -> levels up to this CPU's $top)" || bad "x86-level"

# ---- the same generation at every level and with the _ref kernels ----
SAN=""
nm "$MOLA" 2>/dev/null | grep -q __asan_init && SAN="-fsanitize=address,undefined"
steps=50
[ -n "$SAN" ] && steps=10 # the sanitizers make a 50-step level-0 generation slow
cap="a person walks forward then turns left"
if ! "$MOLA" --quiet generate --model models/mola-small.safetensors --text "$cap" --seed 7 --length 196 --steps 1 \
     --out "$tmp/float" >/dev/null 2>"$tmp/err"; then
  bad "x86-generate: no text embedding from the float model ($(head -1 "$tmp/err"))"
  exit 0
fi
NOFP=$($CC -mgeneral-regs-only -x c -c /dev/null -o /dev/null 2>/dev/null && echo -mgeneral-regs-only)
mkdir -p "$tmp/ref/obj"
ref_ok=1
for s in fixed/*.c; do
  $CC -std=c99 -O2 $SAN $NOFP -DMOLA_KERNELS_REF -Iarch -c "$s" -o "$tmp/ref/obj/$(basename "$s" .c).o" \
    2>>"$tmp/ref/cc.err" || ref_ok=0
done
ar rcs "$tmp/ref/libmola_fixed.a" "$tmp"/ref/obj/*.o
$CC -O1 $SAN $build/cli/*.o $build/libmola_conform.a $build/libmola_quant.a $build/libmola_ref.a "$tmp/ref/libmola_fixed.a" $build/libmola_arch.a \
  $(pkg-config --libs openblas 2>/dev/null || echo -lopenblas) -lm -lpthread -o "$tmp/ref/mola" 2>>"$tmp/ref/cc.err" ||
  ref_ok=0
gen() { # gen NAME MOLA [LEVEL]: the checksum of latent_q16 + motion_s16
  if [ -n "$3" ]; then
    MOLA_X86_LEVEL=$3 "$2" --quiet generate --model models/mola-small.q8 --text-emb "$tmp/float/text_emb.npy" --seed 7 \
      --length 196 --steps $steps --out "$tmp/g_$1" --raw-out >/dev/null 2>&1
  else
    "$2" --quiet generate --model models/mola-small.q8 --text-emb "$tmp/float/text_emb.npy" --seed 7 \
      --length 196 --steps $steps --out "$tmp/g_$1" --raw-out >/dev/null 2>&1
  fi
  [ -s "$tmp/g_$1/latent_q16.npy" ] && [ -s "$tmp/g_$1/motion_s16.npy" ] &&
    cat "$tmp/g_$1/latent_q16.npy" "$tmp/g_$1/motion_s16.npy" | sha256sum | cut -c1-16
}
sums=""
all_same=1
first=""
for l in $(seq 0 "$top"); do
  h=$(gen "level$l" "$MOLA" $l)
  sums="$sums level $l $h,"
  [ -z "$first" ] && first=$h
  { [ -n "$h" ] && [ "$h" = "$first" ]; } || all_same=0
done
if [ $ref_ok = 1 ]; then
  h=$(gen ref "$tmp/ref/mola")
  sums="$sums ref $h"
  { [ -n "$h" ] && [ "$h" = "$first" ]; } || all_same=0
else
  head -3 "$tmp/ref/cc.err" | sed 's/^/# /'
  all_same=0
  sums="$sums ref: could not build"
fi
if [ $all_same = 1 ]; then
  ok "x86-generate-every-level ($steps guided steps of models/mola-small.q8, latent + motion sha256 $first at levels 0..$top and MOLA_KERNELS_REF)"
else
  bad "x86-generate-every-level:$sums"
fi
exit 0
