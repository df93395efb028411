#!/bin/sh
# make_features_vectors.sh — the vectors of tests/test_features.c (doc/data.md "mola features"):
# joints of two CMU clips (mola import --joints), of two procedural-corpus clips
# (family set v2, seed 1, clips 0 and 6), and the features HumanML3D's process_file
# makes of them, from the numpy oracle tools/humanml3d_process.py.
#   MOLA_CMU=DIR sh tools/make_features_vectors.sh   (DIR: the CMU subjects 02 and 03, ASF/AMC)
# Run from the repository root after make; then /usr/bin/python3 tools/make_manifest.py.
set -eu
CMU=${MOLA_CMU:-../shared/data/cmu-mocap}
OUT=vectors/ref/features
B=${BUILD:-build}
M=$B/mola
make -s BUILD="$B" "$B/mola" "$B/tests/test_features" >/dev/null
mkdir -p "$OUT"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$M" --quiet import --asf "$CMU/02/02.asf" --amc "$CMU/02/02_01.amc" --out "$tmp/x.npy" --joints "$OUT/cmu_walk_joints.npy"
"$M" --quiet import --asf "$CMU/03/03.asf" --amc "$CMU/03/03_04.amc" --out "$tmp/x.npy" --joints "$tmp/turn.npy"
MOLA_WRITE_VECTORS=1 "$B/tests/test_features" >/dev/null 2>&1 || true  # writes synth_{a,b}_joints.npy
/usr/bin/python3 - "$tmp/turn.npy" <<'PY'
import sys
import numpy as np
sys.path.insert(0, "tools")
import humanml3d_process as h
OUT = "vectors/ref/features"
turn = np.load(sys.argv[1])[:180]  # 03_04: its first turn past 180 degrees (frame 125)
np.save(f"{OUT}/cmu_turn_joints.npy", turn)
np.save(f"{OUT}/retarget_target.npy", turn[0])
def feats(tag, joints, sk, fix=False, tgt=None):
    f, _ = h.process_file(np.load(joints).astype(np.float64), sk, tgt, fix)
    np.save(f"{OUT}/{tag}_feats{'_fix' if fix else ''}.npy", f.astype(np.float32))
for tag in ["cmu_walk", "cmu_turn", "synth_a", "synth_b"]:
    feats(tag, f"{OUT}/{tag}_joints.npy", h.T2M)
for tag in ["cmu_turn", "synth_b"]:
    feats(tag, f"{OUT}/{tag}_joints.npy", h.T2M, fix=True)
feats("kit", "vectors/ref/motion/kit_joints.npy", h.KIT)
tgt = h.offsets_of(np.load(f"{OUT}/retarget_target.npy").astype(np.float64), h.T2M)
feats("retarget", f"{OUT}/cmu_walk_joints.npy", h.T2M, tgt=tgt)
PY
ls -l "$OUT"
