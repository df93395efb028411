#!/usr/bin/python3
"""make_edit_vectors.py — PyTorch oracle of motion editing (doc/model.md "Editing").

  tools/make_edit_vectors.py [--out vectors/ref/edit]

Independent of the C code: the control loss is written with torch autograd
on the mirror modules (tools/mola_torch.py) loaded from the small HumanML3D
oracle model vectors/ref/small/model.safetensors:

  x = decoder(z0) (raw) -> x[:N, :263] * std + mean -> recover_from_ric -> J
  L = sum_frames sum_joints ||(J - y) * m||_2,  m = (y != 0) element by element

and the guided sampler follows doc/model.md "Editing", steps 1-6 (guided denoiser, z0|t,
z0 -= rho_t grad, DDIM eta 0, r_t time-travel repeats re-noising with the
shared generator's numbers, tools/mola_torch.py mola_randn).

Vectors written (float32 unless noted; README.txt lists them):
  grad_*     the loss and its gradient w.r.t. z0, computed in float64 (the
             reference's own rounding out of the way), for a mixed control
             (pelvis path, a few joints, one coordinate left free)
  steps_*    10 guided steps at the small size from a fixed initial latent,
             r = 1 quadratic, r = 1 constant, and r = 2 with --seed 5 noise
Deterministic: a re-run gives byte-identical files.

The same update at the official size is checked by tools/check_edit_official.py.
"""
import argparse
import os
import sys

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
import mola_torch as M  # noqa: E402

N_TRAIN = 1000


# ---- the control loss -----------------------------------------------------------------

def control_loss(vae, z0, control, mean, std, n_joints):
    """z0 (1, Z, L), control (N, J, 3) -> scalar loss (sum of masked joint-error norms)."""
    N = control.shape[0]
    n = mean.shape[0]
    x = vae.decode_raw(z0)[0]                     # (T, C) raw, no sigmoid
    f = x[:N, :n] * std + mean                    # de-normalised (N, n_feats)
    J = M.recover_from_ric(f, n_joints)           # (N, J, 3)
    m = (control != 0).to(J.dtype)
    r = (J - control) * m
    # torch's norm backward is 0 at a zero vector (the definition edit.h uses)
    return torch.norm(r, dim=-1, p=2).sum(), J


def loss_and_grad(vae, z0, control, mean, std, n_joints):
    z = z0.clone().detach().requires_grad_(True)
    with torch.enable_grad():
        loss, J = control_loss(vae, z, control, mean, std, n_joints)
        g, = torch.autograd.grad([loss], [z])
    return loss.detach(), g.detach(), J.detach()


# ---- the guided sampler (doc/model.md "Editing" steps 1-6) -----------------------------------

def step_size(mode, s, t):
    """rho_t in float32 as the release computes it (int64 t, true divisions)."""
    if mode == "constant":
        return torch.tensor(s, dtype=torch.float32)
    tt = torch.tensor(t, dtype=torch.int64)
    return -tt * (tt - N_TRAIN) / N_TRAIN / N_TRAIN * 4 * s


def edit_sample(vae, dit, text, init, control, mean, std, n_joints, steps, cfg_scale, scale, mode="quadratic",
                repeats=None, noise=None):
    """init (1, Z, L); repeats: list of r_t (None: all 1); noise: a flat float32 array of
    time-travel draws consumed in order (the C engine's shared generator).
    Returns the list of latents after every step and the losses of every pass."""
    ac = M.alphas_cumprod()
    z = init.clone()
    zs, losses = [z.clone()], []
    used = 0
    s = cfg_scale if cfg_scale != 0 else 1.0
    for i, t in enumerate(M.ddim_timesteps(steps)):
        prev = t - N_TRAIN // steps
        a_t = ac[t]
        a_prev = ac[prev] if prev >= 0 else ac[0]
        r = repeats[i] if repeats else 1
        for k in range(r):
            with torch.no_grad():
                eps = dit(z, torch.tensor([t]), text, cfg_scale=s)
                z0 = (z - (1 - a_t) ** 0.5 * eps) / a_t ** 0.5
            loss, g, _ = loss_and_grad(vae, z0, control, mean, std, n_joints)
            losses.append(float(loss))
            rho = step_size(mode, scale, t)
            if float(rho) != 0.0:
                z0 = z0 - rho * g
            z = a_prev ** 0.5 * z0 + (1 - a_prev) ** 0.5 * eps
            if k + 1 < r:
                a_s = a_t / a_prev
                n = torch.from_numpy(noise[used:used + z.numel()].reshape(z.shape))
                used += z.numel()
                z = a_s ** 0.5 * z + (1 - a_s) ** 0.5 * n
        zs.append(z.clone())
    return zs, losses


def joints_of(vae, z, mean, std, n_joints, N):
    with torch.no_grad():
        x = vae.decode(z)[0]
        return M.feats_to_joints(x[:N, :-1], mean, std, n_joints)


def mixed_control(N, J, ref_joints, g):
    """Pelvis on every frame (frame 0: x, z = 0, free as in the release), wrists on a few
    frames, both feet on the last frame with one coordinate exactly 0 (free)."""
    c = torch.zeros(N, J, 3)
    c[:, 0] = ref_joints[:, 0] + 0.3 * torch.randn(N, 3, generator=g)
    c[0, 0, 0] = 0.0
    c[0, 0, 2] = 0.0
    for fr in (3, N // 2, N - 2):
        c[fr, 20] = ref_joints[fr, 20] + 0.2 * torch.randn(3, generator=g)
        c[fr, 21] = ref_joints[fr, 21] + 0.2 * torch.randn(3, generator=g)
    c[N - 1, 10] = ref_joints[N - 1, 10] + 0.1
    c[N - 1, 11] = ref_joints[N - 1, 11] - 0.1
    c[N - 1, 11, 1] = 0.0
    return c


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(ROOT, "vectors", "ref", "edit"))
    ap.add_argument("--model", default=os.path.join(ROOT, "vectors", "ref", "small", "model.safetensors"))
    a = ap.parse_args()
    torch.set_num_threads(1)
    os.makedirs(a.out, exist_ok=True)
    cfg, vae, dit, mean, std, _ = M.load_model_file(a.model)
    Z, D, J = cfg["latent_dim"], cfg["dit_dim"], cfg["n_joints"]
    g = torch.Generator().manual_seed(606)
    readme = []

    def save(name, arr, meaning):
        arr = np.ascontiguousarray(np.asarray(arr, np.float32))
        np.save(os.path.join(a.out, name + ".npy"), arr)
        readme.append(f"{name}.npy  {tuple(arr.shape)}  {meaning}")

    # 1. the gradient, float64 throughout
    N = 37
    L = (N + 4) // 4
    z0 = torch.randn(1, Z, L, generator=g)
    with torch.no_grad():
        ref = joints_of(vae, z0, mean, std, J, N)
    control = mixed_control(N, J, ref, g)
    vae64 = M.VAE(cfg)
    vae64.load_state_dict(vae.state_dict())
    vae64 = vae64.double().eval()
    loss, grad, jts = loss_and_grad(vae64, z0.double(), control.double(), mean.double(), std.double(), J)
    save("grad_z0", z0[0], f"z0 (Z, L) = (16, {L}), N(0, 1)")
    save("grad_control", control, f"control (N, J, 3), N = {N}: pelvis every frame, wrists on 3 frames, feet on "
         "the last (one coordinate 0 = free)")
    save("grad_loss", loss.reshape(1), "loss (1) float64 rounded: sum of ||(J - y) * m||_2")
    save("grad_grad", grad[0], "dL/dz0 (Z, L), float64 autograd rounded to float32")
    save("grad_joints", jts, "J of z0 (N, J, 3)")

    # 2. ten guided steps at the small size from a fixed latent
    N2 = 60
    L2 = (N2 + 4) // 4
    init = torch.randn(1, Z, L2, generator=g)
    text = 0.5 * torch.randn(1, D, generator=g)
    demo = np.load("/work/shared/data/mola-demo-controls/control_example_path_zigzag.npy") \
        if os.path.exists("/work/shared/data/mola-demo-controls/control_example_path_zigzag.npy") else None
    # a zigzag-like pelvis path of N2 frames (the release's zigzag, subsampled) at a small scale
    ctrl2 = torch.zeros(N2, J, 3)
    if demo is not None:
        idx = np.linspace(0, demo.shape[0] - 1, N2).round().astype(int)
        ctrl2[:, 0] = torch.from_numpy(demo[idx, 0].copy()) * 0.5
        ctrl2[0, 0, 0] = ctrl2[0, 0, 2] = 0.0
    else:
        raise SystemExit("make_edit_vectors: the release's zigzag control is missing")
    save("steps_init", init[0], f"initial latent (Z, L) = (16, {L2}), N = {N2} frames")
    save("steps_text", text[0], f"text embedding ({D})")
    save("steps_control", ctrl2, f"control ({N2}, 22, 3): the release's zigzag pelvis path subsampled, x 0.5")
    cases = [("q", "quadratic", 2.0, None, None, "r = 1, quadratic, edit scale 2, cfg 11"),
             ("c", "constant", 0.3, None, None, "r = 1, constant 0.3, cfg 11")]
    rep = [2] * 10
    noise = M.mola_randn(5, Z * L2 * 10)
    cases.append(("r2", "quadratic", 2.0, rep, noise, "r = 2 every step, time-travel noise from --seed 5 "
                  "(mola_randn_q16 / 65536 in C order), quadratic 2, cfg 11"))
    for tag, mode, s, reps, nz, what in cases:
        zs, losses = edit_sample(vae, dit, text, init, ctrl2, mean, std, J, 10, 11.0, s, mode, reps, nz)
        save(f"steps_{tag}_latents", torch.cat(zs, 0), f"(11, Z, L) latents before step 1 and after each of 10 "
             f"steps; {what}")
        save(f"steps_{tag}_losses", np.array(losses), "control loss of every pass (float32)")
    with open(os.path.join(a.out, "README.txt"), "w") as fh:
        fh.write("Editing vectors (tools/make_edit_vectors.py), model vectors/ref/small/model.safetensors.\n")
        fh.write("\n".join(readme) + "\n")


if __name__ == "__main__":
    main()
