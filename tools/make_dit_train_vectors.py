#!/usr/bin/python3
"""make_dit_train_vectors.py — PyTorch autograd oracle of the stage-2
training backward pass (ref/train/dit_train.c): the diffusion transformer of
tools/mola_torch.py (the official state-dict names) at a small config, every
parameter random and non-zero (both 1x1 convs, every to_out and FF output
layer included, which the official init leaves at zero), evaluated in
float64.

loss = sum(eps * r) for a random r (B, Z, L), so d loss / d eps = r; autograd
gives the gradient of every trainable tensor (LayerNorm betas and inv_freq are
buffers), of the input latents and of the text embeddings.  One of the B text
rows is zero (a dropped condition, doc/model.md "Classifier-free guidance").

The Fourier phases are the one place where float64 would not be an oracle of
a float32 engine: with W ~ N(0, 1) and t up to 999 the phase reaches ~1e4
rad, where one float32 ulp is ~1e-3 rad.  So the phase VALUE is computed as
the C engine (and the official float32 model) computes it,
fl32(fl32(2 pi) * t) * W in float32 (mola_torch.py finding 9), and its
gradient w.r.t. W is d phase / d W = fl32(2 pi t), through a straight-through
term; everything after the phase is float64.

Writes vectors/ref/train_dit/dit_grads.safetensors:
  w.NAME  every denoiser tensor (official names, "denoiser." prefix)
  z (B, Z, L), t (B) (integer values as float), text (B, D), r (B, Z, L)
  eps (B, Z, L), dz (B, Z, L), dtext (B, D), g.NAME for every trainable tensor
  metadata "config": the model-file config JSON.
"""
import json
import math
import os
import sys

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import mola_torch as M  # noqa: E402
from convert_checkpoint import write_safetensors  # noqa: E402

ROOT = os.path.dirname(HERE)
OUT = os.path.join(ROOT, "vectors", "ref", "train_dit")

# head_dim 64 -> rotary 32 of 64 dims per head: both the rotated and the passed dims are exercised
CFG = dict(dataset="t2m", n_joints=22, n_feats=263, encoder_input="root_pos_rot", latent_dim=8, width=24,
           down_t=2, depth=3, dilation_growth=3, vae_act="leakyrelu", dit_dim=64, dit_depth=2, dit_heads=1,
           ff_hidden=32, n_fourier=8, max_frames=200, min_frames=10, guidance=11.0, latent_factor=4)
B, L = 3, 5
TIMESTEPS = [0, 57, 999]


def fourier(weight, t):
    """[cos f, sin f] with the float32 phase value and d f / d W = fl32(2 pi t) (see the docstring)."""
    two_pi_t = torch.tensor(2 * math.pi, dtype=torch.float32) * t.to(torch.float32)[:, None]  # (B, 1) float32
    w32 = weight.detach().to(torch.float32)
    phase32 = two_pi_t @ w32.T  # (B, F): one float32 product per entry
    w = weight[:, 0][None, :]
    phase = phase32.double() + (w - w.detach()) * two_pi_t.double()
    return torch.cat([phase.cos(), phase.sin()], dim=-1)


def attention64(att, x, freqs):
    """mola_torch.Attention in float64 (the mirror's softmax is pinned to float32)."""
    b, n, d = x.shape
    h = att.heads
    q, k, v = att.to_qkv(x).chunk(3, dim=-1)
    q, k, v = (a.reshape(b, n, h, d // h).transpose(1, 2) for a in (q, k, v))
    q, k = M.apply_rotary(q, freqs), M.apply_rotary(k, freqs)
    dots = torch.einsum("bhid,bhjd->bhij", q, k) * (1.0 / (q.shape[-1] ** 0.5))
    out = torch.einsum("bhij,bhjd->bhid", torch.softmax(dots, dim=-1), v)
    return att.to_out(out.transpose(1, 2).reshape(b, n, d))


def dit_forward(dit, x, t, text):
    """DiffusionTransformer._forward in float64 with the Fourier phases above."""
    g = dit.to_global_embed(text) + dit.to_timestep_embed(fourier(dit.timestep_features.weight, t))
    x = dit.preprocess_conv(x) + x
    tr = dit.transformer
    seq = torch.cat((g.unsqueeze(1), tr.project_in(x.transpose(1, 2))), dim=-2)
    n = seq.shape[1]
    f = torch.arange(n, dtype=torch.float64)[:, None] * tr.rotary_pos_emb.inv_freq.double()[None, :]
    freqs = torch.cat((f, f), dim=-1)
    for layer in tr.layers:
        seq = seq + attention64(layer.self_attn, layer.pre_norm(seq), freqs)
        seq = seq + layer.ff(layer.ff_norm(seq))
    out = tr.project_out(seq).transpose(1, 2)[:, :, 1:]
    return dit.postprocess_conv(out) + out


def main():
    torch.manual_seed(20261213)
    dit = M.DiffusionTransformer(CFG).double()
    with torch.no_grad():
        for name, p in dit.named_parameters():
            if name.endswith("gamma"):
                p.uniform_(0.7, 1.3)
            elif name == "timestep_features.weight":
                p.normal_()  # the official N(0, 1)
            elif p.dim() >= 2:
                fan_in = p.shape[1] * (p.shape[2] if p.dim() > 2 else 1)
                p.uniform_(-1.5 / math.sqrt(fan_in), 1.5 / math.sqrt(fan_in))
            else:
                p.uniform_(-0.3, 0.3)
            p.add_(torch.where(p == 0, torch.full_like(p, 1e-3), torch.zeros_like(p)))
    Z, D = CFG["latent_dim"], CFG["dit_dim"]
    g = torch.Generator().manual_seed(5)
    z = torch.randn(B, Z, L, generator=g, dtype=torch.float64).float().double().requires_grad_(True)
    text = torch.randn(B, D, generator=g, dtype=torch.float64).float().double()
    text[1] = 0.0  # a dropped condition
    text.requires_grad_(True)
    r = torch.randn(B, Z, L, generator=g, dtype=torch.float64).float().double()
    t = torch.tensor(TIMESTEPS, dtype=torch.int64)
    # the weights as float32 (what the C engine holds), then float64 for the oracle
    with torch.no_grad():
        for p in dit.parameters():
            p.copy_(p.float().double())
    eps = dit_forward(dit, z, t, text)
    loss = (eps * r).sum()
    params = [(n, p) for n, p in dit.named_parameters()]
    grads = torch.autograd.grad(loss, [p for _, p in params] + [z, text])
    f32 = lambda a: a.detach().to(torch.float32).contiguous().numpy()  # noqa: E731
    out = []
    for n, v in dit.state_dict().items():
        out.append(("w.denoiser." + n, f32(v)))
    out += [("z", f32(z)), ("t", np.array(TIMESTEPS, np.float32)), ("text", f32(text)), ("r", f32(r)),
            ("eps", f32(eps))]
    out += [("dz", f32(grads[-2])), ("dtext", f32(grads[-1]))]
    for (n, _), gr in zip(params, grads[:-2]):
        out.append(("g.denoiser." + n, f32(gr)))
    cfg = dict(CFG)
    cfg["guidance"] = 11
    os.makedirs(OUT, exist_ok=True)
    write_safetensors(os.path.join(OUT, "dit_grads.safetensors"), out,
                      {"format": "mola-dit-train-ref", "config": json.dumps(cfg)})
    with open(os.path.join(OUT, "README.txt"), "w") as fh:
        fh.write("made by tools/make_dit_train_vectors.py (torch autograd, float64, stored float32)\n")
        fh.write("config: " + json.dumps(cfg) + "\n")
        fh.write(f"B={B} L={L} t={TIMESTEPS}; loss = sum(eps * r); text row 1 is zero (dropped condition)\n")
    print(f"make_dit_train_vectors: {len(out)} tensors, {len(params)} parameter gradients", file=sys.stderr)


if __name__ == "__main__":
    main()
