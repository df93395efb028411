#!/usr/bin/python3
"""train_bench.py — stage-1 training throughput (samples/s): `mola train-vae`
(C, ref/train/train_vae.c) against the same training step in PyTorch
(tools/mola_torch.py modules, autograd, torch.optim.AdamW), at the mola-v2
size and at the bundled size, on the same machine in one run.

The PyTorch step mirrors the C one (and the released train_vaesan.py):
encoder -> mu, logvar; z = mu + exp(logvar)^0.5 n; decoder; masked SmoothL1
+ BCE-with-logits + 0.5 vel + 1e-4 KL + 1e-3 SAN generator loss; AdamW of the
VAE; SAN real + generated losses; AdamW of the discriminator.  PyTorch gets
random windows (data loading is not timed on either side; the C loop draws
its windows from a `mola synth` corpus in memory).  torch.set_num_threads is
tried with 1 and 2, the best is reported; C uses 2 OpenBLAS threads.

Usage: bench/train_bench.py [--build build] [--quick]
Writes the "Training" section of doc/performance.md (between the markers
below, leaving the rest of the file alone) and prints the table.
"""
import argparse
import os
import subprocess
import sys
import tempfile

import torch
import torch.nn.functional as F

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools"))
import mola_torch as M  # noqa: E402
sys.path.insert(0, os.path.join(ROOT, "bench"))
from benchlib import (CORETYPES, alternate, best_c, best_torch, core_label, load_cfg, machine_line,  # noqa: E402
                      quiet_or_exit, validity_lines, write_section)  # noqa: E402

BEGIN = "<!-- train-bench:begin (bench/train_bench.py) -->"
END = "<!-- train-bench:end -->"


def san_split(layer, x):
    x = x + layer.bias.view(-1, 1)
    wn = layer.weight / layer.weight.norm(p=2.0, dim=[1, 2], keepdim=True).clamp_min(1e-12)
    s = layer.scale.view(-1, 1)
    return (F.conv1d(x, wn.detach(), None, layer.stride, layer.padding) * s,
            F.conv1d(x.detach(), wn, None, layer.stride, layer.padding) * s.detach())


def torch_step_fn(cfg, B, W):
    net = M.HumanVAESAN(cfg)
    ov = torch.optim.AdamW(net.vae.parameters(), lr=1e-4, betas=(0.9, 0.99), weight_decay=0)
    od = torch.optim.AdamW(net.discriminator.parameters(), lr=1e-4, betas=(0.9, 0.99), weight_decay=0)
    Cm = cfg["n_feats"] + 1
    J = cfg["n_joints"]
    disc = net.discriminator

    def step():
        gt = torch.randn(B, W, Cm)
        gt[..., -1] = (torch.rand(B, W) > 0.3).float()
        mu, lv = net.vae.encode(gt)
        z = mu + torch.randn_like(mu) * lv.exp().pow(0.5)
        pred = net.vae.decode_raw(z)
        mask = gt[..., -1:]
        recon = F.smooth_l1_loss(mask * pred[..., :-1], mask * gt[..., :-1]) + \
            F.binary_cross_entropy_with_logits(pred[..., -1:], gt[..., -1:])
        sl = slice(4, 4 + 3 * (J - 1))
        vel = F.smooth_l1_loss(mask * pred[..., sl], mask * gt[..., sl])
        kl = 0.5 * (mu ** 2 + lv.exp() - 1 - lv).mean()
        fake = torch.cat((pred[..., :-1], torch.sigmoid(pred[..., -1:])), dim=2)
        fun, dr = san_split(disc.last_layer, disc.model(fake.permute(0, 2, 1)))
        gen = -fun.mean() - dr.mean()
        loss = recon + 0.5 * vel + 1e-4 * kl + 1e-3 * gen
        ov.zero_grad()
        loss.backward()
        ov.step()
        fr, dr_ = san_split(disc.last_layer, disc.model(gt.permute(0, 2, 1)))
        ff, df = san_split(disc.last_layer, disc.model(fake.detach().permute(0, 2, 1)))
        dl = 1e-3 * (-torch.clamp(fr - 1, max=0).mean() - dr_.mean() - torch.clamp(-ff - 1, max=0).mean() + df.mean())
        od.zero_grad()
        dl.backward()
        od.step()
    return step


def bench_torch(cfg, B, W, iters, threads):
    """Best (samples/s wall, samples per CPU second, threads) over the thread counts."""
    return best_torch(lambda: torch_step_fn(cfg, B, W), B, iters, threads)


def bench_c(build, corpus, cfgname, B, W, iters, work, threads, coretype=None):
    return best_c("train_bench", lambda th: [
        os.path.join(build, "mola"), "train-vae", "--data", corpus, "--config",
        os.path.join(ROOT, "models", "configs", cfgname + ".json"), "--out",
        os.path.join(work, cfgname + ".safetensors"), "--iters", str(iters), "--batch", str(B), "--window",
        str(W), "--threads", str(th)], threads, coretype)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default="build")
    ap.add_argument("--quick", action="store_true", help="fewer iterations (a smoke run)")
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds (median quoted)")
    ap.add_argument("--force", action="store_true", help="run on a busy machine; the table is marked INVALID")
    a = ap.parse_args()
    load0, valid = quiet_or_exit("train_bench", a.force)
    work = tempfile.mkdtemp(prefix="mola_train_bench.")
    corpus = os.path.join(work, "corpus")
    subprocess.run([os.path.join(a.build, "mola"), "--quiet", "synth", "--out", corpus, "--count", "64", "--seed", "1"],
                   check=True)
    # (config, batch, window, C iterations, torch iterations)
    cases = [("bundled", 128, 64, 4 if a.quick else 20, 2 if a.quick else 10),
             ("mola-v2", 16, 64, 2 if a.quick else 4, 1 if a.quick else 3)]
    rows = []
    for name, B, W, ci, ti in cases:
        cfg = load_cfg(name)
        params = sum(p.numel() for p in M.HumanVAESAN(cfg).parameters())
        for core in CORETYPES:
            res = alternate(lambda th: bench_c(a.build, corpus, name, B, W, ci, work, (th,), core)[:2],
                            lambda th: bench_torch(cfg, B, W, ti, (th,))[:2], (1, 2), a.rounds)
            (c, cc, cth), (t, tc, th) = res["c"], res["t"]
            label = core_label(core)
            rows.append((name, label, cfg["width"], params, B, W, c, cc, cth, t, tc, th, res["ratio"], res["ratio_cpu"]))
            print(f"train_bench: {name} ({label}): C {c:.1f} samples/s ({cth} threads), PyTorch {t:.1f} samples/s "
                  f"({th} threads)", file=sys.stderr)
    load1 = os.getloadavg()
    lines = ["## Training", "",
             "Written by `bench/train_bench.py` (stage-1 training throughput); do not edit by hand.", "",
             machine_line(load0, load1)] + validity_lines(valid, a.rounds) + [
             "- Iterations per timed run: " + "; ".join(f"{c[0]}: C {c[3]}, PyTorch {c[4]}" for c in cases) + (" (--quick)" if a.quick else ""),
             f"- C: `{a.build}/mola train-vae` (ref/train/train_vae.c, batched conv1d as one sgemm per layer), best of "
             "--threads 2 and 1 per round; once with OpenBLAS's kernels as this environment selects them "
             f"(OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', 'unset')}) and once with its AVX-512 "
             "kernels (OPENBLAS_CORETYPE=SkylakeX, as a user may set it on a CPU where it is known to be correct; "
             "the command never switches kernels itself; see doc/training.md)",
             f"- PyTorch {torch.__version__}: tools/mola_torch.py modules, autograd, torch.optim.AdamW; "
             "best of torch.set_num_threads 1 and 2 per round",
             "- One sample = one 64-frame window through VAE forward + backward, the discriminator on the generated "
             "and the real window (PyTorch runs its forward three times, as the released loop; C reuses the "
             "generator-loss forward for the discriminator's generated pass) and both AdamW steps",
             "- samples/s is wall-clock throughput; samples per CPU second divides by the process's CPU time "
             "(user + system, all threads), the fairer figure when other jobs share the cores", "",
             "| model | C build | VAE width | params (VAE + disc.) | batch | C samples/s (threads) "
             "| PyTorch samples/s (threads) | C / PyTorch | C per CPU s | PyTorch per CPU s | C / PyTorch (CPU) |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name, label, w, params, B, W, c, cc, cth, t, tc, th, r, rc in rows:
        lines.append(f"| {name} | {label} | {w} | {params / 1e6:.2f} M | {B} | {c:.1f} ({cth}) | {t:.1f} ({th}) "
                     f"| {r:.2f}x | {cc:.1f} | {tc:.1f} | {rc:.2f}x |")
    write_section(lines, BEGIN, END)
    subprocess.run(["rm", "-rf", work])


if __name__ == "__main__":
    main()
