#!/usr/bin/python3
"""make_loss_vectors.py — oracle values and gradients of ref/train/losses.c from torch autograd.

Writes vectors/ref/losses/: a predicted and a target motion batch (rows, 264)
with a padded tail (flag 0), mu/logvar, SAN maps, and for each loss its value
and gradient as computed by torch (SmoothL1Loss, BCEWithLogitsLoss, the KL
term, MSELoss and the three SAN losses of doc/model.md "SAN discriminator").
"""
import os
import sys

import numpy as np
import torch
import torch.nn.functional as F

out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "vectors", "ref", "losses")
os.makedirs(out, exist_ok=True)
g = torch.Generator().manual_seed(11)
rows, C = 40, 264
pred = (torch.randn(rows, C, generator=g) * 1.5).requires_grad_()
gt = torch.randn(rows, C, generator=g)
gt[:, -1] = 1.0
gt[30:, -1] = 0.0  # padding after the motion ends

def save(name, t):
    np.save(os.path.join(out, name + ".npy"), t.detach().numpy().astype(np.float32))

save("pred", pred)
save("gt", gt)
vals = {}
mask = gt[:, -1:]
l = F.smooth_l1_loss(mask * pred[:, :263], mask * gt[:, :263])
l.backward()
vals["recon"] = l.item(); save("d_recon", pred.grad); pred.grad = None
l = F.smooth_l1_loss(mask * pred[:, 4:67], mask * gt[:, 4:67])
l.backward()
vals["vel"] = l.item(); save("d_vel", pred.grad); pred.grad = None
l = F.binary_cross_entropy_with_logits(pred[:, -1], gt[:, -1])
l.backward()
vals["bce"] = l.item(); save("d_bce", pred.grad); pred.grad = None

mu = torch.randn(3, 16, 16, generator=g).requires_grad_()
logvar = (torch.randn(3, 16, 16, generator=g) * 0.5).requires_grad_()
save("mu", mu); save("logvar", logvar)
l = (0.5 * (mu ** 2 + logvar.exp() - 1 - logvar)).mean()
l.backward()
vals["kl"] = l.item(); save("d_mu", mu.grad); save("d_logvar", logvar.grad)

a = torch.randn(500, generator=g).requires_grad_()
b = torch.randn(500, generator=g)
save("mse_pred", a); save("mse_target", b)
l = F.mse_loss(a, b)
l.backward()
vals["mse"] = l.item(); save("d_mse", a.grad)

fun = (torch.randn(2, 32, 16, generator=g) * 2).requires_grad_()
dirm = torch.randn(2, 32, 16, generator=g).requires_grad_()
save("san_fun", fun); save("san_dir", dirm)
for name, fn in [
    ("san_real", lambda f, d: -torch.clamp(f - 1, max=0).mean() - d.mean()),
    ("san_fake", lambda f, d: -torch.clamp(-f - 1, max=0).mean() + d.mean()),
    ("san_gen", lambda f, d: -f.mean() - d.mean()),
]:
    fun.grad = None; dirm.grad = None
    l = fn(fun, dirm)
    l.backward()
    vals[name] = l.item(); save("d_fun_" + name, fun.grad); save("d_dir_" + name, dirm.grad)

order = ["recon", "vel", "bce", "kl", "mse", "san_real", "san_fake", "san_gen"]
np.save(os.path.join(out, "values.npy"), np.array([vals[k] for k in order], dtype=np.float64))
with open(os.path.join(out, "README.txt"), "w") as f:
    f.write("values.npy (float64): " + ", ".join(order) + "\n")
print("wrote", out)
