#!/bin/sh
# cli_data.sh BUILD — `mola synth`, `mola render`, `mola import`: outputs,
# determinism, and refusals of bad input (exit 2, one line on stderr, no
# output file).  Prints "ok NAME" / "FAIL NAME" lines.
build=${1:-build}
MOLA=${MOLA:-$build/mola}
CMU=../shared/data/cmu-mocap
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT INT TERM

. tests/lib_cli.sh
fail() { echo "FAIL $1${2:+: $2}"; }

# refuse NAME OUTFILE CMD...: exit 2, exactly one line on stderr starting "mola ", no OUTFILE
refuse() {
  name=$1; out=$2; shift 2
  "$@" >"$tmp/o" 2>"$tmp/e"; rc=$?
  lines=$(wc -l <"$tmp/e")
  if [ "$rc" -eq 2 ] && [ "$lines" -eq 1 ] && grep -q '^mola ' "$tmp/e" && [ ! -e "$out" ]; then ok "$name"
  else fail "$name" "rc=$rc lines=$lines $(head -c 200 "$tmp/e")"; fi
}

# synth: a corpus, its summary, byte-identical for a seed
# (52 clips: 2 of each of the 26 families of the default set v2)
if $MOLA synth --out "$tmp/a" --count 52 --seed 5 --quiet >"$tmp/sum" 2>"$tmp/e" &&
   $MOLA synth --out "$tmp/b" --count 52 --seed 5 --threads 1 --quiet >/dev/null 2>&1; then
  if diff -r "$tmp/a" "$tmp/b" >/dev/null; then ok synth_deterministic; else fail synth_deterministic; fi
  n=$(ls "$tmp/a/new_joint_vecs" | wc -l); t=$(ls "$tmp/a/texts" | wc -l)
  if [ "$n" -eq 52 ] && [ "$t" -eq 52 ] && [ -s "$tmp/a/Mean.npy" ] && [ -s "$tmp/a/Std.npy" ] &&
     [ "$(cat "$tmp/a/train.txt" "$tmp/a/val.txt" "$tmp/a/test.txt" | sort | uniq | wc -l)" -eq 52 ]; then
    ok synth_files; else fail synth_files "$n clips, $t texts"; fi
  if grep -q 'foot skate' "$tmp/sum" && grep -q 'kick  *2$' "$tmp/sum" && grep -q 'crawl  *2$' "$tmp/sum" &&
     grep -q 'family set v2 (26 families)' "$tmp/sum" && [ "$(grep -c '^  [a-z_]*  *2$' "$tmp/sum")" -eq 26 ]; then
    ok synth_summary; else fail synth_summary "$(cat "$tmp/sum")"; fi
  if ! grep -qv '#.*#0\.0#0\.0$' "$tmp/a/texts/000003.txt" && grep -q '/VERB' "$tmp/a/texts/000003.txt"; then
    ok synth_caption_format; else fail synth_caption_format "$(head -1 "$tmp/a/texts/000003.txt")"; fi
else
  fail synth_runs "$(cat "$tmp/e")"
fi
# the v1 set (the committed model's corpus): 17 families, and the same motions as v2's
if $MOLA synth --out "$tmp/v1" --count 34 --seed 5 --families v1 --quiet >"$tmp/sum1" 2>"$tmp/e" &&
   grep -q 'kick  *2$' "$tmp/sum1" && ! grep -q crawl "$tmp/sum1" && grep -q 'family set v1 (17 families)' "$tmp/sum1" &&
   cmp -s "$tmp/v1/new_joint_vecs/000016.npy" "$tmp/a/new_joint_vecs/000016.npy" &&
   ! cmp -s "$tmp/v1/new_joint_vecs/000017.npy" "$tmp/a/new_joint_vecs/000017.npy"; then
  ok synth_families_v1; else fail synth_families_v1 "$(cat "$tmp/e")"; fi
# --list: the families with an example caption, nothing written
if $MOLA synth --list >"$tmp/list" 2>"$tmp/e" && [ "$(grep -c '^  *[0-9][0-9]* [a-z_]' "$tmp/list")" -eq 26 ] &&
   grep -q ' sit_down  *a' "$tmp/list" && grep -q ' dance_step .*danc' "$tmp/list" &&
   [ "$($MOLA synth --list --families v1 | grep -c '^  *[0-9][0-9]* [a-z_]')" -eq 17 ]; then
  ok synth_list; else fail synth_list "$(head -3 "$tmp/list") $(cat "$tmp/e")"; fi
refuse synth_bad_families "$tmp/d" $MOLA synth --out "$tmp/d" --count 3 --families v9
refuse synth_no_out "$tmp/d" $MOLA synth --count 3
$MOLA synth --out "$tmp/c" --count 52 --seed 6 --quiet >/dev/null 2>&1
if ! diff -r "$tmp/a" "$tmp/c" >/dev/null 2>&1; then ok synth_seed_matters; else fail synth_seed_matters; fi
refuse synth_not_empty "$tmp/a/000000" $MOLA synth --out "$tmp/a" --count 3
touch "$tmp/file"
refuse synth_under_a_file "$tmp/file/x" $MOLA synth --out "$tmp/file/x" --count 3
refuse synth_bad_count "$tmp/d" $MOLA synth --out "$tmp/d" --count 0
if [ "$(id -u)" -ne 0 ]; then
  mkdir "$tmp/ro"; chmod 555 "$tmp/ro"
  refuse synth_no_permission "$tmp/ro/x" $MOLA synth --out "$tmp/ro/x" --count 3
fi

# render: filmstrip, animation, control markers; refusals
J=$tmp/a/new_joints/000000.npy
if $MOLA render --joints "$J" --out "$tmp/f.svg" --every 8 --title "a walk" 2>"$tmp/e" &&
   head -c 200 "$tmp/f.svg" | grep -q '<svg' && tail -c 10 "$tmp/f.svg" | grep -q '</svg>'; then ok render_filmstrip
else fail render_filmstrip "$(cat "$tmp/e")"; fi
if $MOLA render --joints "$J" --out "$tmp/g.svg" --animate 2>"$tmp/e" && grep -q 'repeatCount="indefinite"' "$tmp/g.svg"; then
  ok render_animate; else fail render_animate "$(cat "$tmp/e")"; fi
if $MOLA render --joints "$J" --out "$tmp/h.svg" --control "$J" 2>"$tmp/e" && grep -q '#9b00c8' "$tmp/h.svg"; then
  ok render_control; else fail render_control "$(cat "$tmp/e")"; fi
refuse render_wrong_shape "$tmp/x.svg" $MOLA render --joints "$tmp/a/new_joint_vecs/000000.npy" --out "$tmp/x.svg"
refuse render_not_npy "$tmp/x.svg" $MOLA render --joints "$tmp/a/texts/000000.txt" --out "$tmp/x.svg"
refuse render_control_shape "$tmp/x.svg" $MOLA render --joints "$J" --control "$tmp/a/Mean.npy" --out "$tmp/x.svg"
refuse render_out_dir_missing "$tmp/nodir/x.svg" $MOLA render --joints "$J" --out "$tmp/nodir/x.svg"
refuse render_missing_flag "$tmp/x.svg" $MOLA render --joints "$J"

# import: BVH written by hand, CMU when present; refusals
cat >"$tmp/t.bvh" <<'BVH'
HIERARCHY
ROOT Hips
{
 OFFSET 0 0 0
 CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
 JOINT LeftUpLeg { OFFSET 10 0 0 CHANNELS 3 Zrotation Xrotation Yrotation
  JOINT LeftLeg { OFFSET 0 -42 0 CHANNELS 3 Zrotation Xrotation Yrotation
   JOINT LeftFoot { OFFSET 0 -42 0 CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT LeftToeBase { OFFSET 0 -5 12 CHANNELS 3 Zrotation Xrotation Yrotation End Site { OFFSET 0 0 4 } } } } }
 JOINT RightUpLeg { OFFSET -10 0 0 CHANNELS 3 Zrotation Xrotation Yrotation
  JOINT RightLeg { OFFSET 0 -42 0 CHANNELS 3 Zrotation Xrotation Yrotation
   JOINT RightFoot { OFFSET 0 -42 0 CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT RightToeBase { OFFSET 0 -5 12 CHANNELS 3 Zrotation Xrotation Yrotation End Site { OFFSET 0 0 4 } } } } }
 JOINT Spine { OFFSET 0 10 0 CHANNELS 3 Zrotation Xrotation Yrotation
  JOINT Spine1 { OFFSET 0 12 0 CHANNELS 3 Zrotation Xrotation Yrotation
   JOINT Spine2 { OFFSET 0 12 0 CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Neck { OFFSET 0 16 0 CHANNELS 3 Zrotation Xrotation Yrotation
     JOINT Head { OFFSET 0 10 0 CHANNELS 3 Zrotation Xrotation Yrotation End Site { OFFSET 0 12 0 } } }
    JOINT LeftShoulder { OFFSET 4 12 0 CHANNELS 3 Zrotation Xrotation Yrotation
     JOINT LeftArm { OFFSET 12 0 0 CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT LeftForeArm { OFFSET 0 -28 0 CHANNELS 3 Zrotation Xrotation Yrotation
       JOINT LeftHand { OFFSET 0 -25 0 CHANNELS 3 Zrotation Xrotation Yrotation End Site { OFFSET 0 -8 0 } } } } }
    JOINT RightShoulder { OFFSET -4 12 0 CHANNELS 3 Zrotation Xrotation Yrotation
     JOINT RightArm { OFFSET -12 0 0 CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT RightForeArm { OFFSET 0 -28 0 CHANNELS 3 Zrotation Xrotation Yrotation
       JOINT RightHand { OFFSET 0 -25 0 CHANNELS 3 Zrotation Xrotation Yrotation End Site { OFFSET 0 -8 0 } } } } } } } }
}
MOTION
Frames: 12
Frame Time: 0.05
BVH
for t in 0 1 2 3 4 5 6 7 8 9 10 11; do
  printf '0 94 %d 0 0 0' $((t * 6)) >>"$tmp/t.bvh"
  for k in $(seq 21); do printf ' 0 0 0' >>"$tmp/t.bvh"; done
  echo >>"$tmp/t.bvh"
done
if $MOLA import --bvh "$tmp/t.bvh" --out "$tmp/t.npy" --joints "$tmp/tj.npy" --quiet 2>"$tmp/e" &&
   [ "$(head -c 128 "$tmp/t.npy" | grep -ao "'shape': ([0-9]*, [0-9]*)")" = "'shape': (11, 263)" ] &&
   [ "$(head -c 128 "$tmp/tj.npy" | grep -ao "'shape': ([0-9]*, [0-9]*, [0-9]*)")" = "'shape': (12, 22, 3)" ]; then
  ok import_bvh; else fail import_bvh "$(cat "$tmp/e")"; fi
head -c 3000 "$tmp/t.bvh" >"$tmp/trunc.bvh"
refuse import_bvh_truncated "$tmp/u.npy" $MOLA import --bvh "$tmp/trunc.bvh" --out "$tmp/u.npy"
sed 's/LeftHand/LeftPaw/' "$tmp/t.bvh" >"$tmp/nohand.bvh"
refuse import_bvh_missing_joint "$tmp/u.npy" $MOLA import --bvh "$tmp/nohand.bvh" --out "$tmp/u.npy"
refuse import_both_kinds "$tmp/u.npy" $MOLA import --bvh "$tmp/t.bvh" --amc x.amc --out "$tmp/u.npy"
refuse import_nothing "$tmp/u.npy" $MOLA import --out "$tmp/u.npy"
if [ -f "$CMU/02/02.asf" ]; then
  if $MOLA import --asf "$CMU/02/02.asf" --amc "$CMU/02/02_01.amc" --out "$tmp/w.npy" --joints "$tmp/wj.npy" --quiet 2>"$tmp/e" &&
     [ "$(head -c 128 "$tmp/w.npy" | grep -ao "'shape': ([0-9]*, [0-9]*)")" = "'shape': (57, 263)" ]; then
    ok import_cmu; else fail import_cmu "$(cat "$tmp/e")"; fi
  head -c 20000 "$CMU/02/02_01.amc" >"$tmp/trunc.amc"
  refuse import_amc_truncated "$tmp/u.npy" $MOLA import --asf "$CMU/02/02.asf" --amc "$tmp/trunc.amc" --out "$tmp/u.npy"
  sed '0,/^root .*/s//root 1 2 3 4 5 6 7/' "$CMU/02/02_01.amc" >"$tmp/extra.amc"
  refuse import_amc_too_many_values "$tmp/u.npy" $MOLA import --asf "$CMU/02/02.asf" --amc "$tmp/extra.amc" --out "$tmp/u.npy"
  refuse import_amc_with_bvh_skeleton "$tmp/u.npy" $MOLA import --asf "$tmp/t.bvh" --amc "$CMU/02/02_01.amc" --out "$tmp/u.npy"
else
  echo "ok import_cmu # skipped: $CMU absent"
fi

# describe: the numbers of a walk say "forward"; bad joints are refused without output
if [ -f "$tmp/a/new_joints/000000.npy" ]; then
  if $MOLA describe --joints "$tmp/a/new_joints/000000.npy" --json "$tmp/d.json" >"$tmp/o" 2>"$tmp/e" &&
     grep -q 'forward' "$tmp/o" && grep -q '"forward_m": [0-9]' "$tmp/d.json" && grep -q '^left / right: foot max' "$tmp/o" &&
     grep -q '"reach_right_m": [0-9-]' "$tmp/d.json" && grep -q '"end_drop_m"' "$tmp/d.json"; then ok describe_walk
  else fail describe_walk "$(head -c 200 "$tmp/o" "$tmp/e")"; fi
  refuse describe_features_not_joints "$tmp/d2.json" $MOLA describe --joints "$tmp/a/new_joint_vecs/000000.npy" --json "$tmp/d2.json"
  refuse describe_missing "$tmp/d3.json" $MOLA describe --joints "$tmp/none.npy" --json "$tmp/d3.json"
  refuse describe_unwritable "$tmp/nodir/d.json" $MOLA describe --joints "$tmp/a/new_joints/000000.npy" --json "$tmp/nodir/d.json"
fi

# figures --loss: a training log becomes a plot with both curves; bad logs are refused
printf 'iter\tlr\tloss\tother\n0\t0.1\t2.0\t9\n1\t0.1\t1.0\t8\n2\t0.1\t0.5\t7\n' > "$tmp/l.tsv"
if $MOLA figures --out "$tmp/fig" --loss "$tmp/l.tsv" >/dev/null 2>"$tmp/e" && grep -q "mean of 100" "$tmp/fig/loss_l.svg" &&
   grep -q "l: loss over 3 iterations" "$tmp/fig/loss_l.svg"; then ok figures_loss; else fail figures_loss "$(cat "$tmp/e")"; fi
if $MOLA figures --out "$tmp/fig2" --loss "$tmp/l.tsv" --loss-column other >/dev/null 2>&1 &&
   grep -q "l: other over 3 iterations" "$tmp/fig2/loss_l.svg"; then ok figures_loss_column; else fail figures_loss_column; fi
refuse figures_loss_no_column "$tmp/fig3/loss_l.svg" $MOLA figures --out "$tmp/fig3" --loss "$tmp/l.tsv" --loss-column nope
printf 'iter\tlr\tloss\n' > "$tmp/h.tsv"
refuse figures_loss_no_rows "$tmp/fig4/loss_h.svg" $MOLA figures --out "$tmp/fig4" --loss "$tmp/h.tsv"
refuse figures_loss_missing "$tmp/fig5/loss_none.svg" $MOLA figures --out "$tmp/fig5" --loss "$tmp/none.tsv"
