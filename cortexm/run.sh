#!/bin/sh
# run.sh [BUILD [MOLA]] — `make cortexm`: build fixed/ and the kernel-vector test program for
# Cortex-M0+, M4F, M7, M33 and M55, check that fixed/ needs no floating-point helper (and that
# the M55's vector file fixed/kernels_mve.c, built without -mgeneral-regs-only, holds no
# floating-point type or instruction), run the five programs under qemu-system-arm
# (semihosting, with a timeout), the s16 kernels of each build against their _ref on drawn
# shapes and data (cortexm/fuzz_main.c), then a whole guided
# generation of the bundled model from its flash arrays on the five cores
# (cortexm/gen_main.c; inputs by cortexm/gen_data.sh with the host CLI MOLA, default
# build/mola; skipped, saying so, without it) compared checksum for checksum with
# `mola generate --model M.q8 --raw-out` on the host, and print one
# "ok NAME" / "FAIL NAME" line per step, then "N passed, N failed".
# The generation's boards: the v6-M (M0+) build on mps2-an385 (qemu's Cortex-M3: no M0
# board of qemu has the 1.1 MiB flash / 256 KiB RAM, and mps2-an385 accepts no -cpu
# cortex-m0; gen_main.c sets CCR.UNALIGN_TRP so unaligned accesses fault as on an M0+),
# the M4F build on mps2-an386, the M7 build on mps2-an500, the M33 build on mps2-an505, the M55
# build on mps3-an547 (the kernel vectors of M33 / M55 on the same boards).  GEN_STEPS (default
# 10) DDIM steps.
# Needs: sh tools/deps.sh cortexm (gcc-arm-none-eabi, libnewlib-arm-none-eabi, qemu-system-arm)
# and /usr/bin/python3 with numpy (tools/fixed_vectors_to_c.py).
build=${1:-build-cortexm}
mola=${2:-build/mola}
pass=0; fail=0
ok()   { echo "ok $1"; pass=$((pass + 1)); }
bad()  { echo "FAIL $1"; fail=$((fail + 1)); }
for tool in arm-none-eabi-gcc arm-none-eabi-nm qemu-system-arm; do
  command -v $tool >/dev/null 2>&1 || { echo "FAIL cortexm: $tool missing (sh tools/deps.sh cortexm)"; echo "0 passed, 1 failed"; exit 1; }
done

cores=${CORES:-m0plus m4f m7 m33 m55} # CORES: a subset (e.g. CORES=m4f GEN_STEPS=50)
mkdir -p "$build"
for core in $cores; do
  if make -s -f cortexm/Makefile CORE=$core BUILD="$build" >"$build/$core.build.log" 2>&1; then
    ok "cortexm-build-$core"
  else
    cat "$build/$core.build.log"; bad "cortexm-build-$core"
  fi
done

case " $cores " in *" m0plus "*)
# No floating point in fixed/ or arch/: the soft-float M0+ objects reference no
# __aeabi_f* / __aeabi_d* / *2f / *2d helper (nor libgcc's __addsf3-style names).
libs="$build/m0plus/libmola_fixed.a $build/m0plus/libmola_arch.a"
defd=$(arm-none-eabi-nm --defined-only $libs 2>/dev/null | awk 'NF == 3 {print $3}' | sort -u)
und=$(arm-none-eabi-nm -u $libs 2>/dev/null | awk 'NF == 2 {print $2}' | sort -u | grep -vxF "$defd")
flt=$(printf '%s\n' "$und" | grep -E '^__aeabi_(f|d|[a-z0-9]*2f$|[a-z0-9]*2d$)|^__(add|sub|mul|div|neg|cmp|eq|ne|lt|le|gt|ge|un)(s|d)f[23]$|^__(float|fix|extend|trunc)' || true)
if [ -n "$und" ] && [ -z "$flt" ]; then
  ok "cortexm-nofloat (m0plus soft-float: $(printf '%s\n' "$und" | wc -l) external symbols, no float helper: $(printf '%s ' $und))"
else
  bad "cortexm-nofloat: $flt"
fi
;; esac

case " $cores " in *" m55 "*)
# fixed/kernels_mve.c is built without -mgeneral-regs-only (Helium uses the FPU's registers) but
# with -mcpu=cortex-m55+nofp: no float type in its source (comments stripped by the
# preprocessor), no floating-point instruction in its object: no vector instruction with an
# .f16 / .f32 / .f64 type, no VCVT, no S register, no FPSCR (MVE's own VMOV lane moves and the
# VPUSH / VPOP of the callee-saved Q registers name D registers: allowed).  The same check must
# flag a float multiply built for the M55 with its FPU (a test that can fail).
fp_insns() { arm-none-eabi-objdump -d -m armv8.1-m.main "$1" | awk -F'\t' 'NF >= 3 && $3 ~ /^v/ &&
  ($3 ~ /\.f(16|32|64)|^vcvt/ || $4 ~ /fpscr|(^|[ ,{])s[0-9][0-9]?([^0-9]|$)/) {print $3 "\t" $4}'; }
mve_obj="$build/m55/fixed/kernels_mve.o"
probe="$build/m55/fp_probe"
printf 'float fp_probe(float a, float b) { return a * b; }\n' >"$probe.c"
arm-none-eabi-gcc -O2 -mthumb -mcpu=cortex-m55 -mfloat-abi=hard -c "$probe.c" -o "$probe.o" 2>/dev/null
src_fl=$(arm-none-eabi-gcc -fpreprocessed -dD -E -P fixed/kernels_mve.c 2>/dev/null | grep -nwE 'float|double|_Float[0-9]+x?|__fp16|_Float16' || true)
if [ ! -f "$mve_obj" ]; then
  bad "cortexm-nofloat-mve (no $mve_obj)"
elif [ -z "$(fp_insns "$probe.o")" ]; then
  bad "cortexm-nofloat-mve: the check does not flag the float multiply of $probe.c"
elif [ -n "$src_fl" ] || [ -n "$(fp_insns "$mve_obj")" ]; then
  bad "cortexm-nofloat-mve: fixed/kernels_mve.c: $src_fl $(fp_insns "$mve_obj" | head -3 | tr '\n' ' ')"
else
  ok "cortexm-nofloat-mve (fixed/kernels_mve.c for m55: $(arm-none-eabi-objdump -d -m armv8.1-m.main "$mve_obj" | grep -cE '\sv[a-z]') vector instructions, no float type, no floating-point instruction; the check flags $(fp_insns "$probe.o" | head -1 | cut -f1))"
fi
;; esac

# qemu's output is read with its stderr: on mps3-an547 newlib's semihosted stdout arrives there.
board_m0plus="-M lm3s6965evb -cpu cortex-m0"
board_m4f="-M mps2-an386"
board_m7="-M mps2-an500"
board_m33="-M mps2-an505"
board_m55="-M mps3-an547"
for core in $cores; do
  eval board=\$board_$core
  elf="$build/$core/test.elf"
  [ -f "$elf" ] || { bad "cortexm-run-$core (no $elf)"; continue; }
  out=$(timeout 120 qemu-system-arm $board -icount shift=0 -nographic -monitor none -serial none \
        -semihosting-config enable=on,target=native -kernel "$elf" </dev/null 2>&1); rc=$?
  printf '%s\n' "$out" > "$build/$core/report.txt"
  summary=$(printf '%s\n' "$out" | grep '^fixed kernels:')
  printf '%s\n' "$out" | grep '^FAIL'
  printf '%s\n' "$out" | grep '^bench' | sed "s/^/  $core /"
  if [ "$rc" -eq 0 ] && [ -n "$summary" ]; then
    ok "cortexm-run-$core: $summary"
  else
    bad "cortexm-run-$core (qemu status $rc): $summary"
  fi
done
# The three cores agree with each other (and, through the vectors, with the host).
sums=$(cat "$build"/*/report.txt 2>/dev/null | sed -n 's/.*checksum \([0-9a-f]*\)$/\1/p' | sort -u)
if [ "$(printf '%s\n' "$sums" | grep -c .)" -eq 1 ]; then ok "cortexm-checksums-agree ($sums)"; else bad "cortexm-checksums-agree: $sums"; fi

gboard_m0plus="-M mps2-an385"
gboard_m4f="-M mps2-an386"
gboard_m7="-M mps2-an500"
gboard_m33="-M mps2-an505"
gboard_m55="-M mps3-an547"

# ---- the build's s16 kernels (DSP / MVE / portable C) against their _ref on drawn cases ----
for core in $cores; do
  if ! make -s -f cortexm/Makefile CORE=$core BUILD="$build" "$build/$core/fuzz.elf" >"$build/$core.fuzz.build.log" 2>&1; then
    cat "$build/$core.fuzz.build.log"; bad "cortexm-fuzz-$core (build)"; continue
  fi
  eval board=\$gboard_$core
  out=$(timeout 600 qemu-system-arm $board -icount shift=0 -nographic -monitor none -serial none \
        -semihosting-config enable=on,target=native -kernel "$build/$core/fuzz.elf" </dev/null 2>&1); rc=$?
  printf '%s\n' "$out" > "$build/$core/fuzz.txt"
  summary=$(printf '%s\n' "$out" | grep '^fuzz: ')
  printf '%s\n' "$out" | grep '^FAIL' | head -5
  if [ "$rc" -eq 0 ] && [ -n "$summary" ] && ! printf '%s\n' "$out" | grep -q '^FAIL'; then
    ok "cortexm-fuzz-$core: $summary"
  else
    bad "cortexm-fuzz-$core (qemu status $rc): $summary"
  fi
done

# ---- a whole guided generation of the bundled model, device against host ----
if [ ! -x "$mola" ]; then
  echo "# cortexm-gen skipped: no host CLI $mola (make first)"
elif sh cortexm/gen_data.sh "$build/gen" "$mola" >"$build/gen.log" 2>&1; then
  host=$(sed -n 's/.* all \([0-9a-f]*\)$/\1/p' "$build/gen/host.txt")
  ok "cortexm-gen-data (mola generate --raw-out on the host: checksum $host)"
  for core in $cores; do
    if ! make -s -f cortexm/Makefile CORE=$core BUILD="$build" "$build/$core/gen.elf" >"$build/$core.gen.build.log" 2>&1; then
      cat "$build/$core.gen.build.log"; bad "cortexm-gen-$core (build)"; continue
    fi
    eval board=\$gboard_$core
    t0=$(date +%s)
    timeout 1200 qemu-system-arm $board -icount shift=0 -nographic -monitor none -serial none \
      -semihosting-config enable=on,target=native -kernel "$build/$core/gen.elf" </dev/null \
      >"$build/$core/gen.txt" 2>&1; rc=$?
    t1=$(date +%s)
    sed "s/^/  $core /" "$build/$core/gen.txt" | grep -E 'RAM|stack|instructions'
    got=$(sed -n 's/^gen checksum .* all \([0-9a-f]*\)$/\1/p' "$build/$core/gen.txt")
    if [ "$rc" -eq 0 ] && [ -n "$got" ] && [ "$got" = "$host" ] && grep -q '^gen ok$' "$build/$core/gen.txt"; then
      ok "cortexm-gen-$core: checksum $got = host's ($((t1 - t0)) s in qemu)"
    else
      sed 's/^/# /' "$build/$core/gen.txt" | tail -5
      bad "cortexm-gen-$core (qemu status $rc): checksum '$got', host's $host"
    fi
  done
else
  tail -20 "$build/gen.log"; bad "cortexm-gen-data (cortexm/gen_data.sh)"
fi
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
