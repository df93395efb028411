#!/bin/sh
# eval_editing.sh — evaluation of motion editing (doc/editing.md).
#
#   tools/eval_editing.sh [-m MODEL] [-b MOLA] [-d DATA] [-k CLIPS] [-s STEPS] [-w WORK]
#
# Held-out controls: the pelvis trajectories of the first CLIPS (default 16)
# clips of the test split of DATA (a HumanML3D-format folder: test.txt,
# new_joints/ID.npy, texts/ID.txt; default: a procedural corpus made here
# with `mola synth --count 200 --seed 11`), each cut to at most the model's
# max_frames.  Each clip is generated with its caption (--text, when the
# model has a text encoder; else the zero text embedding, i.e. unconditional)
# once without guidance (--edit-scale 0) and with guidance for
# r in {1, 2, 3} and a few step sizes, same seed per clip.  Reported per
# configuration (means over the clips): kps_mean_err (m), traj_fail_20cm,
# traj_fail_50cm, kps_fail_20cm, kps_fail_50cm, foot-skate ratio
# (synth.h's count) and seconds per motion (the CLI's own timer).
# A second table: the release's zigzag control (100 frames) over 4 seeds.
# FID / R-precision are not computed yet (the evaluator-based protocol,
# `mola eval`, is done elsewhere).
# Prints markdown tables on stdout (doc/editing.md quotes them).
# SYNTH_FAMILIES: the family set of the `mola synth` corpora made here (default v1, the
# committed model's corpus; doc/data.md).
set -u
export LC_ALL=C
MOLA=build/mola
MODEL=${MOLA_MODEL:-models/mola-small.safetensors}
DATA=
K=16
STEPS=50
W=
while getopts m:b:d:k:s:w: o; do
  case $o in
  m) MODEL=$OPTARG ;; b) MOLA=$OPTARG ;; d) DATA=$OPTARG ;; k) K=$OPTARG ;; s) STEPS=$OPTARG ;; w) W=$OPTARG ;;
  *) echo "usage: $0 [-m MODEL] [-b MOLA] [-d DATA] [-k CLIPS] [-s STEPS] [-w WORK]" >&2; exit 2 ;;
  esac
done
[ -x "$MOLA" ] || { echo "eval_editing: $MOLA: no such executable (run make)" >&2; exit 2; }
[ -f "$MODEL" ] || { echo "eval_editing: $MODEL: no such model" >&2; exit 2; }
if [ -z "$W" ]; then W=$(mktemp -d /tmp/mola_eval_edit.XXXXXX); trap 'rm -rf "$W"' EXIT INT TERM; fi
mkdir -p "$W"
if [ -z "$DATA" ]; then
  DATA=$W/corpus
  "$MOLA" synth --families "${SYNTH_FAMILIES:-v1}" --out "$DATA" --count 200 --seed 11 --quiet >/dev/null || exit 2
fi
ZZ=../shared/data/mola-demo-controls/control_example_path_zigzag.npy  # the release's control (outside the repository)

info=$("$MOLA" info "$MODEL") || exit 2
maxf=$(printf '%s\n' "$info" | sed -n 's/.*frames \([0-9]*\)\.\.\([0-9]*\).*/\2/p')
minf=$(printf '%s\n' "$info" | sed -n 's/.*frames \([0-9]*\)\.\..*/\1/p')
dim=$(printf '%s\n' "$info" | sed -n 's/.*denoiser: dim \([0-9]*\).*/\1/p')
hastext=1
printf '%s\n' "$info" | grep -q 'text encoder: none' && hastext=0
# use captions only if this build's edit runs the text encoder
if [ "$hastext" -eq 1 ] && ! "$MOLA" edit --quiet --model "$MODEL" --text "a person walks" --control path:straight \
     --steps 1 --out "$W/probe" >/dev/null 2>&1; then hastext=0; fi
# the zero text embedding (D floats) for a model without a text encoder
{
  dict="{'descr': '<f4', 'fortran_order': False, 'shape': ($dim,), }"
  n=$(( ${#dict} + 11 )); pad=$(( (64 - n % 64) % 64 )); hl=$(( ${#dict} + pad + 1 ))
  printf '\223NUMPY\001\000'
  printf "\\$(printf '%03o' $((hl % 256)))\\$(printf '%03o' $((hl / 256)))"
  printf '%s' "$dict"; printf "%${pad}s" ''; printf '\n'
  head -c $((dim * 4)) /dev/zero
} >"$W/text0.npy"

# frames of a (T, 22, 3) float32 .npy from its header
frames() { head -c 128 "$1" | tr -d '\000' | sed -n "s/.*'shape': (\([0-9]*\),.*/\1/p"; }

CONFIGS="none:0:quadratic:1 q0.6:0.6:quadratic:1 q0.6:0.6:quadratic:2 q0.6:0.6:quadratic:3
q2:2:quadratic:1 q2:2:quadratic:2 q2:2:quadratic:3 c0.1:0.1:constant:1 c0.1:0.1:constant:2 c0.1:0.1:constant:3"

run() { # run OUT CONTROL LENGTH TEXT SEED SCALE MODE R
  out=$1 ctl=$2 len=$3 txt=$4 seed=$5 sc=$6 mode=$7 r=$8 tag=$9
  if [ "$hastext" -eq 1 ]; then set -- --text "$txt"; else set -- --text-emb "$W/text0.npy"; fi
  if [ -n "$len" ]; then set -- "$@" --length "$len"; fi
  "$MOLA" edit --quiet --model "$MODEL" "$@" --control "$ctl" --steps "$STEPS" --seed "$seed" --edit-scale "$sc" \
    --step-size "$mode" --repeats "$r" --out "$out" >/dev/null 2>"$W/err" || { echo "eval_editing: $(cat "$W/err")" >&2; return 1; }
  tr -d ' ",{}' <"$out/control_error.json" | awk -F: -v tag="$tag" 'NF == 2 { v[$1] = $2 }
    END { print tag, v["kps_mean_err"], v["traj_fail_20cm"], v["traj_fail_50cm"], v["kps_fail_20cm"], v["kps_fail_50cm"], v["skate_ratio"], v["seconds"] }' \
    >>"$W/rows"
}

: >"$W/rows"
i=0
for id in $(cat "$DATA/test.txt"); do
  [ "$i" -ge "$K" ] && break
  jf=$DATA/new_joints/$id.npy
  [ -f "$jf" ] || continue
  T=$(frames "$jf")
  N=$T; [ "$N" -gt "$maxf" ] && N=$maxf
  [ "$N" -lt "$minf" ] && continue
  cap=$(head -n 1 "$DATA/texts/$id.txt" 2>/dev/null | cut -d'#' -f1)
  [ -n "$cap" ] || cap="a person walks"
  for c in $CONFIGS; do
    IFS=: read -r name sc mode r <<EOF
$c
EOF
    run "$W/o" "path:$jf" "$N" "$cap" "$((100 + i))" "$sc" "$mode" "$r" "clip:$name:r$r" || exit 1
  done
  i=$((i + 1))
done
if [ -f "$ZZ" ]; then
  for seed in 1 2 3 4; do
    for c in $CONFIGS; do
      IFS=: read -r name sc mode r <<EOF
$c
EOF
      run "$W/o" "$ZZ" "" "a person walks in a zigzag" "$seed" "$sc" "$mode" "$r" "zz:$name:r$r" || exit 1
    done
  done
fi

table() { # table PREFIX TITLE
  echo "$2"
  echo
  echo "| guidance | r | kps_mean_err (m) | traj_fail_20cm | traj_fail_50cm | kps_fail_20cm | kps_fail_50cm | foot skate | s / motion |"
  echo "|---|---|---|---|---|---|---|---|---|"
  awk -v p="$1" 'index($1, p) == 1 { split($1, a, ":"); k = a[2] " | " substr(a[3], 2); if (!(k in n)) ord[++m] = k
      n[k]++; for (j = 2; j <= 8; j++) s[k, j] += $j }
    END { for (q = 1; q <= m; q++) { k = ord[q]; line = "| " k
            for (j = 2; j <= 8; j++) line = line sprintf(j == 8 ? " | %.2f" : (j == 2 ? " | %.3f" : " | %.3f"), s[k, j] / n[k])
            print line " |" } }' "$W/rows"
  echo
}
[ "$hastext" -eq 1 ] && textnote="captions (--text)" || textnote="the zero text embedding (unconditional)"
echo "model: $MODEL ($(printf '%s\n' "$info" | sed -n 's/^  denoiser: //p' | head -1)); steps $STEPS; cfg: the model's; text: $textnote"
echo "guidance: none = --edit-scale 0; qS = quadratic rho_t with --edit-scale S; cS = constant rho_t = S"
echo
table clip: "Held-out pelvis trajectories: $i test clips of $DATA (seed 100 + clip index)"
[ -f "$ZZ" ] && table zz: "The release's zigzag control (100 frames), seeds 1-4"
