#!/bin/sh
# cli_targets_tamper.sh BUILD — the device kernel suite sees a wrong device kernel: the library
# of m4f rebuilt with -DFX_TAMPER_DSP (fixed/kernels_dsp.c: the linear / conv1d output tiles
# floor instead of rounding) and of m55 with -DFX_TAMPER_MVE (fixed/kernels_mve.c: the same
# with a truncating VSHL), the kernel vectors run under qemu (conform.elf, cortexm/Makefile
# FX_DEFS=...); the tampered build must fail the linear_s16 vectors by name, every failure must
# be a vector of the tampered tiles' kernels (linear_s16, conv1d_s16) and name the fast kernel;
# the untampered build of the same target must pass them all (the report tests/cli_targets.sh
# leaves in BUILD/targets, or its image, when it is there, else built here).  With BUILD/targets/NAME there
# (tests/cli_targets.sh runs first), the tampered build is a copy of it with the one tampered
# file recompiled (FX_DEFS is not in the build's flags.txt), which keeps this script short.  Like tests/cli_targets.sh: only
# with the plain build and the Arm tools (tools/deps.sh targets), skipped otherwise, saying so.
# Prints "ok NAME" / "FAIL NAME" lines.
build=${1:-build}
MOLA=${MOLA:-$build/mola}
if nm "$MOLA" 2>/dev/null | grep -q __asan_init; then
  echo "# tamper-targets skipped: the sanitized build (the plain make test runs them)"; exit 0
fi
if ! /usr/bin/python3 -c 'import numpy' 2>/dev/null; then
  echo "# tamper-targets skipped: /usr/bin/python3 has no numpy (tools/fixed_vectors_to_c.py)"; exit 0
fi
ok()  { echo "ok $1"; }
bad() { echo "FAIL $1"; }
. cortexm/lib_targets.sh
tb=$build/tamper-targets
mkdir -p "$tb"

# check NAME FLAG FILE: the tampered suite fails linear_s16 by name, the plain one passes
check() {
  n=$1 flag=$2 file=$3
  miss=$(tgt_missing "$n")
  [ -z "$miss" ] || { echo "# tamper-targets-$n skipped: no $miss (sh tools/deps.sh targets)"; return; }
  rm -rf "$tb/t"
  if [ -f "$build/targets/$n/libmola_fixed.a" ] && [ -f "$build/targets/fx_vectors_data.c" ]; then
    mkdir -p "$tb/t"
    cp -a "$build/targets/$n" "$build/targets/fx_vectors_data.c" "$tb/t/"
    rm -f "$tb/t/$n/fixed/$file.o" "$tb/t/$n/conform.elf"
  fi
  if ! make -s -j2 -f cortexm/Makefile TARGET="$n" BUILD="$tb/t" FX_DEFS="-D$flag" "$tb/t/$n/conform.elf" \
       >"$tb/$n.t.log" 2>&1; then
    sed 's/^/# /' "$tb/$n.t.log" | tail -20; bad "tamper-targets-$n (the -D$flag build failed)"; return
  fi
  tgt_suite "$n" "$tb/t" conform kboard "" 300; rc=$?
  out=$tb/t/$n/conform.txt
  names=$(sed -n 's/^FAIL *[^ ]* *\([^ ]*\) .*/\1/p' "$out" | sort -u | tr '\n' ' ' | sed 's/ $//')
  nf=$(grep -c '^FAIL ' "$out"); nfast=$(grep '^FAIL ' "$out" | grep -c '(fast kernel)')
  # (gru_step_s16 runs the fast linear_s16: its vectors fail with it)
  others=$(printf '%s\n' $names | grep -vxE 'linear_s16|conv1d_s16|gru_step_s16' | tr '\n' ' ')
  if [ $rc -ne 0 ] && printf '%s\n' $names | grep -qx linear_s16 && [ -z "$others" ] && [ "$nf" -eq "$nfast" ]; then
    ok "tamper-targets-$n (-D$flag: $nf vectors fail as '(fast kernel)', kernels: $names; $SUITE)"
  else
    tgt_show_failure "$out"
    bad "tamper-targets-$n (-D$flag: status $rc, failing kernels '$names' ($nf, $nfast fast), want linear_s16 among them and no other than linear_s16 conv1d_s16 gru_step_s16)"
  fi
  # the plain build: the report of tests/cli_targets.sh, else this build without the flag
  plain=$build/targets/$n/conform.txt
  if [ ! -f "$plain" ] || ! tail -n 1 "$plain" | grep -q ' passed, 0 failed$'; then
    # its image when it is there (tests/cli_targets.sh removes m4f's report), else built here
    if [ -f "$build/targets/$n/conform.elf" ]; then
      mkdir -p "$tb/p/$n" && cp "$build/targets/$n/conform.elf" "$tb/p/$n/" &&
        tgt_suite "$n" "$tb/p" conform kboard "" 300 >/dev/null
    elif make -s -j2 -f cortexm/Makefile TARGET="$n" BUILD="$tb/p" "$tb/p/$n/conform.elf" >"$tb/$n.p.log" 2>&1; then
      tgt_suite "$n" "$tb/p" conform kboard "" 300 >/dev/null
    else
      sed 's/^/# /' "$tb/$n.p.log" | tail -20
    fi
    plain=$tb/p/$n/conform.txt
  fi
  if [ -f "$plain" ] && tail -n 1 "$plain" | grep -q ' passed, 0 failed$' && grep -q '^ok .* linear_s16 ' "$plain"; then
    ok "tamper-targets-$n-plain (without -D$flag: $(tail -n 1 "$plain"), linear_s16 included; $plain)"
  else
    bad "tamper-targets-$n-plain (without -D$flag: $(tail -n 1 "$plain" 2>/dev/null))"
  fi
}
check m4f FX_TAMPER_DSP kernels_dsp
check m55 FX_TAMPER_MVE kernels_mve
rm -rf "$tb/t" "$tb/p"
exit 0
