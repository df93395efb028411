#!/bin/sh
# run.sh [BUILD [MOLA]] — `make cortexm`: build fixed/ and the kernel-vector test program for
# Cortex-M0+, M4F and M7, check that fixed/ needs no floating-point helper, run the three
# programs under qemu-system-arm (semihosting, with a timeout), then a whole guided
# generation of the bundled model from its flash arrays on the three cores
# (cortexm/gen_main.c; inputs by cortexm/gen_data.sh with the host CLI MOLA, default
# build/mola; skipped, saying so, without it) compared checksum for checksum with
# `mola generate --model M.q8 --raw-out` on the host, and print one
# "ok NAME" / "FAIL NAME" line per step, then "N passed, N failed".
# The generation's boards: the v6-M (M0+) build on mps2-an385 (qemu's Cortex-M3: no M0
# board of qemu has the 1.1 MiB flash / 256 KiB RAM, and mps2-an385 accepts no -cpu
# cortex-m0; gen_main.c sets CCR.UNALIGN_TRP so unaligned accesses fault as on an M0+),
# the M4F build on mps2-an386, the M7 build on mps2-an500.  GEN_STEPS (default 10) DDIM steps.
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

mkdir -p "$build"
for core in m0plus m4f m7; do
  if make -s -f cortexm/Makefile CORE=$core BUILD="$build" >"$build/$core.build.log" 2>&1; then
    ok "cortexm-build-$core"
  else
    cat "$build/$core.build.log"; bad "cortexm-build-$core"
  fi
done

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

board_m0plus="-M lm3s6965evb -cpu cortex-m0"
board_m4f="-M mps2-an386"
board_m7="-M mps2-an500"
for core in m0plus m4f m7; do
  eval board=\$board_$core
  elf="$build/$core/test.elf"
  [ -f "$elf" ] || { bad "cortexm-run-$core (no $elf)"; continue; }
  out=$(timeout 120 qemu-system-arm $board -icount shift=0 -nographic -monitor none -serial none \
        -semihosting-config enable=on,target=native -kernel "$elf" </dev/null 2>/dev/null); rc=$?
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

# ---- a whole guided generation of the bundled model, device against host ----
gboard_m0plus="-M mps2-an385"
gboard_m4f="-M mps2-an386"
gboard_m7="-M mps2-an500"
if [ ! -x "$mola" ]; then
  echo "# cortexm-gen skipped: no host CLI $mola (make first)"
elif sh cortexm/gen_data.sh "$build/gen" "$mola" >"$build/gen.log" 2>&1; then
  host=$(sed -n 's/.* all \([0-9a-f]*\)$/\1/p' "$build/gen/host.txt")
  ok "cortexm-gen-data (mola generate --raw-out on the host: checksum $host)"
  for core in m0plus m4f m7; do
    if ! make -s -f cortexm/Makefile CORE=$core BUILD="$build" "$build/$core/gen.elf" >"$build/$core.gen.build.log" 2>&1; then
      cat "$build/$core.gen.build.log"; bad "cortexm-gen-$core (build)"; continue
    fi
    eval board=\$gboard_$core
    t0=$(date +%s)
    timeout 1200 qemu-system-arm $board -icount shift=0 -nographic -monitor none -serial none \
      -semihosting-config enable=on,target=native -kernel "$build/$core/gen.elf" </dev/null \
      >"$build/$core/gen.txt" 2>/dev/null; rc=$?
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
