#!/bin/sh
# tools/fixed_accuracy.sh [BUILD] — accuracy of the integer engine against the
# float reference (issue 7), as the markdown table of doc/fixed-point.md
# "Measured accuracy of the pipeline".
#
# For each model: quantise it on a synthetic HumanML3D-format corpus
# (mola synth --count 200, calibration), then
#   decoder SQNR  : 32 latents N(0, I) (B, 16, 50), numpy seed 1, float vs .q8 decode --raw,
#                   10 log10(sum ref^2 / sum err^2) over all features + flag
#   encoder SQNR  : mu of 32 corpus clips (the first 32 of all.txt, 196 frames or less)
#   joint error   : mean |joints(float decode) - joints(.q8 decode)| in cm over the 32
#                   decoded motions (both through the float recover_from_ric of mola joints)
# Models: every models/*.safetensors (the bundled model, when it exists), the small
# random model of the test vectors, and $FXA_EXTRA (a space-separated list).
# Prints the table on stdout; scratch in a temporary directory.
#
# tools/fixed_accuracy.sh --bitexact Q8... : compile a small harness over fixed/model.c,
# fixed/vae.c, fixed/motion.c and the kernels with gcc and clang at -O0 / -O2 (and clang
# UBSan) and print, per compiler, the FNV-1a of one decode (L = 50, fixed pseudo-random
# Q16 latent), one encode of its output and the integer joints of it, for each .q8 given.
set -eu
if [ "${1:-}" = "--bitexact" ]; then
    shift
    TMP=$(mktemp -d /tmp/mola_fxb.XXXXXX)
    trap 'rm -rf "$TMP"' EXIT
    cat >"$TMP/bx.c" <<'CEOF'
#include <stdio.h>
#include "model.h"
static uint8_t img[8 << 20] __attribute__((aligned(16)));
static uint8_t arena[4 << 20] __attribute__((aligned(16)));
static uint32_t fnv(uint32_t h, const void *p, size_t n)
{
    const uint8_t *b = p;
    for (size_t i = 0; i < n; i++) h = (h ^ b[i]) * 16777619u;
    return h;
}
int main(int argc, char **argv)
{
    FILE *f = fopen(argv[1], "rb");
    if (!f || argc < 2) return 1;
    size_t n = fread(img, 1, sizeof img, f);
    fclose(f);
    fxq_model m;
    const char *e = fxq_model_parse(&m, img, n);
    if (e) { puts(e); return 1; }
    static int32_t z[16 * 50], mu[16 * 50], lv[16 * 50], nq[200 * 264], fq[200 * 263], jq[200 * 22 * 3];
    static int16_t mo[200 * 264];
    uint64_t s = 12345;
    for (int i = 0; i < 16 * 50; i++) {
        s = s * 6364136223846793005ull + 1442695040888963407ull;
        z[i] = (int32_t)((s >> 33) % 400000) - 200000;
    }
    uint32_t h = 2166136261u;
    if (fxq_vae_decode(&m, mo, z, 50, arena, sizeof arena)) return 1;
    h = fnv(h, mo, sizeof mo);
    if (fxq_vae_encode(&m, mu, lv, mo, 200, arena, sizeof arena)) return 1;
    h = fnv(h, mu, sizeof mu);
    h = fnv(h, lv, sizeof lv);
    for (int i = 0; i < 200 * 264; i++) nq[i] = (int32_t)mo[i] * 4;
    fxq_denormalize(fq, nq, &m, 200, 264);
    fxq_recover_from_ric(jq, fq, 200, 22, 263);
    h = fnv(h, jq, sizeof jq);
    printf("%08x\n", h);
    return 0;
}
CEOF
    SRC="fixed/model.c fixed/vae.c fixed/motion.c fixed/kernels_s8.c fixed/kernels_s16.c fixed/kernels_attn.c fixed/kernels_math.c fixed/kernels_sched.c arch/mola_arch.c"
    hdr="| compiler |" sep="|---|"
    for q in "$@"; do hdr="$hdr $(basename "$q") |" sep="$sep---|"; done
    echo "$hdr"
    echo "$sep"
    for cc in "gcc -O0" "gcc -O2" "clang -O0" "clang -O2" "clang -O2 -fsanitize=undefined -fno-sanitize-recover=undefined"; do
        # shellcheck disable=SC2086
        $cc -std=c99 -Iarch -Ifixed "$TMP/bx.c" $SRC -o "$TMP/bx"
        row="| $cc |"
        for q in "$@"; do row="$row $("$TMP/bx" "$q") |"; done
        echo "$row"
    done
    exit 0
fi
BUILD=${1:-build}
MOLA=$BUILD/mola
PY=/usr/bin/python3
[ -x "$MOLA" ] || { echo "build $MOLA first (make BUILD=$BUILD)" >&2; exit 2; }
TMP=$(mktemp -d /tmp/mola_fxa.XXXXXX)
trap 'rm -rf "$TMP"' EXIT
"$MOLA" --quiet synth --out "$TMP/calib" --count 200 >/dev/null

MODELS=""
for f in models/*.safetensors; do [ -e "$f" ] && MODELS="$MODELS $f"; done
MODELS="$MODELS vectors/ref/small/model.safetensors ${FXA_EXTRA:-}"

"$PY" - "$TMP" <<'EOF'
import sys, numpy as np
tmp = sys.argv[1]
rng = np.random.default_rng(1)
np.save(f"{tmp}/lat.npy", rng.standard_normal((32, 16, 50)).astype(np.float32))
EOF

echo "| model | config | flash (.q8 bytes) | decoder SQNR (dB) | encoder mu SQNR (dB) | decoded joints, mean error (cm) |"
echo "|---|---|---|---|---|---|"
for M in $MODELS; do
    name=$(basename "$M" .safetensors)
    "$MOLA" --quiet quantize --model "$M" --calib "$TMP/calib" --out "$TMP/$name.q8"
    "$MOLA" --quiet decode --model "$M" --latent "$TMP/lat.npy" --out "$TMP/df.npy" --raw
    "$MOLA" --quiet decode --model "$TMP/$name.q8" --latent "$TMP/lat.npy" --out "$TMP/dq.npy" --raw
    "$MOLA" --quiet decode --model "$M" --latent "$TMP/lat.npy" --out "$TMP/dfs.npy"
    "$MOLA" --quiet decode --model "$TMP/$name.q8" --latent "$TMP/lat.npy" --out "$TMP/dqs.npy"
    "$MOLA" --quiet joints --model "$M" --features "$TMP/dfs.npy" --out "$TMP/jf.npy"
    "$MOLA" --quiet joints --model "$M" --features "$TMP/dqs.npy" --out "$TMP/jq.npy"
    "$PY" - "$TMP" "$TMP/calib" <<'EOF' >"$TMP/motion_list"
import sys, numpy as np
tmp, calib = sys.argv[1], sys.argv[2]
names = open(f"{calib}/all.txt").read().split()[:32]
mean, std = np.load(f"{calib}/Mean.npy"), np.load(f"{calib}/Std.npy")
for i, n in enumerate(names):
    x = np.load(f"{calib}/new_joint_vecs/{n}.npy")[:196]
    T = len(x) // 4 * 4
    m = np.concatenate([(x[:T] - mean) / std, np.ones((T, 1), np.float32)], 1).astype(np.float32)
    np.save(f"{tmp}/m{i}.npy", m)
    print(f"{tmp}/m{i}.npy")
EOF
    : >"$TMP/enc_pairs"
    i=0
    while read -r f; do
        "$MOLA" --quiet encode --model "$M" --motion "$f" --out "$TMP/ef$i.npy"
        "$MOLA" --quiet encode --model "$TMP/$name.q8" --motion "$f" --out "$TMP/eq$i.npy"
        echo "$TMP/ef$i.npy $TMP/eq$i.npy" >>"$TMP/enc_pairs"
        i=$((i + 1))
    done <"$TMP/motion_list"
    cfg=$("$MOLA" info "$M" | sed -n 's/^  vae: .*width \([0-9]*\), latent.*/VAE width \1/p')
    bytes=$(wc -c <"$TMP/$name.q8")
    "$PY" - "$TMP" "$name" "$cfg" "$bytes" <<'EOF'
import sys, numpy as np
tmp, name, cfg, nbytes = sys.argv[1:5]
def sqnr(a, b):
    return 10 * np.log10((a.astype(np.float64) ** 2).sum() / ((a.astype(np.float64) - b) ** 2).sum())
df, dq = np.load(f"{tmp}/df.npy"), np.load(f"{tmp}/dq.npy")
s_ref = s_err = 0.0
for line in open(f"{tmp}/enc_pairs"):
    a, b = [np.load(p).astype(np.float64) for p in line.split()]
    s_ref += (a ** 2).sum(); s_err += ((a - b) ** 2).sum()
jf, jq = np.load(f"{tmp}/jf.npy"), np.load(f"{tmp}/jq.npy")
je = np.linalg.norm(jf - jq, axis=-1).mean() * 100
print(f"| {name} | {cfg} | {nbytes} | {sqnr(df, dq):.1f} | {10*np.log10(s_ref/s_err):.1f} | {je:.2f} |")
EOF
done
