#!/usr/bin/python3
"""make_ref_vectors.py — golden vectors of the float reference, from the PyTorch mirror.

  tools/make_ref_vectors.py [--out vectors/ref/small]

Builds two SMALL models with fixed seeds (a HumanML3D one, 22 joints / 263
features, and a KIT-ML one, 21 joints / 251 features, with different sizes,
activation, encoder input and dilation growth so the C code's generality is
exercised), gives every tensor a non-zero random value (also the layers the
official code initialises to zero, the LayerNorm beta buffers and a perturbed
rotary inv_freq buffer, so an engine that skips any of them fails), saves them
as official-format .pth checkpoints, converts them with
tools/convert_checkpoint.py (the real path) and computes every stage with the
mirror modules (tools/mola_torch.py) loaded back from the converted file.
Writes float32 / int32 .npy files and a README.txt listing each one.
Deterministic: a re-run gives byte-identical files.
"""
import os

# One BLAS / LAPACK thread, set before numpy and torch load OpenBLAS: the
# results of OpenBLAS calls (the LAPACK pinv of shape_denoiser among them)
# depend on how many threads split the work, and OpenBLAS sizes its pool from
# the machine's cores unless told (torch.set_num_threads does not reach it):
# on the 2-core machine, OMP_NUM_THREADS=1 and the default gave 41 different
# files of vectors/ref/small.  Pinned here, the suite does not depend on the
# caller's environment or core count.
# The converter run in a subprocess inherits the setting.
os.environ["OMP_NUM_THREADS"] = "1"
os.environ["OPENBLAS_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import mola_torch as M  # noqa: E402

ROOT = os.path.dirname(HERE)


def small_config(dataset):
    if dataset == "t2m":
        # head_dim 64 -> rotary 32 of 64 dims (partial rotary, as the official 128 -> 64)
        return dict(dataset="t2m", n_joints=22, n_feats=263, encoder_input="root_pos_rot", latent_dim=16,
                    width=24, down_t=2, depth=3, dilation_growth=3, vae_act="leakyrelu", dit_dim=128,
                    dit_depth=2, dit_heads=2, ff_hidden=64, n_fourier=16, max_frames=200, min_frames=10,
                    guidance=11.0, latent_factor=4)
    # KIT: ReLU VAE, "all" encoder input, growth 2 (dilations 4, 2, 1), head_dim 32 (full rotary)
    return dict(dataset="kit", n_joints=21, n_feats=251, encoder_input="all", latent_dim=8, width=16,
                down_t=2, depth=3, dilation_growth=2, vae_act="relu", dit_dim=64, dit_depth=2, dit_heads=2,
                ff_hidden=96, n_fourier=8, max_frames=200, min_frames=10, guidance=7.0, latent_factor=4)


def stats(cfg, g):
    """Synthetic normalisation mean/std with the group scales of doc/model.md "The motion representation"."""
    j1 = cfg["n_joints"] - 1
    n = cfg["n_feats"]
    std = np.empty(n, np.float64)
    std[0] = 0.0128
    std[1:3] = 0.0169
    std[3] = 0.1538
    std[4:4 + 3 * j1] = 0.1222
    std[4 + 3 * j1:4 + 9 * j1] = 0.2997
    std[4 + 9 * j1:n - 4] = 0.0195
    std[n - 4:] = 0.3559
    std *= 1.0 + 0.2 * (torch.rand(n, generator=g, dtype=torch.float64).numpy() - 0.5)
    mean = 0.05 * torch.randn(n, generator=g, dtype=torch.float64).numpy()
    mean[0] = 0.002
    mean[3] = 0.95
    mean[n - 4:] = 0.5
    return mean.astype(np.float32), std.astype(np.float32)


def randomise(module, g):
    """Non-zero random values for every tensor of a state dict (in place)."""
    sd = module.state_dict()
    for name, t in sd.items():
        shape = t.shape
        if name.endswith("inv_freq"):
            val = t * (1.0 + 0.1 * (torch.rand(shape, generator=g) - 0.5))
        elif name.endswith("timestep_features.weight"):
            val = torch.randn(shape, generator=g)  # the official N(0, 1) init: phases up to ~1e4 rad
        elif name.endswith(".gamma"):
            val = 1.0 + 0.2 * torch.randn(shape, generator=g)
        elif name.endswith(".beta"):
            val = 0.1 * torch.randn(shape, generator=g)
        elif name.endswith(".scale"):
            val = 0.5 + torch.rand(shape, generator=g)
        elif t.ndim == 1:  # biases
            val = 0.1 * torch.randn(shape, generator=g)
        else:
            fan_in = int(np.prod(shape[1:]))
            val = torch.randn(shape, generator=g) / math.sqrt(fan_in)
        t.copy_(val.to(t.dtype))


def shape_denoiser(dit):
    """Make the random denoiser behave like a trained one at the level of sizes:
    project_out = pinv(project_in) + 0.3 * noise carries z_t through the residual
    stream, so eps correlates with z_t (~0.8) and a guided DDIM run stays bounded
    (|z| ~ 1-3) instead of growing a thousandfold; the 1x1 convs are scaled by 0.3."""
    with torch.no_grad():
        tr = dit.transformer
        tr.project_out.weight.mul_(0.3).add_(torch.linalg.pinv(tr.project_in.weight))
        dit.preprocess_conv.weight.mul_(0.3)
        dit.postprocess_conv.weight.mul_(0.3)


def tune_flag_row(vae, z, margin=0.5):
    """Refit the flag row of the decoder's last conv (ridge least squares on the
    features of this latent) so that the decoded flag of z stays above 0.999 up
    to a frame near 90 and falls below it after: the generated run then ends at
    a non-trivial length through the real rule, with every decision at least
    `margin` (in logit) from the threshold.  Returns the length."""
    thr = math.log(0.999 / 0.001)
    conv = vae.decoder.model[-1]
    with torch.no_grad():
        h = vae.decoder.model[:-1](z)[0].double()  # (width, T)
    C, T = h.shape
    hp = F.pad(h, (1, 1))
    A = torch.stack([hp[:, k:k + T] for k in range(3)], dim=2).permute(1, 0, 2).reshape(T, C * 3)
    A = torch.cat([A, torch.ones(T, 1, dtype=A.dtype)], dim=1)
    for target in (90, 80, 70, 60, 50):
        # only frames 0..target decide the length: weight the rest down
        y = torch.where(torch.arange(T) < target, thr + 2.5, thr - 2.5).double()
        wt = torch.where(torch.arange(T) <= target, 1.0, 0.05).double()[:, None]
        Aw = A * wt
        sol = torch.linalg.solve(Aw.T @ Aw + 1e-3 * torch.eye(A.shape[1], dtype=A.dtype), Aw.T @ (y * wt[:, 0]))
        with torch.no_grad():
            conv.weight[-1] = sol[:-1].reshape(C, 3).float()
            conv.bias[-1] = float(sol[-1])
            v = vae.decode_raw(z)[0, :, -1].double()
        below = torch.nonzero(v <= thr)
        if len(below) == 0:
            continue
        n = int(below[0])
        if 40 <= n <= 160 and float((v[:n] - thr).min()) > margin and float(thr - v[n]) > margin:
            return n
    raise RuntimeError("could not fit a flag row with a usable length")


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.stderr.write(r.stderr)
        raise SystemExit(f"make_ref_vectors: failed: {' '.join(cmd)}")


class Writer:
    def __init__(self, out):
        self.out = out
        self.entries = []

    def save(self, name, arr, meaning, dtype=np.float32):
        a = np.ascontiguousarray(np.asarray(arr, dtype=dtype))
        np.save(os.path.join(self.out, name), a, allow_pickle=False)
        self.entries.append((name, a.dtype.str, tuple(a.shape), meaning))

    def note(self, name, meaning, shape="-", dt="-"):
        self.entries.append((name, dt, shape, meaning))


def t(x):
    return torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32))


def make_model(dataset, seed, tmp, out, w, prefix):
    cfg = small_config(dataset)
    g = torch.Generator().manual_seed(seed)
    s1, s2 = M.build(cfg)
    randomise(s1, g)
    randomise(s2, g)
    shape_denoiser(s2.denoiser)
    mean, std = stats(cfg, g)
    L = cfg["max_frames"] // cfg["latent_factor"]
    D, Z = cfg["dit_dim"], cfg["latent_dim"]
    ddim_init = torch.randn(1, Z, L, generator=g)
    ddim_text = 0.5 * torch.randn(1, D, generator=g)
    # choose the decoder's flag bias so the guided 10-step run ends at a non-trivial length
    zs = M.sample_latent(s2.denoiser.eval(), ddim_text, ddim_init, 10, cfg["guidance"])
    tune_flag_row(s1.vae, zs[-1])

    p1, p2 = os.path.join(tmp, f"{dataset}_stage1.pth"), os.path.join(tmp, f"{dataset}_stage2.pth")
    pm, ps = os.path.join(tmp, f"{dataset}_mean.npy"), os.path.join(tmp, f"{dataset}_std.npy")
    torch.save({"net": s1.state_dict()}, p1)
    torch.save({"stage2_model": s2.state_dict()}, p2)
    np.save(pm, mean)
    np.save(ps, std)
    model = os.path.join(out, f"{prefix}model.safetensors")
    run([sys.executable, os.path.join(HERE, "convert_checkpoint.py"), "--stage1", p1, "--stage2", p2,
         "--mean", pm, "--std", ps, "--vae-act", cfg["vae_act"], "--heads", str(cfg["dit_heads"]),
         "--dilation-growth", str(cfg["dilation_growth"]), "--quiet", "-o", model])
    cfg2, vae, dit, mean_t, std_t, disc = M.load_model_file(model)
    assert cfg2 == cfg, (cfg2, cfg)
    w.note(f"{prefix}model.safetensors",
           f"the small {dataset} model (converted from official-format .pth); config: "
           + json.dumps(cfg, separators=(",", ":")))
    C = cfg["n_feats"] + 1
    J = cfg["n_joints"]
    P = prefix
    with torch.no_grad():
        w.save(f"{P}mean.npy", mean_t, "normalisation mean stored in the model metadata")
        w.save(f"{P}std.npy", std_t, "normalisation std stored in the model metadata")
        # -- encode
        for tag, T, active in (("enc", 64, 40), ("enc2", 50, 50)):
            motion = torch.randn(T, C, generator=g)
            motion[:, -1] = (torch.arange(T) < active).float()
            mu, logvar = vae.encode(motion[None])
            noise = torch.randn(mu.shape, generator=g)
            w.save(f"{P}{tag}_motion.npy", motion,
                   f"encoder input: normalised features + flag (1 for frames < {active})")
            w.save(f"{P}{tag}_mu.npy", mu[0], "encode -> mu (latent, T//4)")
            w.save(f"{P}{tag}_logvar.npy", logvar[0], "encode -> logvar (latent, T//4)")
            if tag == "enc":
                w.save(f"{P}enc_noise.npy", noise[0], "explicit noise n for the sampled z")
                w.save(f"{P}enc_z.npy", M.VAE.sample(mu, logvar, noise)[0],
                       "sampled z = mu + n * exp(logvar)^0.5")
                fun, _ = disc(motion[None])
                w.save(f"{P}disc_out.npy", fun[0],
                       "discriminator(enc_motion): SAN output map (width, T//4); fun == dir in the forward pass")
        # -- decode
        zlat = torch.randn(1, Z, 12, generator=g)
        w.save(f"{P}dec_latent.npy", zlat[0], "decoder input latent (latent, 12)")
        w.save(f"{P}dec_raw.npy", vae.decode_raw(zlat)[0], "decode --raw: (48, n_feats+1), raw flag logit")
        w.save(f"{P}dec_out.npy", vae.decode(zlat)[0], "decode: (48, n_feats+1), flag through the sigmoid")
        # -- denoise
        zt = torch.randn(1, Z, 12, generator=g)
        text = 0.5 * torch.randn(1, D, generator=g)
        w.save(f"{P}den_zt.npy", zt[0], "denoiser input z_t (latent, 12)")
        w.save(f"{P}den_text.npy", text[0], "denoiser text embedding (dit_dim,)")
        for ts in (999, 57, 0):
            tt = torch.tensor([ts])
            w.save(f"{P}den_eps_t{ts}.npy", dit(zt, tt, text)[0], f"denoise, timestep {ts}, no CFG")
            w.save(f"{P}den_eps_cfg_t{ts}.npy", dit(zt, tt, text, cfg_scale=cfg["guidance"])[0],
                   f"denoise, timestep {ts}, --cfg {cfg['guidance']:g}: eps_u + s (eps_c - eps_u)")
        w.save(f"{P}den_eps_uncond_t57.npy", dit(zt, torch.tensor([57]), torch.zeros_like(text))[0],
               "denoise, timestep 57, text embedding all zeros (the unconditional pass)")
        # -- DDIM, no target length: latent (Z, 50), 200 frames, the flag decides
        zs = M.sample_latent(dit, ddim_text, ddim_init, 10, cfg["guidance"])
        w.save(f"{P}ddim_init.npy", ddim_init[0], "DDIM initial latent z_T (latent, 50) (--init-noise)")
        w.save(f"{P}ddim_text.npy", ddim_text[0], "DDIM text embedding (dit_dim,)")
        w.save(f"{P}ddim_timesteps.npy", M.ddim_timesteps(10), "the 10 trailing timesteps 999, 899, ..., 99",
               np.int32)
        w.save(f"{P}ddim_latents.npy", torch.stack([z[0] for z in zs]),
               f"(11, latent, 50): z_T then z after each of the 10 guided steps (cfg {cfg['guidance']:g}); "
               "[-1] is generate's latent.npy")
        dec = vae.decode(zs[-1])[0]
        feats, n = M.decode_clip(vae, zs[-1], None, cfg["min_frames"])
        if not P:
            w.save(f"{P}ddim_decoded.npy", dec, "decode of the final latent (200, n_feats+1), sigmoid flag")
        w.save(f"{P}ddim_length.npy", [n], "length from the flag rule (forward_decoder_clip)", np.int32)
        w.save(f"{P}ddim_features.npy", feats, "generate's features.npy: (length, n_feats), normalised")
        w.save(f"{P}ddim_joints.npy", M.feats_to_joints(feats, mean_t, std_t, J),
               "generate's joints.npy: (length, n_joints, 3) metres")
        # -- DDIM with a target length N = 37: latent (N + 4) // 4 = 10 frames, output cut to N
        N = 37
        init2 = torch.randn(1, Z, (N + 4) // 4, generator=g)
        r = M.generate(vae, dit, ddim_text, init2, mean_t, std_t, cfg, steps=10, length=N)
        w.save(f"{P}ddimlen_init.npy", init2[0], f"initial latent for --length {N}: (latent, {(N + 4) // 4})")
        w.save(f"{P}ddimlen_latents.npy", torch.stack([z[0] for z in r["latents"]]),
               f"(11, latent, {(N + 4) // 4}): the 10-step guided run with ddim_text, cfg {cfg['guidance']:g}")
        w.save(f"{P}ddimlen_features.npy", r["features"], f"features for --length {N}: ({N}, n_feats)")
        w.save(f"{P}ddimlen_joints.npy", r["joints"], f"joints for --length {N}: ({N}, n_joints, 3)")
        # -- joints of random normalised features
        jf = torch.randn(40, cfg["n_feats"], generator=g)
        w.save(f"{P}joints_features.npy", jf, "joints input: (40, n_feats) normalised features")
        w.save(f"{P}joints_out.npy", M.feats_to_joints(jf, mean_t, std_t, J),
               "joints output (40, n_joints, 3): recover_from_ric(features * std + mean)")
    return cfg


def flag_cases(w, g):
    """The length rule on hand-made raw decoder outputs (t2m layout, 264 channels)."""
    thr = math.log(0.999 / 0.001)
    cases = []
    # (a) active until frame 57
    a = torch.randn(72, 264, generator=g)
    a[:, -1] = thr + 2.0 + torch.rand(72, generator=g)
    a[57:, -1] = -3.0 - torch.rand(15, generator=g)
    a[66, -1] = thr + 3.0  # a later re-activation is ignored
    cases.append(a)
    # (b) first below at frame 3 -> clamped to 10
    b = torch.randn(30, 264, generator=g)
    b[:, -1] = thr + 1.0
    b[3, -1] = thr - 1.0
    cases.append(b)
    # (c) every frame above -> T - 1
    c = torch.randn(24, 264, generator=g)
    c[:, -1] = thr + 0.5
    cases.append(c)
    # (d) 8 frames, all below -> max(0, 10) = 10 > T -> 8
    d = torch.randn(8, 264, generator=g)
    d[:, -1] = -1.0
    cases.append(d)
    # (e) frame 0 just below (0.998) -> 10
    e = torch.randn(16, 264, generator=g)
    e[:, -1] = thr + 1.0
    e[0, -1] = math.log(0.998 / 0.002)
    cases.append(e)
    lengths = []
    for i, x in enumerate(cases):
        w.save(f"flag_raw_{i}.npy", x, f"flag rule case {i}: raw decoder output ({x.shape[0]}, 264)")
        lengths.append(M.flag_length(torch.sigmoid(x[:, -1]), 10))
    w.save("flag_lengths.npy", lengths, "length of each flag_raw_i (features = raw[:length, :263])", np.int32)


def kernel_vectors(w, g):
    """Input/output pairs of the single kernels (ref/kernels/kernels.h), with odd sizes."""
    r = lambda *s: torch.randn(*s, generator=g)  # noqa: E731
    with torch.no_grad():
        for name, (cin, T, cout, k, s, p, d) in {"k_conv_a": (5, 17, 7, 3, 1, 1, 1),
                                                  "k_conv_b": (6, 16, 4, 4, 2, 1, 1),
                                                  "k_conv_c": (3, 20, 5, 3, 1, 3, 3),
                                                  "k_conv_d": (4, 9, 3, 1, 1, 0, 1)}.items():
            x, wt, b = r(cin, T), r(cout, cin, k), r(cout)
            y = F.conv1d(x[None], wt, b, s, p, d)[0]
            w.save(f"{name}_in.npy", x, f"conv1d input (Cin {cin}, T {T}); kernel {k} stride {s} pad {p} dilation {d}")
            w.save(f"{name}_w.npy", wt, "conv1d weight (Cout, Cin, K)")
            w.save(f"{name}_b.npy", b, "conv1d bias (Cout,)")
            w.save(f"{name}_out.npy", y, "conv1d output (Cout, Tout)")
        x = r(3, 5)
        w.save("k_upsample_in.npy", x, "upsample2 input (C 3, T 5)")
        w.save("k_upsample_out.npy", F.interpolate(x[None], scale_factor=2, mode="nearest")[0],
               "nearest upsampling x2 (3, 10)")
        x, wt, b = r(7, 13), r(11, 13), r(11)
        w.save("k_linear_in.npy", x, "linear input (N 7, Din 13)")
        w.save("k_linear_w.npy", wt, "linear weight (Dout 11, Din 13)")
        w.save("k_linear_b.npy", b, "linear bias (11,)")
        w.save("k_linear_out.npy", F.linear(x, wt, b), "linear output (7, 11)")
        x, gm, bt = 3.0 + 2.0 * r(5, 24), 1 + 0.3 * r(24), 0.2 * r(24)
        w.save("k_layernorm_in.npy", x, "layernorm input (N 5, D 24), offset mean")
        w.save("k_layernorm_gamma.npy", gm, "layernorm gamma (24,)")
        w.save("k_layernorm_beta.npy", bt, "layernorm beta (24,)")
        w.save("k_layernorm_out.npy", F.layer_norm(x, (24,), gm, bt, 1e-5), "layernorm output, eps 1e-5")
        x = 4.0 * r(64)
        w.save("k_act_in.npy", x, "activation input (64,)")
        w.save("k_relu_out.npy", F.relu(x), "relu")
        w.save("k_leaky_out.npy", F.leaky_relu(x, 0.01), "leaky relu, slope 0.01")
        w.save("k_silu_out.npy", F.silu(x), "silu x * sigmoid(x)")
        w.save("k_sigmoid_out.npy", torch.sigmoid(x), "sigmoid")
        x = r(3, 10)
        w.save("k_swiglu_in.npy", x, "swiglu input (N 3, 2H 10)")
        w.save("k_swiglu_out.npy", x[:, :5] * F.silu(x[:, 5:]), "swiglu output (3, 5) = a * silu(g)")
        wf = r(16, 1)
        ff = M.FourierFeatures(16)
        ff.weight.copy_(wf)
        ts = torch.tensor([0, 1, 57, 500, 999])
        w.save("k_fourier_w.npy", wf[:, 0], "fourier weight (F 16,) (the learned (F, 1) matrix)")
        w.save("k_fourier_t.npy", ts, "timesteps (5,)", np.int32)
        w.save("k_fourier_out.npy", ff(ts), "fourier features (5, 32) = [cos, sin] of fl(fl(2pi*t)*w)")
        # attention with partial rotary: N 9 tokens, D 2 heads x 64, rotary 32
        for tag, heads, hd in (("k_attn_a", 2, 64), ("k_attn_b", 3, 32), ("k_attn_c", 1, 96)):
            Dm = heads * hd
            R = max(hd // 2, 32)
            att = M.Attention(Dm, heads)
            rot = M.RotaryEmbedding(R)
            qkv = r(9, 3 * Dm)
            inv = rot.inv_freq.clone()
            q, k, v = qkv.chunk(3, dim=-1)
            q, k, v = (u.reshape(1, 9, heads, hd).transpose(1, 2) for u in (q, k, v))
            fr = rot(9)
            q, k = M.apply_rotary(q, fr), M.apply_rotary(k, fr)
            dots = torch.einsum("bhid,bhjd->bhij", q, k) * (1.0 / hd ** 0.5)
            out = torch.einsum("bhij,bhjd->bhid", dots.softmax(-1), v).transpose(1, 2).reshape(9, Dm)
            del att
            w.save(f"{tag}_qkv.npy", qkv, f"attention input qkv (N 9, 3D {3 * Dm}); {heads} heads of {hd}, rotary {R}")
            w.save(f"{tag}_inv_freq.npy", inv, f"rotary inv_freq ({R // 2},)")
            w.save(f"{tag}_q_rot.npy", q[0].transpose(0, 1).reshape(9, Dm), "q after rotary (N, D)")
            w.save(f"{tag}_out.npy", out, "attention output (N, D) before to_out")
    w.save("alpha_bar.npy", M.alphas_cumprod(), "alphas_cumprod (1000,): diffusers scaled_linear, float32")


def write_readme(w, out):
    lines = ["Golden vectors of the float reference (tools/make_ref_vectors.py; do not edit by hand).",
             "Made with the PyTorch mirror tools/mola_torch.py (official sony/MoLA structure and names);",
             "re-running the script gives byte-identical files.  All arrays are C-order little-endian",
             "float32 (<f4) unless the dtype says int32 (<i4).  Files without a prefix belong to the",
             "small HumanML3D model (model.safetensors); kit_* to the small KIT-ML model",
             "(kit_model.safetensors); k_* are single-kernel pairs; flag_* test the flag length rule.",
             "Non-zero random values everywhere: the zero-initialised layers of the official code,",
             "the LayerNorm beta buffers (applied as F.layer_norm does) and the rotary inv_freq",
             "buffer (perturbed by up to +-5%: use the stored buffer, do not recompute it).",
             "Timesteps enter the denoiser as integers; the Fourier phase is fl(fl(2pi_f32 * t) * w).",
             "Shaping of the random weights: the denoiser's project_out is pinv(project_in) + noise (eps",
             "correlates with z_t, so the guided DDIM run stays bounded), and the flag row of the",
             "decoder's last conv is fitted so the 10-step run's flag ends the motion at frame 90.",
             "Generation: ddim_latents[-1] = generate's latent.npy; features = decode(latent)[:length,",
             ":n_feats] with the flag rule; --length N: latent (N + 4) // 4 frames, output cut to N.",
             "Suggested tolerance: max|c - ref| <= 1e-5 * max|ref| per kernel, 1e-4 end to end.",
             "", "file  dtype  shape  meaning"]
    for name, dt, shape, meaning in w.entries:
        sh = "(" + ", ".join(str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")" \
            if isinstance(shape, tuple) else shape
        lines.append(f"{name}  {dt}  {sh}  {meaning}")
    with open(os.path.join(out, "README.txt"), "w") as fh:
        fh.write("\n".join(lines) + "\n")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(ROOT, "vectors", "ref", "small"))
    a = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    os.makedirs(a.out, exist_ok=True)
    for f in os.listdir(a.out):  # no stale files from an older run
        if f.endswith((".npy", ".safetensors")) or f == "README.txt":
            os.remove(os.path.join(a.out, f))
    tmp = tempfile.mkdtemp(prefix="mola_refvec_")
    try:
        w = Writer(a.out)
        make_model("t2m", 1234, tmp, a.out, w, "")
        make_model("kit", 5678, tmp, a.out, w, "kit_")
        g = torch.Generator().manual_seed(42)
        flag_cases(w, g)
        kernel_vectors(w, g)
        write_readme(w, a.out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    total = sum(os.path.getsize(os.path.join(a.out, f)) for f in os.listdir(a.out))
    print(f"make_ref_vectors: {len(w.entries)} files in {a.out}, {total / 1e6:.2f} MB", file=sys.stderr)


if __name__ == "__main__":
    main()
