#!/usr/bin/python3
"""check_edit_official.py — acceptance check of `mola edit` at the official mola-v2 size.

  tools/check_edit_official.py [--mola build/mola] [--work DIR] [--keep]

Builds the official-size HumanML3D models with random non-zero weights
exactly as tools/check_official.py does (its build_models), then runs the C
CLI `mola edit` from a fixed initial latent for 10 guided steps (cfg 11) on
the release's zigzag control (100 frames, latent 16 x 26) and compares the
result with the PyTorch implementation of the same update
(tools/make_edit_vectors.py edit_sample: torch autograd through the mirror
decoder, de-normalisation and recover_from_ric):
  - r = 1, quadratic step size (the release's update), edit scale 0.05
  - r = 1, constant step size 0.02
  - r = 2 on every step with --seed 3 (time-travel noise: the shared
    generator, tools/mola_torch.py mola_randn), quadratic 0.05
  - r = 1, quadratic, the release's default scale 0.6: reported, not gated
    (nor is the r = 2 row: twice the passes, twice the amplification).
    With random official-size weights the control loss is huge (~740 m
    summed over 100 frames) and steps of up to 0.6 x its gradient make the
    10-step map ill-conditioned: a 1e-6 relative change of the initial
    latent moves PyTorch's own result by about as much as C differs from
    it; the "torch sensitivity" column measures this for every row.
Error: max|c - ref| / max|ref| of latent.npy and joints.npy; pass at <= 1e-3.
Also checks --edit-scale 0 against `mola generate --length 100` (the same
run without guidance: identical latents).  Exit 1 on a failure.
"""
import argparse
import json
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
import check_official as CO  # noqa: E402
import make_edit_vectors as E  # noqa: E402
import mola_torch as M  # noqa: E402

TOL = 1e-3
ZIGZAG = "/work/shared/data/mola-demo-controls/control_example_path_zigzag.npy"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--mola", default=os.path.join(ROOT, "build", "mola"))
    ap.add_argument("--work")
    ap.add_argument("--keep", action="store_true")
    a = ap.parse_args()
    if not os.access(a.mola, os.X_OK):
        print(f"check_edit_official: {a.mola}: no such executable (run make first)", file=sys.stderr)
        return 2
    torch.set_num_threads(max(1, os.cpu_count() or 1))
    tmp = a.work or tempfile.mkdtemp(prefix="mola_edit_check_")
    os.makedirs(tmp, exist_ok=True)
    rows = []
    try:
        g = torch.Generator().manual_seed(2024)
        t0 = time.time()
        model, _, text = CO.build_models("t2m", tmp, g)
        cfg, vae, dit, mean, std, _ = M.load_model_file(model)
        print(f"check_edit_official: model ready ({time.time() - t0:.0f} s)", file=sys.stderr)
        Z, J = cfg["latent_dim"], cfg["n_joints"]
        control = torch.from_numpy(np.load(ZIGZAG))
        N = control.shape[0]
        L = (N + 4) // 4
        init = torch.randn(1, Z, L, generator=g)
        ip, tp = os.path.join(tmp, "init.npy"), os.path.join(tmp, "text.npy")
        np.save(ip, init[0].numpy())
        np.save(tp, text[0].numpy())
        # (name, step size, scale, r, seed, gated): gated rows (the acceptance: r = 1) must pass;
        # r = 2 and the release's default scale 0.6 are reported with their conditioning but not gated
        cases = [("r=1 quadratic s=0.05", "quadratic", 0.05, 1, 0, True),
                 ("r=1 constant s=0.02", "constant", 0.02, 1, 0, True),
                 ("r=2 quadratic s=0.05 seed 3", "quadratic", 0.05, 2, 3, False),
                 ("r=1 quadratic s=0.6 (release default)", "quadratic", 0.6, 1, 0, False)]
        # conditioning: the same torch run from init * (1 + 1e-6 u), u = +-1: how far a
        # float32-rounding-sized change of the input moves the result
        pert = init * (1 + 1e-6 * torch.sign(torch.randn(init.shape, generator=g)))
        for name, mode, s, r, seed, gated in cases:
            noise = M.mola_randn(seed, Z * L * 10 * (r - 1)) if r > 1 else None
            tt = time.time()
            zs, losses = E.edit_sample(vae, dit, text, init, control, mean, std, J, 10, 11.0, s, mode,
                                       [r] * 10 if r > 1 else None, noise)
            ref_j = E.joints_of(vae, zs[-1], mean, std, J, N)
            zp, _ = E.edit_sample(vae, dit, text, pert, control, mean, std, J, 10, 11.0, s, mode,
                                  [r] * 10 if r > 1 else None, noise)
            cond = CO.rel_err(zp[-1][0].numpy(), zs[-1][0].numpy())
            dt_t = time.time() - tt
            out = os.path.join(tmp, "out_" + str(len(rows)))
            cmd = [a.mola, "edit", "--model", model, "--text-emb", tp, "--control", ZIGZAG, "--init-noise", ip,
                   "--steps", "10", "--cfg", "11", "--edit-scale", str(s), "--step-size", mode, "--repeats", str(r),
                   "--seed", str(seed), "--out", out]
            tc = time.time()
            p = subprocess.run(cmd, capture_output=True, text=True)
            dt_c = time.time() - tc
            if p.returncode != 0:
                rows.append((name, None, None, False, p.stderr.strip(), dt_c, dt_t))
                continue
            el = CO.rel_err(np.load(os.path.join(out, "latent.npy")), zs[-1][0].numpy())
            ej = CO.rel_err(np.load(os.path.join(out, "joints.npy")), ref_j.numpy())
            ce = json.load(open(os.path.join(out, "control_error.json")))
            note = (f"torch sensitivity to a 1e-6 input change {cond:.2e}; loss first/last pass "
                    f"{losses[0]:.4g}/{losses[-1]:.4g}; C kps_mean_err {ce['kps_mean_err']:.4g}")
            good = el is not None and ej is not None and max(el, ej) <= TOL
            if not gated:
                note = "(not gated) " + note
            rows.append((name, el, ej, good or not gated, note, dt_c, dt_t))
        # edit scale 0 == generate --length N from the same latent
        o0, og = os.path.join(tmp, "e0"), os.path.join(tmp, "g0")
        p0 = subprocess.run([a.mola, "edit", "--model", model, "--text-emb", tp, "--control", ZIGZAG, "--init-noise",
                             ip, "--steps", "10", "--cfg", "11", "--edit-scale", "0", "--out", o0],
                            capture_output=True, text=True)
        p1 = subprocess.run([a.mola, "generate", "--model", model, "--text-emb", tp, "--init-noise", ip,
                             "--length", str(N), "--steps", "10", "--cfg", "11", "--out", og],
                            capture_output=True, text=True)
        if p0.returncode or p1.returncode:
            rows.append(("edit-scale 0 == generate", None, None, False, (p0.stderr + p1.stderr).strip(), 0, 0))
        else:
            same = np.array_equal(np.load(os.path.join(o0, "latent.npy")), np.load(os.path.join(og, "latent.npy")))
            rows.append(("edit-scale 0 == generate --length 100", 0.0 if same else None, None, same,
                         "bit-identical latent" if same else "latents differ", 0, 0))
    finally:
        if not a.keep:
            shutil.rmtree(tmp, ignore_errors=True)
    print(f"{'check':40}  {'latent':>9}  {'joints':>9}  {'C s':>6}  {'torch s':>7}  result")
    fails = 0
    for name, el, ej, ok, note, dc, dt in rows:
        f = lambda e: f"{e:9.2e}" if e is not None else f"{'-':>9}"  # noqa: E731
        print(f"{name:40}  {f(el)}  {f(ej)}  {dc:6.1f}  {dt:7.1f}  {'ok' if ok else 'FAIL'}  {note}")
        fails += not ok
    print(f"check_edit_official: {len(rows) - fails} ok, {fails} failed (tolerance {TOL:g}, max|c - ref| / max|ref|)")
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
