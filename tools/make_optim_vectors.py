#!/usr/bin/python3
"""make_optim_vectors.py — oracle data for ref/train/optim.c from torch.optim.AdamW.

Writes vectors/ref/optim/: a parameter, 5 gradients, and the parameter and
moments after each of 5 AdamW steps (lr 2e-4, betas 0.9/0.99, eps 1e-8,
weight decay 0.01), plus the two learning-rate schedules sampled at a few
iterations.  Deterministic: re-running gives byte-identical files.
"""
import math
import os
import sys

import numpy as np
import torch

out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "vectors", "ref", "optim")
os.makedirs(out, exist_ok=True)
g = torch.Generator().manual_seed(7)
p0 = torch.randn(3, 17, generator=g)
grads = torch.randn(5, 3, 17, generator=g) * torch.tensor([1e-3, 1.0, 30.0]).view(1, 3, 1)
w = torch.nn.Parameter(p0.clone())
opt = torch.optim.AdamW([w], lr=2e-4, betas=(0.9, 0.99), eps=1e-8, weight_decay=0.01)
after, ms, vs = [], [], []
for i in range(5):
    w.grad = grads[i].clone()
    opt.step()
    st = opt.state[w]
    after.append(w.detach().clone())
    ms.append(st["exp_avg"].clone())
    vs.append(st["exp_avg_sq"].clone())
np.save(os.path.join(out, "adamw_p0.npy"), p0.numpy().astype(np.float32))
np.save(os.path.join(out, "adamw_grads.npy"), grads.numpy().astype(np.float32))
np.save(os.path.join(out, "adamw_params.npy"), torch.stack(after).numpy().astype(np.float32))
np.save(os.path.join(out, "adamw_m.npy"), torch.stack(ms).numpy().astype(np.float32))
np.save(os.path.join(out, "adamw_v.npy"), torch.stack(vs).numpy().astype(np.float32))

# Schedules, computed independently of the C formulas' code:
# stage 1 = torch MultiStepLR after a linear warm-up lr*(it+1)/(warmup+1) (T2M-GPT's ramp);
# stage 2 = torch LinearLR (from 1e-8) then CosineAnnealingLR to the floor 1e-6.
its = np.array([0, 1, 5, 9, 10, 11, 9999, 10000, 10001, 19999], dtype=np.int64)
w2 = torch.nn.Parameter(torch.zeros(1))
o2 = torch.optim.SGD([w2], lr=1e-4)
sch = torch.optim.lr_scheduler.MultiStepLR(o2, milestones=[10000], gamma=0.1)
lr_ms = {}
for it in range(20000):
    lr_ms[it] = 1e-4 * (it + 1) / 11 if it < 10 else o2.param_groups[0]["lr"]
    o2.step()
    sch.step()
ms_vals = np.array([lr_ms[int(i)] for i in its], dtype=np.float64)
np.save(os.path.join(out, "lr_multistep_its.npy"), its)
np.save(os.path.join(out, "lr_multistep.npy"), ms_vals)
its2 = np.array([0, 1, 50, 99, 100, 101, 5000, 99999], dtype=np.int64)
w3 = torch.nn.Parameter(torch.zeros(1))
o3 = torch.optim.SGD([w3], lr=1e-4)
warm = torch.optim.lr_scheduler.LinearLR(o3, start_factor=1e-4, end_factor=1.0, total_iters=100)
cos = torch.optim.lr_scheduler.CosineAnnealingLR(o3, T_max=100000 - 100, eta_min=1e-6)
seq = torch.optim.lr_scheduler.SequentialLR(o3, [warm, cos], milestones=[100])
lr_cos = {}
for it in range(100000):
    lr_cos[it] = o3.param_groups[0]["lr"]
    o3.step()
    seq.step()
cos_vals = [lr_cos[int(i)] for i in its2]
np.save(os.path.join(out, "lr_cosine_its.npy"), its2)
np.save(os.path.join(out, "lr_cosine.npy"), np.array(cos_vals, dtype=np.float64))
print("wrote", out)
