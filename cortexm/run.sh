#!/bin/sh
# run.sh [BUILD] — `make cortexm`: build fixed/ and the kernel-vector test program for
# Cortex-M0+, M4F and M7, check that fixed/ needs no floating-point helper, run the three
# programs under qemu-system-arm (semihosting, with a timeout) and print one
# "ok NAME" / "FAIL NAME" line per step, then "N passed, N failed".
# Needs: sh tools/deps.sh cortexm (gcc-arm-none-eabi, libnewlib-arm-none-eabi, qemu-system-arm)
# and /usr/bin/python3 with numpy (tools/fixed_vectors_to_c.py).
build=${1:-build-cortexm}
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
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
