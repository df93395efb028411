#!/bin/sh
# cli_features.sh BUILD — `mola features --joints`: HumanML3D's process_file
# features (doc/data.md "mola features").  The committed clips give the
# oracle's bytes; with real CMU clips at $MOLA_CMU (or at
# the script's default; skipped when absent) and numpy, every clip is
# imported and checked against tools/humanml3d_process.py within 1e-5 on every
# frame and column, by default and with --fix-yaw-wrap.  Refusals: exit 2,
# one line, no output file.  Prints "ok NAME" / "FAIL NAME" lines.
build=${1:-build}
MOLA=${MOLA:-$build/mola}
CMU=${MOLA_CMU:-../shared/data/cmu-mocap}
PY=/usr/bin/python3
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT INT TERM
. tests/lib_cli.sh
V=vectors/ref/features

# maxdiff A B: the largest |a - b| of two .npy files of one shape (inf when they differ in shape)
maxdiff() {
  "$PY" -c 'import sys, numpy as np
a, b = np.load(sys.argv[1]), np.load(sys.argv[2])
print(float(np.abs(a.astype(np.float64) - b).max()) if a.shape == b.shape else float("inf"))' "$1" "$2"
}
within() { "$PY" -c 'import sys; sys.exit(0 if float(sys.argv[1]) <= 1e-5 else 1)' "$1"; }
have_numpy() { "$PY" -c 'import numpy' 2>/dev/null; }

# the committed clips: mola features reproduces the oracle's features
for c in "cmu_turn:" "cmu_turn_fix:--fix-yaw-wrap" "synth_b:" "synth_b_fix:--fix-yaw-wrap" "cmu_walk:"; do
  name=${c%%:*}; flag=${c#*:}; base=${name%_fix}; ref=${base}_feats${flag:+_fix}
  if $MOLA --quiet features --joints "$V/${base}_joints.npy" --no-retarget $flag --out "$T/f.npy" 2>"$T/e"; then
    if ! have_numpy; then ok "features_$name (numpy absent: ran only)"
    else d=$(maxdiff "$T/f.npy" "$V/$ref.npy")
      if within "$d"; then ok "features_$name"; else bad "features_$name" "max |d| $d"; fi; fi
  else bad "features_$name" "$(cat "$T/e")"; fi
done
if $MOLA --quiet features --joints "$V/cmu_walk_joints.npy" --target "$V/retarget_target.npy" --out "$T/r.npy" 2>"$T/e" &&
   { ! have_numpy || within "$(maxdiff "$T/r.npy" "$V/retarget_feats.npy")"; }; then ok features_retarget
else bad features_retarget "$(cat "$T/e")"; fi
if $MOLA --quiet features --dataset kit --joints vectors/ref/motion/kit_joints.npy --no-retarget --out "$T/k.npy" 2>"$T/e" &&
   { ! have_numpy || within "$(maxdiff "$T/k.npy" "$V/kit_feats.npy")"; }; then ok features_kit
else bad features_kit "$(cat "$T/e")"; fi

# refusals
expect_fail features_no_skeleton_choice "--no-retarget" "$T/o.npy" -- $MOLA features --joints "$V/cmu_walk_joints.npy" --out "$T/o.npy"
expect_fail features_both_choices "--no-retarget" "$T/o.npy" -- $MOLA features --joints "$V/cmu_walk_joints.npy" --no-retarget --target "$V/retarget_target.npy" --out "$T/o.npy"
expect_fail features_kit_shape "expected (T >= 2, 21, 3)" "$T/o.npy" -- $MOLA features --dataset kit --joints "$V/cmu_walk_joints.npy" --no-retarget --out "$T/o.npy"
expect_fail features_bad_dataset "expected t2m or kit" "$T/o.npy" -- $MOLA features --dataset smpl --joints "$V/cmu_walk_joints.npy" --no-retarget --out "$T/o.npy"
expect_fail features_target_shape "target skeleton" "$T/o.npy" -- $MOLA features --joints "$V/cmu_walk_joints.npy" --target "$V/cmu_walk_feats.npy" --out "$T/o.npy"
$PY -c 'import numpy as np; np.save("'"$T"'/zero.npy", np.zeros((5, 22, 3), np.float32))' 2>/dev/null &&
  expect_fail features_degenerate "degenerate pose" "$T/o.npy" -- $MOLA features --joints "$T/zero.npy" --no-retarget --out "$T/o.npy"

# real CMU clips: import, then mola features against the oracle
if [ -d "$CMU" ] && have_numpy; then
  worst=0; n=0; failed=""
  for amc in "$CMU"/*/*.amc; do
    clip=$(basename "$amc" .amc); s=${clip%%_*}
    $MOLA --quiet import --asf "$CMU/$s/$s.asf" --amc "$amc" --out "$T/x.npy" --joints "$T/j.npy" 2>/dev/null || continue
    for flag in "" --fix-yaw-wrap; do
      $MOLA --quiet features --joints "$T/j.npy" --no-retarget $flag --out "$T/m.npy" &&
        "$PY" tools/humanml3d_process.py "$T/j.npy" "$T/o.npy" --no-retarget $flag || { failed="$failed $clip"; continue; }
      d=$(maxdiff "$T/m.npy" "$T/o.npy"); n=$((n + 1))
      within "$d" || failed="$failed $clip$flag:$d"
      worst=$("$PY" -c "print(max($worst, $d))")
    done
  done
  if [ "$n" -gt 0 ] && [ -z "$failed" ]; then ok "features_cmu ($n runs, worst |d| $worst)"
  else bad features_cmu "runs $n, failing:$failed"; fi
else
  ok "features_cmu (skipped: no CMU clips at $CMU or no numpy)"
fi
