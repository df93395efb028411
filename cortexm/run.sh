#!/bin/sh
# run.sh [BUILD [MOLA]] — `make cortexm`: the rows m0plus, m4f and m7 of the target table
# cortexm/targets.tsv (cortexm/lib_targets.sh does the work; `make targets`,
# cortexm/targets.sh, runs every row): build fixed/ and the kernel-vector test program
# (cortexm/test_main.c), check that fixed/ needs no floating-point helper, run the three
# programs under qemu (semihosting, with a timeout), then a whole guided generation of the
# bundled model from its flash arrays on the three cores (cortexm/gen_main.c; inputs by
# cortexm/gen_data.sh with the host CLI MOLA, default build/mola; skipped, saying so,
# without it, or with CORTEXM_GEN=0) compared checksum for checksum with
# `mola generate --model M.q8 --raw-out` on the host, and print one
# "ok NAME" / "FAIL NAME" line per step, then "N passed, N failed".
# The boards are the rows' (kboard for the kernel vectors, gboard for the generation): the
# v6-M (M0+) build on lm3s6965evb with -cpu cortex-m0, then on mps2-an385 (qemu's Cortex-M3:
# no M0 board of qemu has the 1.1 MiB flash / 256 KiB RAM; cortexm/startup.c sets
# CCR.UNALIGN_TRP so unaligned accesses fault as on an M0+), the M4F build on mps2-an386,
# the M7 build on mps2-an500.  GEN_STEPS (default 10) DDIM steps.
# Needs: sh tools/deps.sh cortexm (gcc-arm-none-eabi, libnewlib-arm-none-eabi, qemu-system-arm)
# and /usr/bin/python3 with numpy (tools/fixed_vectors_to_c.py).
build=${1:-build-cortexm}
mola=${2:-build/mola}
cores="m0plus m4f m7"
pass=0; fail=0
ok()   { echo "ok $1"; pass=$((pass + 1)); }
bad()  { echo "FAIL $1"; fail=$((fail + 1)); }
. cortexm/lib_targets.sh
for tool in arm-none-eabi-gcc arm-none-eabi-nm qemu-system-arm; do
  command -v $tool >/dev/null 2>&1 || { echo "FAIL cortexm: $tool missing (sh tools/deps.sh cortexm)"; echo "0 passed, 1 failed"; exit 1; }
done

mkdir -p "$build"
for core in $cores; do
  if tgt_build $core "$build" test; then ok "cortexm-build-$core"; else bad "cortexm-build-$core"; fi
done

# No floating point in fixed/ or arch/: the soft-float M0+ objects reference no
# __aeabi_f* / __aeabi_d* / *2f / *2d helper (nor libgcc's __addsf3-style names), and no
# object has a floating-point instruction (cortexm/lib_targets.sh, tgt_nofloat).
if tgt_nofloat m0plus "$build"; then
  ok "cortexm-nofloat (m0plus soft-float: $(printf '%s\n' "$EXTERNALS" | wc -l) external symbols, no float helper: $(printf '%s ' $EXTERNALS))"
else
  bad "cortexm-nofloat: $NOFLOAT"
fi

for core in $cores; do
  elf="$build/$core/test.elf"
  [ -f "$elf" ] || { bad "cortexm-run-$core (no $elf)"; continue; }
  tgt_qemu $core kboard semihost "$elf" "$build/$core/report.txt" 120; rc=$?
  summary=$(grep '^fixed kernels:' "$build/$core/report.txt")
  grep '^FAIL' "$build/$core/report.txt"
  grep '^bench' "$build/$core/report.txt" | sed "s/^/  $core /"
  if [ "$rc" -eq 0 ] && [ -n "$summary" ]; then
    ok "cortexm-run-$core: $summary"
  else
    tgt_show_failure "$build/$core/report.txt"; bad "cortexm-run-$core (qemu status $rc): $summary"
  fi
done
# The three cores agree with each other (and, through the vectors, with the host).
sums=$(cat "$build"/*/report.txt 2>/dev/null | sed -n 's/.*checksum \([0-9a-f]*\)$/\1/p' | sort -u)
if [ "$(printf '%s\n' "$sums" | grep -c .)" -eq 1 ]; then ok "cortexm-checksums-agree ($sums)"; else bad "cortexm-checksums-agree: $sums"; fi

# ---- a whole guided generation of the bundled model, device against host ----
if [ "${CORTEXM_GEN:-1}" = 0 ]; then
  echo "# cortexm-gen skipped: CORTEXM_GEN=0 (make targets runs the generation on every target)"
elif [ ! -x "$mola" ]; then
  echo "# cortexm-gen skipped: no host CLI $mola (make first)"
elif sh cortexm/gen_data.sh "$build/gen" "$mola" >"$build/gen.log" 2>&1; then
  host=$(sed -n 's/.* all \([0-9a-f]*\)$/\1/p' "$build/gen/host.txt")
  ok "cortexm-gen-data (mola generate --raw-out on the host: checksum $host)"
  for core in $cores; do
    tgt_build $core "$build" gen || { bad "cortexm-gen-$core (build)"; continue; }
    if tgt_gen $core "$build" "$build/$core/gen.elf" semihost "$host"; then
      ok "cortexm-gen-$core: checksum $GEN_SUM = host's ($GEN_SECS s in qemu)"
    else
      bad "cortexm-gen-$core (qemu status $GEN_RC): checksum '$GEN_SUM', host's $host"
    fi
  done
else
  tail -20 "$build/gen.log"; bad "cortexm-gen-data (cortexm/gen_data.sh)"
fi
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
