#!/usr/bin/python3
"""check_official.py — acceptance check of the C float reference at the official mola-v2 size.

  tools/check_official.py [--mola build/mola] [--dataset t2m|kit|both] [--work DIR] [--keep]

Builds official-size models (width 512, DiT 512 x 9, 4 heads; HumanML3D by
default) with random non-zero weights (tools/make_ref_vectors.py's scheme),
saves them as official-format .pth checkpoints, converts them with
tools/convert_checkpoint.py, then runs every conformance subcommand of the C
CLI (info, encode [--sample --noise | --seed], decode [--raw],
denoise with and without --cfg, joints, generate --init-noise --steps 10
--cfg S with a text embedding, with and without --length) and compares each
output with the PyTorch mirror (tools/mola_torch.py) loaded from the same
model file.  Error measure: max|c - ref| / max|ref| over the tensor (the
norm-wise relative error; elementwise relative errors are meaningless near
zero); pass at <= 1e-4.  Prints a table; exit status 1 when anything fails
(2 when the setup itself fails).
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
import make_ref_vectors as R  # noqa: E402
import mola_torch as M  # noqa: E402

TOL = 1e-4


def rel_err(c, r):
    c = np.asarray(c, np.float64)
    r = np.asarray(r, np.float64)
    if c.shape != r.shape:
        return None
    scale = max(np.abs(r).max(), 1e-30)
    return float(np.abs(c - r).max() / scale)


class Check:
    def __init__(self, mola, work):
        self.mola, self.work = mola, work
        self.rows = []

    def cli(self, *args):
        cmd = [self.mola] + [str(a) for a in args]
        t0 = time.time()
        r = subprocess.run(cmd, capture_output=True, text=True)
        dt = time.time() - t0
        if r.returncode != 0:
            msg = (r.stderr.strip().splitlines() or ["(no message)"])[-1]
            return False, f"exit {r.returncode}: {msg}", dt
        return True, "", dt

    def row(self, ds, name, ok, err=None, note="", dt=0.0):
        self.rows.append((ds, name, ok, err, note, dt))

    def compare(self, ds, name, args, outs):
        """Run the CLI; outs: list of (path, reference array, label)."""
        ok, msg, dt = self.cli(*args)
        if not ok:
            self.row(ds, name, False, None, msg, dt)
            return
        for path, ref, label in outs:
            if not os.path.exists(path):
                self.row(ds, f"{name} {label}", False, None, f"no output {os.path.basename(path)}", dt)
                continue
            c = np.load(path)
            e = rel_err(c, ref)
            if e is None:
                self.row(ds, f"{name} {label}", False, None, f"shape {c.shape}, expected {np.shape(ref)}", dt)
            else:
                self.row(ds, f"{name} {label}", e <= TOL, e, "", dt)


def build_models(ds, tmp, g):
    cfg = M.official_config(ds)
    s1, s2 = M.build(cfg)
    R.randomise(s1, g)
    R.randomise(s2, g)
    R.shape_denoiser(s2.denoiser)
    mean, std = R.stats(cfg, g)
    L = cfg["max_frames"] // cfg["latent_factor"]
    init = torch.randn(1, cfg["latent_dim"], L, generator=g)
    text = 0.5 * torch.randn(1, cfg["dit_dim"], generator=g)
    zs = M.sample_latent(s2.denoiser.eval(), text, init, 10, cfg["guidance"])
    R.tune_flag_row(s1.vae, zs[-1])
    p1, p2 = os.path.join(tmp, f"{ds}_stage1.pth"), os.path.join(tmp, f"{ds}_stage2.pth")
    pm, ps = os.path.join(tmp, f"{ds}_mean.npy"), os.path.join(tmp, f"{ds}_std.npy")
    torch.save({"net": s1.state_dict()}, p1)
    torch.save({"stage2_model": s2.state_dict()}, p2)
    np.save(pm, mean)
    np.save(ps, std)
    del s1, s2
    model = os.path.join(tmp, f"{ds}_model.safetensors")
    r = subprocess.run([sys.executable, os.path.join(HERE, "convert_checkpoint.py"), "--stage1", p1,
                        "--stage2", p2, "--mean", pm, "--std", ps, "--quiet", "-o", model],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"check_official: conversion failed: {r.stderr.strip()}")
    os.remove(p1)
    os.remove(p2)
    return model, init, text


def run_dataset(ck, ds, tmp, g):
    t0 = time.time()
    model, init, text = build_models(ds, tmp, g)
    cfg, vae, dit, mean, std, _ = M.load_model_file(model)
    print(f"check_official: {ds}: model ready ({time.time() - t0:.0f} s)", file=sys.stderr)
    C, Z, D, J = cfg["n_feats"] + 1, cfg["latent_dim"], cfg["dit_dim"], cfg["n_joints"]
    s = cfg["guidance"]
    f = lambda n: os.path.join(tmp, f"{ds}_{n}")  # noqa: E731

    def save(name, a):
        np.save(f(name), np.ascontiguousarray(np.asarray(a, np.float32)))
        return f(name)

    ok, msg, dt = ck.cli("info", model)
    ck.row(ds, "info", ok, None, msg, dt)
    with torch.no_grad():
        # encode: mu; sampled z with explicit noise; sampled z from the shared generator
        T = 64
        motion = torch.randn(T, C, generator=g)
        motion[:, -1] = (torch.arange(T) < 41).float()
        mu, logvar = vae.encode(motion[None])
        noise = torch.randn(mu.shape, generator=g)
        xm, nz = save("motion.npy", motion), save("noise.npy", noise[0])
        ck.compare(ds, "encode", ["encode", "--model", model, "--motion", xm, "--out", f("mu.npy")],
                   [(f("mu.npy"), mu[0].numpy(), "mu")])
        ck.compare(ds, "encode --sample --noise",
                   ["encode", "--model", model, "--motion", xm, "--sample", "--noise", nz, "--out", f("z.npy")],
                   [(f("z.npy"), M.VAE.sample(mu, logvar, noise)[0].numpy(), "z")])
        seed_noise = torch.from_numpy(M.mola_randn(7, mu.numel()).reshape(mu.shape))
        ck.compare(ds, "encode --sample --seed 7",
                   ["encode", "--model", model, "--motion", xm, "--sample", "--seed", 7, "--out", f("zs.npy")],
                   [(f("zs.npy"), M.VAE.sample(mu, logvar, seed_noise)[0].numpy(), "z")])
        # decode
        lat = torch.randn(1, Z, 50, generator=g)
        zl = save("latent.npy", lat[0])
        ck.compare(ds, "decode", ["decode", "--model", model, "--latent", zl, "--out", f("dec.npy")],
                   [(f("dec.npy"), vae.decode(lat)[0].numpy(), "(200, C)")])
        ck.compare(ds, "decode --raw", ["decode", "--model", model, "--latent", zl, "--raw", "--out", f("decr.npy")],
                   [(f("decr.npy"), vae.decode_raw(lat)[0].numpy(), "(200, C)")])
        # denoise
        zt = torch.randn(1, Z, 50, generator=g)
        e = 0.5 * torch.randn(1, D, generator=g)
        zp, ep = save("zt.npy", zt[0]), save("text.npy", e[0])
        for ts in (999, 500, 3):
            tt = torch.tensor([ts])
            ck.compare(ds, f"denoise t={ts}", ["denoise", "--model", model, "--latent", zp, "--timestep", ts,
                                               "--text-emb", ep, "--out", f("eps.npy")],
                       [(f("eps.npy"), dit(zt, tt, e)[0].numpy(), "eps")])
            ck.compare(ds, f"denoise t={ts} --cfg {s:g}",
                       ["denoise", "--model", model, "--latent", zp, "--timestep", ts, "--text-emb", ep,
                        "--cfg", s, "--out", f("epsc.npy")],
                       [(f("epsc.npy"), dit(zt, tt, e, cfg_scale=s)[0].numpy(), "eps")])
        # joints
        jf = torch.randn(40, cfg["n_feats"], generator=g)
        jp = save("jfeat.npy", jf)
        ck.compare(ds, "joints", ["joints", "--model", model, "--features", jp, "--out", f("joints.npy")],
                   [(f("joints.npy"), M.feats_to_joints(jf, mean, std, J).numpy(), f"(40, {J}, 3)")])
        # generate: 10 guided steps from a fixed latent, no target length (the flag decides)
        ip, tp = save("init.npy", init[0]), save("gtext.npy", text[0])
        r = M.generate(vae, dit, text, init, mean, std, cfg, steps=10, cfg_scale=s)
        out = f("gen")
        shutil.rmtree(out, ignore_errors=True)
        ck.compare(ds, f"generate 10 steps cfg {s:g}",
                   ["generate", "--model", model, "--text-emb", tp, "--init-noise", ip, "--steps", 10, "--cfg", s,
                    "--out", out],
                   [(os.path.join(out, "latent.npy"), r["latent"][0].numpy(), "latent"),
                    (os.path.join(out, "features.npy"), r["features"].numpy(), f"features ({r['length']} frames)"),
                    (os.path.join(out, "joints.npy"), r["joints"].numpy(), "joints")])
        # generate with a target length N: latent (N + 4) // 4, cut to N
        N = 61
        init2 = torch.randn(1, Z, (N + 4) // 4, generator=g)
        ip2 = save("init2.npy", init2[0])
        r2 = M.generate(vae, dit, text, init2, mean, std, cfg, steps=10, cfg_scale=s, length=N)
        out2 = f("gen2")
        shutil.rmtree(out2, ignore_errors=True)
        ck.compare(ds, f"generate --length {N}",
                   ["generate", "--model", model, "--text-emb", tp, "--init-noise", ip2, "--length", N,
                    "--steps", 10, "--cfg", s, "--out", out2],
                   [(os.path.join(out2, "latent.npy"), r2["latent"][0].numpy(), "latent"),
                    (os.path.join(out2, "features.npy"), r2["features"].numpy(), f"features ({N} frames)"),
                    (os.path.join(out2, "joints.npy"), r2["joints"].numpy(), "joints")])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--mola", default=os.path.join(ROOT, "build", "mola"))
    ap.add_argument("--dataset", default="t2m", choices=["t2m", "kit", "both"])
    ap.add_argument("--work", help="directory for the temporary files (default: a new temp dir)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary files")
    a = ap.parse_args()
    if not os.access(a.mola, os.X_OK):
        print(f"check_official: {a.mola}: no such executable (run make first)", file=sys.stderr)
        return 2
    torch.set_num_threads(max(1, os.cpu_count() or 1))
    tmp = a.work or tempfile.mkdtemp(prefix="mola_check_")
    os.makedirs(tmp, exist_ok=True)
    ck = Check(a.mola, tmp)
    try:
        g = torch.Generator().manual_seed(2024)
        for ds in (["t2m", "kit"] if a.dataset == "both" else [a.dataset]):
            run_dataset(ck, ds, tmp, g)
    finally:
        if not a.keep:
            shutil.rmtree(tmp, ignore_errors=True)
    print(f"{'dataset':7}  {'check':44}  {'rel err':>9}  {'C time':>7}  result")
    fails = 0
    for ds, name, ok, err, note, dt in ck.rows:
        es = f"{err:9.2e}" if err is not None else f"{'-':>9}"
        print(f"{ds:7}  {name:44}  {es}  {dt:6.2f}s  {'ok' if ok else 'FAIL'}{'  ' + note if note else ''}")
        fails += not ok
    print(f"check_official: {len(ck.rows) - fails} ok, {fails} failed (tolerance {TOL:g}, "
          "max|c - ref| / max|ref|)")
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
