#!/bin/sh
# cli_cortexm.sh BUILD — `make cortexm` inside `make test` when the Arm toolchain and qemu
# are there (tools/deps.sh cortexm): cortexm/run.sh builds fixed/ for Cortex-M0+, M4F and
# M7, checks that it needs no floating-point helper, runs the kernel vectors and a whole
# guided generation of the bundled model (10 DDIM steps) on the three cores under qemu and
# compares each core's checksum of the integer latent and motion with the host CLI's
# (`mola generate --model M.q8 --raw-out`).  Its "ok" / "FAIL" lines are this script's.
# Then the comparison itself is shown to fail: the same program built for the host passes
# with the generated inputs and fails (exit 1, "DIFFERENT") with another seed or with one
# byte of the model's flash array changed.
build=${1:-build}
MOLA=${MOLA:-$build/mola}
for tool in arm-none-eabi-gcc qemu-system-arm; do
  if ! command -v $tool >/dev/null 2>&1; then
    echo "# cortexm skipped: $tool missing (sh tools/deps.sh cortexm)"; exit 0
  fi
done
if ! /usr/bin/python3 -c 'import numpy' 2>/dev/null; then
  echo "# cortexm skipped: /usr/bin/python3 has no numpy (tools/fixed_vectors_to_c.py)"; exit 0
fi
sh cortexm/run.sh "$build/cortexm" "$MOLA" | grep -E '^(ok|FAIL|#) '

g=$build/cortexm/gen
[ -f "$g/gen_input.c" ] || { echo "FAIL cortexm-gen-host: no $g/gen_input.c"; exit 1; }
tmp=$(mktemp -d /tmp/mola_cli_cm.XXXXXX)
trap 'rm -rf "$tmp"' EXIT INT TERM
CC=${CC:-cc}
hostgen() { # hostgen NAME INPUT.c MODEL.c -> runs it, status in $rc, output in $tmp/NAME.out
  $CC -std=c99 -O1 -Iarch -Ifixed -Icortexm -I"$g" cortexm/gen_main.c "$2" "$3" fixed/*.c arch/*.c -o "$tmp/$1" \
    2>"$tmp/$1.cc" || { cat "$tmp/$1.cc"; rc=99; return; }
  "$tmp/$1" >"$tmp/$1.out" 2>&1; rc=$?
}
hostgen same "$g/gen_input.c" "$g/mola_q8.c"
[ $rc -eq 0 ] && grep -q ': same$' "$tmp/same.out" && ok=1 || ok=0
[ $ok -eq 1 ] && echo "ok cortexm-gen-host ($(grep '^gen checksum' "$tmp/same.out"))" || { cat "$tmp/same.out"; echo "FAIL cortexm-gen-host (status $rc)"; }
sed 's/^const uint32_t gen_seed = .*/const uint32_t gen_seed = 8u;/' "$g/gen_input.c" >"$tmp/seed8.c"
hostgen seed8 "$tmp/seed8.c" "$g/mola_q8.c"
[ $rc -eq 1 ] && grep -q 'DIFFERENT' "$tmp/seed8.out" && echo "ok cortexm-gen-other-seed-fails" || { cat "$tmp/seed8.out"; echo "FAIL cortexm-gen-other-seed-fails (status $rc)"; }
# one weight byte of the flash image: line 30000 of the array (the denoiser's weights), its first value + 1 (mod 256)
awk 'NR == 30000 && /^[0-9]/ { split($0, a, ","); a[1] = (a[1] + 1) % 256; s = a[1]; for (i = 2; i <= length(a); i++) s = s "," a[i]; print s; next } { print }' \
  "$g/mola_q8.c" >"$tmp/q8.c"
if cmp -s "$g/mola_q8.c" "$tmp/q8.c"; then echo "FAIL cortexm-gen-model-byte-fails (the patch did not apply)"; else
  hostgen q8 "$g/gen_input.c" "$tmp/q8.c"
  [ $rc -eq 1 ] && grep -q 'DIFFERENT' "$tmp/q8.out" && echo "ok cortexm-gen-model-byte-fails" || { cat "$tmp/q8.out"; echo "FAIL cortexm-gen-model-byte-fails (status $rc)"; }
fi
