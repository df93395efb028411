#!/usr/bin/python3
"""train_bench_dit.py — stage-2 training throughput (samples/s): `mola
train-diffusion` (C, ref/train/train_diffusion.c + ref/train/dit_train.c) against the same
training step in PyTorch (tools/mola_torch.py's DiffusionTransformer,
autograd, torch.optim.AdamW), at the mola-v2 size and at the bundled size, on
the same machine in one run.

One sample = one 50-frame latent (200 motion frames) through the denoiser
forward + backward at a random timestep, 10 % of the text embeddings zeroed,
MSE against the noise, and the AdamW step.  The C loop draws its samples
from a VAE-encoded corpus in memory (a `mola synth` corpus, an initialised
VAE from `mola train-vae --iters 0`, random .npy text embeddings); the corpus
encoding is not timed.  PyTorch gets random latents.  torch.set_num_threads
is tried with 1 and 2 and the best is reported; C tries --threads 2 and 1.

Usage: bench/train_bench_dit.py [--build build] [--quick]
Writes the "Training (stage 2)" section of doc/performance.md (between the
markers below, leaving the rest of the file alone) and prints the table.
"""
import argparse
import os
import subprocess
import sys
import tempfile

import numpy as np
import torch
import torch.nn.functional as F

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools"))
import mola_torch as M  # noqa: E402
sys.path.insert(0, os.path.join(ROOT, "bench"))
from benchlib import (CORETYPES, alternate, best_c, best_torch, core_label, load_cfg, machine_line,  # noqa: E402
                      quiet_or_exit, validity_lines, write_section)  # noqa: E402

BEGIN = "<!-- train-bench-dit:begin (bench/train_bench_dit.py) -->"
END = "<!-- train-bench-dit:end -->"


def torch_step_fn(cfg, B):
    dit = M.DiffusionTransformer(cfg)
    opt = torch.optim.AdamW(dit.parameters(), lr=1e-4, betas=(0.9, 0.99))  # weight decay: torch's default
    ac = M.alphas_cumprod()
    Z, D, L = cfg["latent_dim"], cfg["dit_dim"], cfg["max_frames"] // 4

    def step():
        z0 = torch.randn(B, Z, L)
        t = torch.randint(0, 1000, (B,))
        text = torch.randn(B, D) * (torch.rand(B, 1) >= 0.1).float()
        n = torch.randn_like(z0)
        a = ac[t].view(B, 1, 1)
        zt = a.sqrt() * z0 + (1 - a).sqrt() * n
        loss = F.mse_loss(dit(zt, t, text), n)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return step


def bench_torch(cfg, B, iters, threads):
    return best_torch(lambda: torch_step_fn(cfg, B), B, iters, threads)


def prepare(build, work, corpus, cfgname):
    """An initialised VAE of the config and random text embeddings of its width."""
    cfgp = os.path.join(ROOT, "models", "configs", cfgname + ".json")
    vae = os.path.join(work, cfgname + "_vae.safetensors")
    subprocess.run([os.path.join(build, "mola"), "--quiet", "train-vae", "--data", corpus, "--config", cfgp, "--out",
                    vae, "--iters", "0"], check=True)
    D = load_cfg(cfgname)["dit_dim"]
    emb = os.path.join(work, cfgname + "_emb")
    os.makedirs(emb, exist_ok=True)
    rng = np.random.default_rng(1)
    for name in open(os.path.join(corpus, "train.txt")).read().split():
        np.save(os.path.join(emb, name + ".npy"), rng.standard_normal((3, D)).astype(np.float32))
    return vae, emb


def bench_c(build, corpus, vae, emb, cfgname, B, iters, work, threads, coretype=None):
    return best_c("train_bench_dit", lambda th: [
        os.path.join(build, "mola"), "train-diffusion", "--data", corpus, "--vae", vae, "--text-emb-dir", emb,
        "--out", os.path.join(work, cfgname + "_dit.safetensors"), "--iters", str(iters), "--batch", str(B),
        "--threads", str(th)], threads, coretype)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default="build")
    ap.add_argument("--quick", action="store_true", help="fewer iterations (a smoke run)")
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds (median quoted)")
    ap.add_argument("--force", action="store_true", help="run on a busy machine; the table is marked INVALID")
    a = ap.parse_args()
    load0, valid = quiet_or_exit("train_bench_dit", a.force)
    work = tempfile.mkdtemp(prefix="mola_train_bench_dit.")
    corpus = os.path.join(work, "corpus")
    subprocess.run([os.path.join(a.build, "mola"), "--quiet", "synth", "--out", corpus, "--count", "64", "--seed", "1"],
                   check=True)
    # (config, batch, C iterations, torch iterations)
    cases = [("bundled", 64, 5 if a.quick else 30, 3 if a.quick else 15),
             ("mola-v2", 16, 2 if a.quick else 4, 1 if a.quick else 3)]
    rows = []
    for name, B, ci, ti in cases:
        cfg = load_cfg(name)
        params = sum(p.numel() for p in M.DiffusionTransformer(cfg).parameters())
        vae, emb = prepare(a.build, work, corpus, name)
        for core in CORETYPES:
            res = alternate(lambda th: bench_c(a.build, corpus, vae, emb, name, B, ci, work, (th,), core)[:2],
                            lambda th: bench_torch(cfg, B, ti, (th,))[:2], (1, 2), a.rounds)
            (c, cc, cth), (t, tc, th) = res["c"], res["t"]
            label = core_label(core)
            rows.append((name, label, cfg["dit_dim"], cfg["dit_depth"], params, B, c, cc, cth, t, tc, th,
                         res["ratio"], res["ratio_cpu"]))
            print(f"train_bench_dit: {name} ({label}): C {c:.1f} samples/s ({cth} threads), PyTorch {t:.1f} "
                  f"samples/s ({th} threads)", file=sys.stderr)
    load1 = os.getloadavg()
    lines = ["## Training (stage 2)", "",
             "Written by `bench/train_bench_dit.py` (stage-2 training throughput); do not edit by hand.", "",
             machine_line(load0, load1)] + validity_lines(valid, a.rounds) + [
             "- Iterations per timed run: " + "; ".join(f"{c[0]}: C {c[2]}, PyTorch {c[3]}" for c in cases) + (" (--quick)" if a.quick else ""),
             f"- C: `{a.build}/mola train-diffusion` (ref/train/dit_train.c: every linear layer one sgemm over the B*51 "
             "tokens, forward and backward), best of --threads 2 and 1 per round; once with OpenBLAS's kernels as this "
             f"environment selects them (OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', 'unset')}) and once "
             "with OPENBLAS_CORETYPE=SkylakeX (the command never changes kernels itself; a user may set "
             "SkylakeX on a CPU where it is known to compute correctly, see doc/training.md)",
             f"- PyTorch {torch.__version__}: tools/mola_torch.py DiffusionTransformer, autograd, torch.optim.AdamW; "
             "best of torch.set_num_threads 1 and 2 per round",
             "- One sample = one 50-frame latent through the denoiser forward + backward and the AdamW step "
             "(the corpus encoding by the frozen VAE is not timed)",
             "- samples/s is wall-clock throughput; samples per CPU second divides by the process's CPU time "
             "(all threads), the fairer figure when other jobs share the cores", "",
             "| model | C build | DiT width x depth | DiT params | batch | C samples/s (threads) "
             "| PyTorch samples/s (threads) | C / PyTorch | C per CPU s | PyTorch per CPU s | C / PyTorch (CPU) |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name, label, w, dep, params, B, c, cc, cth, t, tc, th, r, rc in rows:
        lines.append(f"| {name} | {label} | {w} x {dep} | {params / 1e6:.3f} M | {B} | {c:.1f} ({cth}) | {t:.1f} ({th}) "
                     f"| {r:.2f}x | {cc:.1f} | {tc:.1f} | {rc:.2f}x |")
    write_section(lines, BEGIN, END)
    subprocess.run(["rm", "-rf", work])


if __name__ == "__main__":
    main()
