#!/usr/bin/python3
"""make_train_vectors.py — PyTorch autograd oracle of the stage-1 training
backward passes (ref/infer/convnet.c): the VAE encoder (trunk + mu/logvar heads),
the decoder and the SAN discriminator with its function/direction split
(doc/model.md "SAN discriminator"; appendix A, Eq. 12).

A small t2m config (width 16, latent 8, growth 2) built from tools/mola_torch.py
(the official state-dict names), every parameter random and non-zero (SAN
bias and scale included), evaluated in float64.  Each net gets a random
input and random upstream gradients R: loss = sum(out * R), so d loss / d out
= R, and autograd gives the input and parameter gradients.

With --step DUMP (a first-iteration dump of the C trainer, made by
`build/tests/test_train_vae --dump-step DIR`): one full stage-1 training step
on the dump's initial weights, batch and noise -- generator loss (recon +
vel_w vel + kl_w KL + gan_w SAN generator loss on the output with its flag
through the sigmoid) and discriminator loss (gan_w (SAN real + SAN generated,
detached)) -- and every gradient, written to
vectors/ref/train/step_ref.safetensors ("g.NAME", "losses", and the dump's
"gt" and "noise" for the C test to check its inputs).

Writes vectors/ref/train/:
  model.safetensors  the weights (vae.* + discriminator.*) as a model file
  grads.safetensors  inputs, upstream gradients and every gradient:
    enc_x (B, Cenc, T), enc_r_mu / enc_r_logvar (B, Z, T/4), enc_mu, enc_logvar,
    enc_dx; dec_z (B, Z, T/4), dec_r (B, C, T), dec_out, dec_dz;
    disc_x (B, C, T), disc_r_fun / disc_r_dir (B, W, T/4), disc_out, disc_dx;
    grad.<param name> for every parameter (encoder/decoder/discriminator).
"""
import json
import os
import sys

import numpy as np
import torch
import torch.nn.functional as F

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import mola_torch as M  # noqa: E402
from convert_checkpoint import write_safetensors, float_list_json  # noqa: E402

ROOT = os.path.dirname(HERE)
OUT = os.path.join(ROOT, "vectors", "ref", "train")

CFG = dict(dataset="t2m", n_joints=22, n_feats=263, encoder_input="root_pos_rot", latent_dim=8, width=16,
           down_t=2, depth=3, dilation_growth=2, vae_act="leakyrelu", dit_dim=128, dit_depth=1, dit_heads=4,
           ff_hidden=128, n_fourier=16, max_frames=200, min_frames=10, guidance=11.0, latent_factor=4)
B, T = 2, 16


def san_split(layer, x):
    """The training forward of the official SANConv1d: [fun, dir] (san_modules.py, flg_train=True)."""
    x = x + layer.bias.view(-1, 1)
    wn = layer.weight / layer.weight.norm(p=2.0, dim=[1, 2], keepdim=True).clamp_min(1e-12)
    scale = layer.scale.view(-1, 1)
    fun = F.conv1d(x, wn.detach(), None, layer.stride, layer.padding) * scale
    dir_ = F.conv1d(x.detach(), wn, None, layer.stride, layer.padding) * scale.detach()
    return fun, dir_


def load_st(path):
    import struct
    with open(path, "rb") as fh:
        data = fh.read()
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8:8 + n])
    meta = header.pop("__metadata__", {})
    out = {}
    for k, v in header.items():
        a, b = v["data_offsets"]
        out[k] = np.frombuffer(data[8 + n + a:8 + n + b], dtype=np.float32).reshape(v["shape"]).copy()
    return out, meta


def step(dump_path):
    t, meta = load_st(dump_path)
    cfg = json.loads(meta["config"])
    opts = meta["train"].split()
    w = {opts[i]: opts[i + 1] for i in range(0, len(opts) - 1, 2)}
    kl_w, vel_w, gan_w = float(w["kl"]), float(w["vel"]), float(w["gan"])
    net = M.HumanVAESAN(cfg).double()
    sd = {k[2:]: torch.from_numpy(v).double() for k, v in t.items() if k.startswith("w.")}
    missing = set(net.state_dict()) - set(sd)
    assert not missing, missing
    net.load_state_dict(sd, strict=True)
    gt = torch.from_numpy(t["gt"]).double()
    noise = torch.from_numpy(t["noise"]).double()
    J = cfg["n_joints"]
    ce = M.enc_in_channels(cfg)  # VAE.preprocess without its .float()
    mu, lv = net.vae.encoder(torch.cat((gt[:, :, :ce - 1], gt[:, :, -1:]), dim=2).permute(0, 2, 1))
    z = mu + noise * lv.exp().pow(0.5)
    pred = net.vae.decode_raw(z)
    mask = gt[..., -1:]
    feat = F.smooth_l1_loss(mask * pred[..., :-1], mask * gt[..., :-1])
    flag = F.binary_cross_entropy_with_logits(pred[..., -1:], gt[..., -1:])
    sl = slice(4, 4 + 3 * (J - 1))
    vel = F.smooth_l1_loss(mask * pred[..., sl], mask * gt[..., sl])
    kl = 0.5 * (mu ** 2 + lv.exp() - 1 - lv).mean()
    disc = net.discriminator
    fake = torch.cat((pred[..., :-1], torch.sigmoid(pred[..., -1:])), dim=2)
    fun, dr = san_split(disc.last_layer, disc.model(fake.permute(0, 2, 1)))
    gen = -fun.mean() - dr.mean()
    total = feat + flag + vel_w * vel + kl_w * kl + gan_w * gen
    vae_params = list(net.vae.named_parameters())
    gv = torch.autograd.grad(total, [p for _, p in vae_params])
    fr, drr = san_split(disc.last_layer, disc.model(gt.permute(0, 2, 1)))
    ff, dff = san_split(disc.last_layer, disc.model(fake.detach().permute(0, 2, 1)))
    real = -torch.clamp(fr - 1, max=0).mean() - drr.mean()
    gen_l = -torch.clamp(-ff - 1, max=0).mean() + dff.mean()
    disc_params = list(disc.named_parameters())
    gd = torch.autograd.grad(gan_w * (real + gen_l), [p for _, p in disc_params])
    out = [("gt", t["gt"]), ("noise", t["noise"])]
    losses = [feat + flag, feat, flag, vel, kl, gen, real, gen_l]
    out.append(("losses", np.array([float(x) for x in losses], np.float32)))
    for (n, _), g in zip(vae_params, gv):
        out.append(("g.vae." + n, g.to(torch.float32).contiguous().numpy()))
    for (n, _), g in zip(disc_params, gd):
        out.append(("g.discriminator." + n, g.to(torch.float32).contiguous().numpy()))
    os.makedirs(OUT, exist_ok=True)
    write_safetensors(os.path.join(OUT, "step_ref.safetensors"), out, {"format": "mola-train-step-ref",
                                                                         "config": meta["config"], "train": meta["train"]})
    print(f"make_train_vectors: wrote step_ref.safetensors: {len(out)} tensors; losses "
          + " ".join(f"{float(x):.6g}" for x in losses), file=sys.stderr)


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--step":
        step(sys.argv[2])
        return
    torch.manual_seed(20261212)
    net = M.HumanVAESAN(CFG).double()
    with torch.no_grad():
        san = net.discriminator.last_layer
        san.bias.uniform_(-0.3, 0.3)
        san.scale.uniform_(0.5, 1.5)
        for name, p in net.named_parameters():
            # default init already gives non-zero weights and biases; make sure none is zero
            p.add_(torch.where(p == 0, torch.full_like(p, 1e-3), torch.zeros_like(p)))
    C = CFG["n_feats"] + 1
    L = T // 4
    g = torch.Generator().manual_seed(7)
    rnd = lambda *s: torch.randn(*s, generator=g, dtype=torch.float64)  # noqa: E731
    out = {}

    # encoder: x (B, Cenc, T) -> mu, logvar (B, Z, L)
    enc = net.vae.encoder
    x = rnd(B, M.enc_in_channels(CFG), T).requires_grad_(True)
    r_mu, r_lv = rnd(B, CFG["latent_dim"], L), rnd(B, CFG["latent_dim"], L)
    mu, lv = enc(x)
    ((mu * r_mu).sum() + (lv * r_lv).sum()).backward()
    out.update(enc_x=x, enc_r_mu=r_mu, enc_r_logvar=r_lv, enc_mu=mu, enc_logvar=lv, enc_dx=x.grad)

    # decoder: z (B, Z, L) -> raw out (B, C, T)
    dec = net.vae.decoder
    z = rnd(B, CFG["latent_dim"], L).requires_grad_(True)
    r = rnd(B, C, T)
    y = dec(z)
    (y * r).sum().backward()
    out.update(dec_z=z, dec_r=r, dec_out=y, dec_dz=z.grad)

    # discriminator: motion (B, C, T) -> fun, dir (B, W, L)
    disc = net.discriminator
    xd = rnd(B, C, T).requires_grad_(True)
    r_f, r_d = rnd(B, CFG["width"], L), rnd(B, CFG["width"], L)
    fun, dir_ = san_split(disc.last_layer, disc.model(xd))
    ((fun * r_f).sum() + (dir_ * r_d).sum()).backward()
    out.update(disc_x=xd, disc_r_fun=r_f, disc_r_dir=r_d, disc_out=fun, disc_dx=xd.grad)

    tensors = [(k, v.detach().to(torch.float32).contiguous().numpy()) for k, v in out.items()]
    for name, p in net.named_parameters():
        assert p.grad is not None and p.grad.abs().max() > 0, name
        tensors.append(("grad." + name, p.grad.detach().to(torch.float32).contiguous().numpy()))
    os.makedirs(OUT, exist_ok=True)
    write_safetensors(os.path.join(OUT, "grads.safetensors"), tensors, {"format": "mola-train-vectors"})

    sd = net.state_dict()
    weights = [(k, sd[k].detach().to(torch.float32).contiguous().numpy()) for k in sd]
    n = CFG["n_feats"]
    meta = {"format": "mola-v2", "config": json.dumps(CFG, separators=(",", ":")),
            "mean": float_list_json(np.zeros(n, np.float32)), "std": float_list_json(np.ones(n, np.float32))}
    write_safetensors(os.path.join(OUT, "model.safetensors"), weights, meta)
    with open(os.path.join(OUT, "README.txt"), "w") as fh:
        fh.write("made by tools/make_train_vectors.py (torch autograd, float64, stored float32)\n"
                 f"config: {json.dumps(CFG)}\nB={B} T={T}; loss = sum(out * r) per net\n"
                 "step_ref.safetensors: one full training step (tools/make_train_vectors.py --step on the dump of "
                 "build/tests/test_train_vae --dump-step DIR)\n")
    print(f"make_train_vectors: wrote {OUT}: {len(tensors)} tensors", file=sys.stderr)


if __name__ == "__main__":
    main()
