#!/bin/sh
# cli_fixed.sh BUILD — the .q8 side of the CLI: mola quantize on a
# synthetic corpus, --emit-c, and the integer engine behind encode / decode /
# info when --model is a .q8 (detected by magic, not by name); --raw-out;
# bad inputs (truncated / corrupted .q8, missing calibration folder, --raw-out
# with a float model) -> exit 2, one error line, no output file.
# Prints "ok NAME" / "FAIL NAME".
build=${1:-build}
MOLA=${MOLA:-$build/mola}
PY=/usr/bin/python3
V=vectors/ref/small
M=$V/model.safetensors
T=$(mktemp -d /tmp/mola_cli_fixed.XXXXXX)
trap 'rm -rf "$T"' EXIT INT TERM
export LC_ALL=C

. tests/lib_cli.sh

"$MOLA" --quiet synth --out "$T/calib" --count 24 >/dev/null 2>&1 || bad synth
if "$MOLA" --quiet quantize --model $M --calib "$T/calib" --out "$T/m.q8" --emit-c "$T/emit" 2>"$T/err"; then
  ok quantize
else
  bad quantize "$(cat "$T/err")"
fi
# the emitted C array holds exactly the .q8 bytes
n=$(wc -c <"$T/m.q8")
if grep -q "mola_q8_model_size = $n;" "$T/emit/mola_q8.c" && [ -s "$T/emit/mola_q8.h" ]; then ok emit_c; else bad emit_c; fi
# a .q8 under a .safetensors name is still a .q8 (magic, not name)
cp "$T/m.q8" "$T/disguised.safetensors"
"$MOLA" info "$T/disguised.safetensors" >"$T/info" 2>&1 && grep -q "arena decode" "$T/info" && ok info_q8_by_magic || bad info_q8_by_magic
"$MOLA" --quiet decode --model "$T/m.q8" --latent $V/dec_latent.npy --out "$T/d.npy" --raw --raw-out "$T/d_raw.npy" 2>"$T/err" || bad decode_q8 "$(cat "$T/err")"
"$MOLA" --quiet encode --model "$T/m.q8" --motion $V/enc_motion.npy --out "$T/e.npy" --raw-out "$T/e_raw.npy" 2>"$T/err" || bad encode_q8 "$(cat "$T/err")"
"$MOLA" --quiet encode --model "$T/m.q8" --motion $V/enc_motion.npy --out "$T/s.npy" --sample --seed 3 2>"$T/err" || bad encode_q8_sample "$(cat "$T/err")"
"$MOLA" --quiet joints --model "$T/m.q8" --features $V/joints_features.npy --out "$T/j.npy" --raw-out "$T/j_raw.npy" 2>"$T/err" || bad joints_q8 "$(cat "$T/err")"
"$PY" - "$T" $V <<'PYEOF'
import sys, numpy as np
t, v = sys.argv[1], sys.argv[2]
def sqnr(a, b): return 10 * np.log10((a.astype(float) ** 2).sum() / ((a.astype(float) - b) ** 2).sum())
d, r, raw = np.load(f"{t}/d.npy"), np.load(f"{v}/dec_raw.npy"), np.load(f"{t}/d_raw.npy")
print("ok decode_q8_vs_torch" if d.shape == r.shape and sqnr(r, d) >= 30 else f"FAIL decode_q8_vs_torch {sqnr(r, d):.1f} dB")
print("ok decode_raw_out_int16" if raw.dtype == np.int16 and raw.shape == d.shape else "FAIL decode_raw_out_int16")
e, mu, eraw = np.load(f"{t}/e.npy"), np.load(f"{v}/enc_mu.npy"), np.load(f"{t}/e_raw.npy")
print("ok encode_q8_vs_torch" if sqnr(mu, e) >= 30 else f"FAIL encode_q8_vs_torch {sqnr(mu, e):.1f} dB")
print("ok encode_raw_out_q16" if eraw.dtype == np.int32 and np.array_equal(eraw / 65536.0, e.astype(float)) else "FAIL encode_raw_out_q16")
s = np.load(f"{t}/s.npy")
print("ok encode_q8_sample" if s.shape == e.shape and np.isfinite(s).all() and not np.array_equal(s, e) else "FAIL encode_q8_sample")
j, jr, jraw = np.load(f"{t}/j.npy"), np.load(f"{v}/joints_out.npy"), np.load(f"{t}/j_raw.npy")
print("ok joints_q8_vs_torch" if j.shape == jr.shape and np.abs(j - jr).max() < 1e-3 else "FAIL joints_q8_vs_torch")
print("ok joints_raw_out_q16" if jraw.dtype == np.int32 and np.array_equal(jraw / 65536.0, j.astype(float)) else "FAIL joints_raw_out_q16")
PYEOF
# bad inputs
head -c 1000 "$T/m.q8" >"$T/trunc.q8"
expect_fail q8_truncated trunc.q8 "$T/o.npy" -- "$MOLA" decode --model "$T/trunc.q8" --latent $V/dec_latent.npy --out "$T/o.npy"
cp "$T/m.q8" "$T/ver.q8"
printf '\007' | dd of="$T/ver.q8" bs=1 seek=8 conv=notrunc 2>/dev/null
expect_fail q8_bad_version ver.q8 "$T/o.npy" -- "$MOLA" decode --model "$T/ver.q8" --latent $V/dec_latent.npy --out "$T/o.npy"
cp "$T/m.q8" "$T/rnd.q8"
printf '\002' | dd of="$T/rnd.q8" bs=1 seek=12 conv=notrunc 2>/dev/null
expect_fail q8_other_rounding rnd.q8 "$T/o.npy" -- "$MOLA" encode --model "$T/rnd.q8" --motion $V/enc_motion.npy --out "$T/o.npy"
expect_fail quantize_no_calib nonexistent "$T/o.q8" -- "$MOLA" quantize --model $M --calib "$T/nonexistent" --out "$T/o.q8"
expect_fail raw_out_float_model raw-out "$T/o.npy" -- "$MOLA" decode --model $M --latent $V/dec_latent.npy --out "$T/o.npy" --raw-out "$T/r.npy"
expect_fail q8_latent_wrong_shape enc_motion "$T/o.npy" -- "$MOLA" decode --model "$T/m.q8" --latent $V/enc_motion.npy --out "$T/o.npy"

# ---- the integer denoiser, CFG, DDIM, generation (.q8 version 2) ----
Q=vectors/fixed/dit/small.q8
"$MOLA" info "$T/m.q8" >"$T/info" 2>&1
grep -q "parts: vae denoiser" "$T/info" && grep -q "arena generation (L=50" "$T/info" && grep -q "weight bytes:" "$T/info" \
  && ok info_q8_denoiser || bad info_q8_denoiser "$(cat "$T/info")"
"$MOLA" --quiet denoise --model "$T/m.q8" --latent $V/den_zt.npy --timestep 57 --text-emb $V/den_text.npy --cfg 11 \
  --out "$T/eps.npy" --raw-out "$T/eps_raw.npy" 2>"$T/err" || bad denoise_q8 "$(cat "$T/err")"
"$MOLA" --quiet denoise --model "$T/m.q8" --latent $V/den_zt.npy --timestep 999 --text-emb $V/den_text.npy \
  --out "$T/eps999.npy" 2>"$T/err" || bad denoise_q8_cond "$(cat "$T/err")"
"$MOLA" --quiet denoise --model $Q --latent $V/den_zt.npy --timestep 57 --text-emb $V/den_text.npy --cfg 11 \
  --out "$T/epsv.npy" --raw-out "$T/epsv_raw.npy" 2>"$T/err" || bad denoise_q8_vector "$(cat "$T/err")"
"$MOLA" --quiet generate --model $Q --text-emb $V/ddim_text.npy --init-noise $V/ddimlen_init.npy --length 37 \
  --steps 10 --cfg 11 --out "$T/gq" --raw-out 2>"$T/err" || bad generate_q8 "$(cat "$T/err")"
"$MOLA" --quiet generate --model "$T/m.q8" --text-emb $V/ddim_text.npy --init-noise $V/ddim_init.npy --steps 10 \
  --cfg 11 --out "$T/gq50" 2>"$T/err" || bad generate_q8_50 "$(cat "$T/err")"
"$MOLA" --quiet generate --model "$T/m.q8" --text-emb $V/ddim_text.npy --seed 9 --steps 3 --out "$T/gs1" 2>"$T/err" || bad generate_q8_seed "$(cat "$T/err")"
"$MOLA" --quiet generate --model "$T/m.q8" --text-emb $V/ddim_text.npy --seed 9 --steps 3 --out "$T/gs2" 2>"$T/err" || bad generate_q8_seed "$(cat "$T/err")"
"$MOLA" --quiet generate --model "$T/m.q8" --text-emb $V/ddim_text.npy --seed 10 --steps 3 --out "$T/gs3" 2>"$T/err" || bad generate_q8_seed "$(cat "$T/err")"
"$PY" - "$T" $V <<'PYEOF'
import sys, numpy as np
t, v = sys.argv[1], sys.argv[2]
def sqnr(a, b): return 10 * np.log10((a.astype(float) ** 2).sum() / ((a.astype(float) - b) ** 2).sum())
e, raw = np.load(f"{t}/eps.npy"), np.load(f"{t}/eps_raw.npy")
s = sqnr(np.load(f"{v}/den_eps_cfg_t57.npy"), e)
print("ok denoise_q8_cfg_vs_torch" if e.shape == (16, 12) and s >= 30 else f"FAIL denoise_q8_cfg_vs_torch {s:.1f} dB")
s = sqnr(np.load(f"{v}/den_eps_t999.npy"), np.load(f"{t}/eps999.npy"))
print("ok denoise_q8_vs_torch" if s >= 35 else f"FAIL denoise_q8_vs_torch {s:.1f} dB")
print("ok denoise_raw_out_q16" if raw.dtype == np.int32 and np.array_equal(raw / 65536.0, e.astype(float)) else "FAIL denoise_raw_out_q16")
vr = np.load(f"{t}/epsv_raw.npy")
print("ok denoise_q8_bitexact" if np.array_equal(vr, np.load("vectors/fixed/dit/eps_cfg_t57.npy")) else "FAIL denoise_q8_bitexact")
g = f"{t}/gq"
ok = (np.array_equal(np.load(f"{g}/latent_q16.npy"), np.load("vectors/fixed/dit/gen_latent.npy"))
      and np.array_equal(np.load(f"{g}/motion_s16.npy"), np.load("vectors/fixed/dit/gen_motion.npy")))
print("ok generate_q8_bitexact" if ok else "FAIL generate_q8_bitexact")
f, j, jr = np.load(f"{g}/features.npy"), np.load(f"{g}/joints.npy"), np.load(f"{g}/joints_q16.npy")
print("ok generate_q8_length" if f.shape == (37, 263) and j.shape == (37, 22, 3) else f"FAIL generate_q8_length {f.shape} {j.shape}")
print("ok generate_q8_raw_joints" if jr.dtype == np.int32 and np.array_equal(jr / 65536.0, j.astype(float)) else "FAIL generate_q8_raw_joints")
lat = np.load(f"{t}/gq50/latent.npy")
s = sqnr(np.load(f"{v}/ddim_latents.npy")[-1], lat)
print("ok generate_q8_vs_torch" if s >= 30 else f"FAIL generate_q8_vs_torch {s:.1f} dB")
# end to end: joints of the integer generation against PyTorch's (random small model: its
# decoder alone costs a few cm, see doc/fixed-point-measured.md; measured 4.3 cm)
j, jr = np.load(f"{t}/gq50/joints.npy"), np.load(f"{v}/ddim_joints.npy")
je = 100 * np.linalg.norm(j - jr, axis=-1).mean() if j.shape == jr.shape else 1e9
print("ok generate_q8_joints_vs_torch" if je < 8 else f"FAIL generate_q8_joints_vs_torch {j.shape} {je:.2f} cm")
a, b, c = (np.load(f"{t}/{d}/latent.npy") for d in ("gs1", "gs2", "gs3"))
print("ok generate_q8_seed" if np.array_equal(a, b) and not np.array_equal(a, c) else "FAIL generate_q8_seed")
PYEOF
"$MOLA" --quiet quantize --model $M --calib "$T/calib" --out "$T/vae.q8" --vae-only --max-clips 4 2>"$T/err" || bad quantize_vae_only "$(cat "$T/err")"
# --vae-only: the VAE alone (parts mask 1), written as version 3 since the CRCs (doc/fixed-point.md "The .q8 file")
"$MOLA" info "$T/vae.q8" >"$T/vae.info" && grep -q "version 3" "$T/vae.info" && grep -q "^parts: vae (no integer denoiser" "$T/vae.info" && ok q8_vae_only_v3 || bad q8_vae_only_v3
expect_fail denoise_q8_no_denoiser "no integer denoiser" "$T/o.npy" -- "$MOLA" denoise --model "$T/vae.q8" --latent $V/den_zt.npy --timestep 5 --text-emb $V/den_text.npy --out "$T/o.npy"
expect_fail generate_q8_text "--text-emb" "$T/go" -- "$MOLA" generate --model $Q --text "a person walks" --out "$T/go"
n=$(wc -c <$Q)
head -c $((n - 4096)) $Q >"$T/dtrunc.q8"
expect_fail q8_dit_truncated dtrunc.q8 "$T/go" -- "$MOLA" generate --model "$T/dtrunc.q8" --text-emb $V/ddim_text.npy --out "$T/go"
expect_fail denoise_raw_out_float raw-out "$T/o.npy" -- "$MOLA" denoise --model $M --latent $V/den_zt.npy --timestep 5 --text-emb $V/den_text.npy --out "$T/o.npy" --raw-out "$T/r.npy"
expect_fail generate_raw_out_float raw-out "$T/go" -- "$MOLA" generate --model $M --text-emb $V/ddim_text.npy --out "$T/go" --raw-out
expect_fail denoise_q8_text_shape den_zt "$T/o.npy" -- "$MOLA" denoise --model $Q --latent $V/den_zt.npy --timestep 5 --text-emb $V/den_zt.npy --out "$T/o.npy"
exit 0
