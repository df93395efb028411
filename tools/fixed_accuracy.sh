#!/bin/sh
# tools/fixed_accuracy.sh [BUILD] — accuracy of the integer engine against the
# float reference, as the markdown table of doc/fixed-point-measured.md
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
# Q16 latent), one encode of its output and the integer joints of it, for each .q8 given;
# for a .q8 with the denoiser also "/ FNV-1a" of one guided denoiser call (t 499, cfg 11)
# and a 5-step guided generation (seed 7, L = 50: latent and decoded motion).
#
# tools/fixed_accuracy.sh --dit BUILD [MODEL] [CORPUS] : the integer denoiser and
# generation against the float reference on MODEL (default models/mola-small.safetensors),
# quantised on `mola synth --count 200` (mola quantize defaults: 16 clips x 50 guided steps
# for the denoiser); captions: the first caption of the first 50 clips of CORPUS/test.txt
# (default /tmp/mola/b3/corpus, else a `mola synth --count 400` corpus), their text
# embeddings from the float model's built-in encoder (mola generate --text writes
# text_emb.npy).  Prints a markdown table:
#   guided call SQNR : mola denoise --cfg <model guidance> on caption i's float z0 noised
#                      to t_i (the 50 DDIM timesteps 999, 979, ..., 19 in turn; noise numpy
#                      seed 2), float vs .q8, 10 log10(sum ref^2 / sum err^2) over the 50
#                      calls (and the worst call); also the conditional pass alone
#   generation       : mola generate --seed i --length 196 (L = 50), float vs .q8, the same
#                      initial noise; mean |joints_float - joints_q8| over frames, joints and
#                      the 50 captions in cm (and the worst caption), final latent SQNR
#   int8 activations : the same calls on a .q8 quantised with --dit-act-bits 8 (scales
#                      max|x|/127 in every tensor but the residual stream: what s8 costs)
#   host wall time   : the 50 float and the 50 integer generate commands, seconds each
#   footprint        : .q8 bytes, the deployable image (the .q8 without the encoder, mola
#                      quantize --no-encoder) and the arenas printed by mola info
# SYNTH_FAMILIES: the family set of the `mola synth` corpora made here (default v1, the
# committed model's corpus; doc/data.md).
set -eu
if [ "${1:-}" = "--dit" ]; then
    BUILD=${2:-build}
    M=${3:-models/mola-small.safetensors}
    CORPUS=${4:-/tmp/mola/b3/corpus}
    MOLA=$BUILD/mola
    PY=/usr/bin/python3
    [ -x "$MOLA" ] || { echo "build $MOLA first (make BUILD=$BUILD)" >&2; exit 2; }
    TMP=$(mktemp -d /tmp/mola_fxd.XXXXXX)
    trap 'rm -rf "$TMP"' EXIT
    "$MOLA" --quiet synth --families "${SYNTH_FAMILIES:-v1}" --out "$TMP/calib" --count 200 >/dev/null
    if [ ! -f "$CORPUS/test.txt" ]; then
        CORPUS=$TMP/corpus
        "$MOLA" --quiet synth --families "${SYNTH_FAMILIES:-v1}" --out "$CORPUS" --count 400 --seed 11 >/dev/null
    fi
    now() { date +%s.%N; }
    t0=$(now)
    # FXA_QFLAGS: extra mola quantize flags (e.g. --dit-clips 64) for both images
    "$MOLA" --quiet quantize --model "$M" --calib "$TMP/calib" --out "$TMP/m.q8" ${FXA_QFLAGS:-} 2>/dev/null
    tq=$(echo "$(now) - $t0" | bc)
    # the same with int8 resolution in every non-residual tensor (the measurement behind "why s16")
    "$MOLA" --quiet quantize --model "$M" --calib "$TMP/calib" --out "$TMP/m8.q8" --dit-act-bits 8 ${FXA_QFLAGS:-} 2>/dev/null
    cfg=$("$MOLA" info "$M" | sed -n 's/.*guidance \([0-9.]*\).*/\1/p')
    head -50 "$CORPUS/test.txt" >"$TMP/names"
    i=0 tf=0 tx=0
    while read -r n; do
        cap=$(head -1 "$CORPUS/texts/$n.txt" | cut -d'#' -f1)
        a=$(now)
        "$MOLA" --quiet generate --model "$M" --text "$cap" --seed $i --length 196 --out "$TMP/f$i" 2>/dev/null
        b=$(now)
        "$MOLA" --quiet generate --model "$TMP/m.q8" --text-emb "$TMP/f$i/text_emb.npy" --seed $i --length 196 --out "$TMP/q$i"
        c=$(now)
        tf=$(echo "$tf + $b - $a" | bc)
        tx=$(echo "$tx + $c - $b" | bc)
        i=$((i + 1))
    done <"$TMP/names"
    "$PY" - "$TMP" "$i" <<'PYEOF'
import sys, math, numpy as np
tmp, n = sys.argv[1], int(sys.argv[2])
# the scaled-linear alpha_bar of ref/infer/sampler.c (float64 here: it only sets the noise level)
ab = np.cumprod(1 - np.linspace(math.sqrt(0.00085), math.sqrt(0.012), 1000) ** 2)
ts = [round(1000 - k * 1000 / n) - 1 for k in range(n)]
rng = np.random.default_rng(2)
for i, t in enumerate(ts):
    z = np.load(f"{tmp}/f{i}/latent.npy")
    z = math.sqrt(ab[t]) * z + math.sqrt(1 - ab[t]) * rng.standard_normal(z.shape)
    np.save(f"{tmp}/z{i}.npy", z.astype(np.float32))
open(f"{tmp}/ts", "w").write(" ".join(map(str, ts)))
PYEOF
    k=0
    for t in $(cat "$TMP/ts"); do
        for mm in f q 8; do
            mod=$M
            [ $mm = q ] && mod=$TMP/m.q8
            [ $mm = 8 ] && mod=$TMP/m8.q8
            "$MOLA" --quiet denoise --model "$mod" --latent "$TMP/z$k.npy" --timestep "$t" --text-emb "$TMP/f$k/text_emb.npy" --cfg "$cfg" --out "$TMP/d$mm$k.npy"
            "$MOLA" --quiet denoise --model "$mod" --latent "$TMP/z$k.npy" --timestep "$t" --text-emb "$TMP/f$k/text_emb.npy" --out "$TMP/c$mm$k.npy"
        done
        k=$((k + 1))
    done
    "$MOLA" info "$TMP/m.q8" >"$TMP/info"
    bytes=$(wc -c <"$TMP/m.q8")
    gen=$(sed -n 's/^arena generation (L=50.* = \([0-9]*\) bytes.*/\1/p' "$TMP/info")
    dit=$(sed -n 's/^arena guided denoiser call (L=50): \([0-9]*\) bytes.*/\1/p' "$TMP/info")
    wb=$(sed -n 's/^weight bytes: \([0-9]* VAE + [0-9]* denoiser\).*/\1/p' "$TMP/info")
    dep=$(sed -n 's/^flash deployable .*image): \([0-9]* bytes ([0-9.]* KiB)\).*: \([a-zA-Z ]*\) (\(.*\))$/\1, 1 MiB target \2, \3/p' "$TMP/info")
    "$PY" - "$TMP" "$i" "$M" "$bytes" "$gen" "$dit" "$tf" "$tx" "$cfg" "$wb" "$tq" "$dep" <<'PYEOF'
import sys, numpy as np
tmp, n, model, nbytes, gen, dit, tf, tx, cfg, wb, tq, dep = sys.argv[1:13]
n = int(n)
def acc(pairs):
    s = e = 0.0
    worst = 1e9
    for a, b in pairs:
        a = a.astype(np.float64); b = b.astype(np.float64)
        s += (a ** 2).sum(); e += ((a - b) ** 2).sum()
        worst = min(worst, 10 * np.log10((a ** 2).sum() / max(((a - b) ** 2).sum(), 1e-30)))
    return 10 * np.log10(s / e), worst
ld = lambda p: np.load(f"{tmp}/{p}")
g, gw = acc([(ld(f"df{k}.npy"), ld(f"dq{k}.npy")) for k in range(n)])
c, cw = acc([(ld(f"cf{k}.npy"), ld(f"cq{k}.npy")) for k in range(n)])
g8, g8w = acc([(ld(f"df{k}.npy"), ld(f"d8{k}.npy")) for k in range(n)])
c8, c8w = acc([(ld(f"cf{k}.npy"), ld(f"c8{k}.npy")) for k in range(n)])
l, lw = acc([(ld(f"f{i}/latent.npy"), ld(f"q{i}/latent.npy")) for i in range(n)])
je = [100 * np.linalg.norm(ld(f"f{i}/joints.npy") - ld(f"q{i}/joints.npy"), axis=-1).mean() for i in range(n)]
print("| quantity | value |")
print("|---|---|")
print(f"| model | {model} ({n} captions, cfg {cfg}) |")
print(f"| one guided denoiser call, SQNR (all {n} calls / worst call) | {g:.1f} dB / {gw:.1f} dB |")
print(f"| one conditional pass, SQNR (all / worst) | {c:.1f} dB / {cw:.1f} dB |")
print(f"| the same with int8 resolution in the non-residual activations (--dit-act-bits 8): guided / conditional | {g8:.1f} dB / {c8:.1f} dB (worst {g8w:.1f} / {c8w:.1f}) |")
print(f"| generation (50 guided DDIM steps, same seed), final latent SQNR (all / worst) | {l:.1f} dB / {lw:.1f} dB |")
print(f"| generation, mean joint error over {n} captions (196 frames) | {np.mean(je):.2f} cm (median {np.median(je):.2f}, worst caption {np.max(je):.2f}) |")
print(f"| host wall time per generate command, float / integer | {float(tf)/n:.2f} s / {float(tx)/n:.2f} s |")
print(f"| mola quantize (calibration included) | {float(tq):.1f} s |")
print(f"| flash (.q8 bytes) | {nbytes} ({wb}) |")
print(f"| flash, deployable image (generation + editing: the .q8 without the encoder, --no-encoder) | {dep} |")
print(f"| arena, one guided denoiser call (L = 50) | {dit} bytes ({int(dit)/1024:.1f} KiB) |")
print(f"| RAM for generation (arena + motion out + latent, L = 50) | {gen} bytes ({int(gen)/1024:.1f} KiB) |")
PYEOF
    exit 0
fi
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
    if (!(m.parts & MOLA_PART_DENOISER)) {
        printf("%08x\n", h);
        return 0;
    }
    /* the denoiser: one guided call and a 5-step guided generation (L = 50, cfg 11) */
    static int32_t tq[4096], eps[16 * 50], lat[16 * 50];
    for (int i = 0; i < m.cfg.dit_dim; i++) {
        s = s * 6364136223846793005ull + 1442695040888963407ull;
        tq[i] = (int32_t)((s >> 33) % 131072) - 65536;
    }
    uint32_t g = 2166136261u;
    if (fxq_dit_guided(&m, eps, z, 499, tq, 11 << 16, 50, arena, sizeof arena)) return 1;
    g = fnv(g, eps, sizeof(int32_t) * m.cfg.latent_dim * 50);
    if (fxq_generate(&m, mo, lat, tq, 50, 5, 11 << 16, 7, NULL, arena, sizeof arena)) return 1;
    g = fnv(g, lat, sizeof(int32_t) * m.cfg.latent_dim * 50);
    g = fnv(g, mo, sizeof mo);
    printf("%08x / %08x\n", h, g);
    return 0;
}
CEOF
    SRC="fixed/model.c fixed/vae.c fixed/motion.c fixed/dit.c fixed/sampler.c fixed/kernels_s16.c fixed/kernels_elem.c fixed/kernels_attn.c fixed/kernels_bf.c fixed/kernels_math.c fixed/kernels_sched.c arch/mola_arch.c"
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
"$MOLA" --quiet synth --families "${SYNTH_FAMILIES:-v1}" --out "$TMP/calib" --count 200 >/dev/null

MODELS=""
for f in models/*.safetensors; do [ -e "$f" ] && "$MOLA" info "$f" >/dev/null 2>&1 && MODELS="$MODELS $f"; done  # MoLA models only (not the evaluator)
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
