#!/usr/bin/python3
"""make_kernel_vectors.py — PyTorch oracle vectors for the float kernels.

Writes small input / output .npy pairs (float32, C order) for every kernel of
ref/kernels/kernels.h, and PyTorch autograd gradients for every backward pass of
ref/grad/kernels_backward.h, under vectors/ref/kernels/.  The C tests
(tests/test_kernels.c, tests/test_kernels_backward.c) read them; they never
run Python.

File naming: <case>_<tensor>.npy, e.g. conv1d_s2p1k4_inp.npy.  Scalars the C
test needs (stride, padding, ...) are in <case>_cfg.npy as float32.
Gradients: <case>_dout.npy (the upstream gradient, random) and
<case>_d<name>.npy (d loss / d name with loss = sum(out * dout)).

Deterministic: each case seeds its own generator from its name (crc32), runs
single-threaded, and np.save writes the same bytes every time.

Usage: tools/make_kernel_vectors.py [OUTDIR]   (default vectors/ref/kernels)
"""
import math
import os
import sys
import zlib

import numpy as np
import torch
import torch.nn.functional as F

torch.set_num_threads(1)
OUT = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
    os.path.dirname(os.path.abspath(__file__)), "..", "vectors", "ref", "kernels")
written = []


def gen(case):
    """A torch generator seeded from the case name (stable across runs)."""
    g = torch.Generator()
    g.manual_seed(zlib.crc32(case.encode()))
    return g


def randn(g, *shape, scale=1.0):
    return (torch.randn(*shape, generator=g, dtype=torch.float32) * scale).requires_grad_(True)


def save(case, name, t):
    a = t.detach().numpy() if isinstance(t, torch.Tensor) else np.asarray(t)
    a = np.ascontiguousarray(a.astype(np.float32))
    path = os.path.join(OUT, f"{case}_{name}.npy")
    np.save(path, a)
    written.append(path)


def grads(case, out, inputs, g):
    """Backpropagate loss = sum(out * dout) for a random dout; save dout and
    the gradient of every named input."""
    dout = torch.randn(out.shape, generator=g, dtype=torch.float32)
    tensors = [t for t in inputs.values()]
    gs = torch.autograd.grad(out, tensors, grad_outputs=dout, allow_unused=True)
    save(case, "dout", dout)
    for (name, _), gr in zip(inputs.items(), gs):
        save(case, "d" + name, gr if gr is not None else torch.zeros_like(inputs[name]))


# ---- conv1d: (name, Cin, T, Cout, K, stride, pad, dilation, bias) ------------
CONV = [
    ("conv1d_k3p1", 5, 17, 6, 3, 1, 1, 1, True),       # the VAE's k3 p1 convs, odd length
    ("conv1d_s2p1k4", 4, 16, 5, 4, 2, 1, 1, True),     # the encoder's downsampling conv
    ("conv1d_s2p1k4_odd", 3, 15, 4, 4, 2, 1, 1, True),  # odd length with stride 2
    ("conv1d_d9p9", 4, 20, 4, 3, 1, 9, 9, True),       # ResConv1DBlock dilation 9
    ("conv1d_d3p3", 3, 11, 5, 3, 1, 3, 3, False),      # dilation 3, no bias
    ("conv1d_k1", 6, 9, 7, 1, 1, 0, 1, True),          # pointwise (the 1x1 convs)
    ("conv1d_k1_nobias", 16, 7, 16, 1, 1, 0, 1, False),  # the denoiser's 1x1 convs
    ("conv1d_len1", 5, 1, 3, 3, 1, 1, 1, True),        # one frame
    ("conv1d_s2p2", 3, 10, 2, 3, 2, 2, 1, True),       # stride 2 with padding 2
    ("conv1d_s3p0d2", 2, 13, 3, 2, 3, 0, 2, True),     # stride 3, dilation 2, no padding
    ("conv1d_wide", 48, 24, 40, 3, 1, 1, 1, True),     # a longer reduction (Cin*K = 144)
]

# ---- linear: (name, N, Din, Dout, bias) -------------------------------------
LINEAR = [
    ("linear_bias", 7, 13, 9, True),
    ("linear_nobias", 5, 16, 24, False),
    ("linear_n1", 1, 8, 3, True),
    ("linear_wide", 6, 256, 32, True),
]

# ---- layernorm: (name, N, D, beta, scale, offset) --------------------------
LAYERNORM = [
    ("layernorm_nobeta", 6, 32, False, 1.0, 0.0),
    ("layernorm_beta", 4, 17, True, 1.0, 0.0),
    ("layernorm_n1", 1, 8, False, 3.0, 5.0),
    ("layernorm_offset", 3, 64, True, 0.5, 20.0),  # mean far from zero
]

# ---- attention: (name, N, D, heads, R) --------------------------------------
ATTENTION = [
    ("attention_h4_rhalf", 7, 64, 4, 8),   # head_dim 16, R < head_dim
    ("attention_h4_rfull", 5, 128, 4, 32),  # head_dim 32 = R (small official configs)
    ("attention_h1", 6, 32, 1, 16),        # one head, R = head_dim / 2
    ("attention_n1", 1, 64, 4, 16),        # one token (rotary is the identity)
    ("attention_h2_r0", 4, 16, 2, 0),      # no rotation at all
]

# ---- rotary: (name, N, heads, head_dim, R) ----------------------------------
ROTARY = [
    ("rotary_rhalf", 6, 2, 16, 8),
    ("rotary_rfull", 5, 3, 32, 32),
    ("rotary_official", 4, 1, 128, 64),
]


def rotate_half(x):
    x1, x2 = x.chunk(2, dim=-1)
    return torch.cat((-x2, x1), dim=-1)


def inv_freq_of(R):
    # RotaryEmbedding(dim=R): 1 / 10000 ** (arange(0, R, 2) / R)
    return 1.0 / (10000 ** (torch.arange(0, R, 2).float() / R))


def rotary_torch(x, inv_freq, R):
    """x (B?, N, head_dim) or (heads, N, head_dim) as apply_rotary_pos_emb."""
    N = x.shape[-2]
    t = torch.arange(N).to(torch.float32)
    freqs = torch.einsum("i , j -> i j", t, inv_freq)
    freqs = torch.cat((freqs, freqs), dim=-1)
    xr, xp = x[..., :R], x[..., R:]
    xr = (xr * freqs.cos()) + (rotate_half(xr) * freqs.sin())
    return torch.cat((xr, xp), dim=-1)


def attention_torch(qkv, N, D, heads, R):
    hd = D // heads
    q, k, v = qkv.chunk(3, dim=-1)
    q, k, v = (t.reshape(N, heads, hd).transpose(0, 1) for t in (q, k, v))  # (h, N, hd)
    if R > 0:
        inv = inv_freq_of(R)
        q, k = rotary_torch(q, inv, R), rotary_torch(k, inv, R)
    scale = 1.0 / (hd ** 0.5)
    dots = torch.einsum("h i d, h j d -> h i j", q, k) * scale
    att = F.softmax(dots, dim=-1, dtype=torch.float32)
    out = torch.einsum("h i j, h j d -> h i d", att, v)
    return out.transpose(0, 1).reshape(N, D), att


def main():
    os.makedirs(OUT, exist_ok=True)

    for name, Cin, T, Cout, K, s, p, d, has_bias in CONV:
        g = gen(name)
        x = randn(g, 1, Cin, T)
        w = randn(g, Cout, Cin, K, scale=1.0 / math.sqrt(Cin * K))
        b = randn(g, Cout) if has_bias else None
        y = F.conv1d(x, w, b, stride=s, padding=p, dilation=d)
        save(name, "inp", x[0]); save(name, "weight", w)
        if has_bias: save(name, "bias", b)
        save(name, "cfg", [s, p, d])
        save(name, "out", y[0])
        ins = {"inp": x, "weight": w}
        if has_bias: ins["bias"] = b
        grads(name, y, ins, g)

    for name, C, T in [("upsample2", 3, 5), ("upsample2_len1", 2, 1)]:
        g = gen(name)
        x = randn(g, 1, C, T)
        y = F.interpolate(x, scale_factor=2, mode="nearest")
        save(name, "inp", x[0]); save(name, "out", y[0])
        grads(name, y, {"inp": x}, g)

    for name, N, Din, Dout, has_bias in LINEAR:
        g = gen(name)
        x = randn(g, N, Din)
        w = randn(g, Dout, Din, scale=1.0 / math.sqrt(Din))
        b = randn(g, Dout) if has_bias else None
        y = F.linear(x, w, b)
        save(name, "inp", x); save(name, "weight", w)
        if has_bias: save(name, "bias", b)
        save(name, "out", y)
        ins = {"inp": x, "weight": w}
        if has_bias: ins["bias"] = b
        grads(name, y, ins, g)

    for name, N, D, has_beta, scale, offset in LAYERNORM:
        g = gen(name)
        x = (torch.randn(N, D, generator=g) * scale + offset).requires_grad_(True)
        gamma = (1.0 + 0.3 * torch.randn(D, generator=g)).requires_grad_(True)
        beta = randn(g, D, scale=0.5) if has_beta else torch.zeros(D)
        y = F.layer_norm(x, (D,), weight=gamma, bias=beta, eps=1e-5)
        save(name, "inp", x); save(name, "gamma", gamma)
        if has_beta: save(name, "beta", beta)
        save(name, "out", y)
        ins = {"inp": x, "gamma": gamma}
        if has_beta: ins["beta"] = beta
        grads(name, y, ins, g)

    # elementwise: values around zero, large magnitudes, exact zeros
    g = gen("act")
    xa = torch.cat([torch.randn(40, generator=g) * 3, torch.tensor([0.0, -0.0, 20.0, -20.0, 90.0, -90.0,
                                                                   1e-3, -1e-3])])
    for name, fn in [("relu", F.relu), ("leaky_relu", lambda t: F.leaky_relu(t, 0.01)),
                     ("leaky_relu02", lambda t: F.leaky_relu(t, 0.2)), ("silu", F.silu),
                     ("sigmoid", torch.sigmoid)]:
        x = xa.clone().requires_grad_(True)
        y = fn(x)
        save(name, "inp", x); save(name, "out", y)
        grads(name, y, {"inp": x}, gen(name))

    for name, N, H in [("swiglu", 5, 12), ("swiglu_n1", 1, 7)]:
        g = gen(name)
        x = randn(g, N, 2 * H, scale=2.0)
        a, gate = x.chunk(2, dim=-1)
        y = a * F.silu(gate)
        save(name, "inp", x); save(name, "out", y)
        grads(name, y, {"inp": x}, g)

    # Fourier features as stable-audio-tools' FourierFeatures: f = 2 pi t w^T
    for name, F_, t in [("fourier_t0", 8, 0.0), ("fourier_t1", 8, 1.0), ("fourier_t500", 16, 500.0),
                        ("fourier_t999", 128, 999.0)]:
        g = gen(name)
        w = randn(g, F_, 1)
        tt = torch.tensor([[t]], dtype=torch.float32)
        f = 2 * math.pi * tt @ w.T
        y = torch.cat([f.cos(), f.sin()], dim=-1)[0]
        save(name, "weight", w[:, 0]); save(name, "cfg", [t]); save(name, "out", y)
        grads(name, y, {"weight": w}, g)

    for name, N, heads, hd, R in ROTARY:
        g = gen(name)
        x = randn(g, N, heads, hd)
        inv = inv_freq_of(R)
        t = torch.arange(N).to(torch.float32)
        freqs = torch.einsum("i , j -> i j", t, inv)
        y = rotary_torch(x.transpose(0, 1), inv, R).transpose(0, 1)
        save(name, "inp", x); save(name, "inv_freq", inv)
        save(name, "cos", freqs.cos()); save(name, "sin", freqs.sin())
        save(name, "cfg", [R]); save(name, "out", y)
        grads(name, y, {"inp": x}, g)

    for name, N, D, heads, R in ATTENTION:
        g = gen(name)
        qkv = randn(g, N, 3 * D)
        y, att = attention_torch(qkv, N, D, heads, R)
        save(name, "qkv", qkv)
        if R > 0: save(name, "inv_freq", inv_freq_of(R))
        save(name, "cfg", [heads, R]); save(name, "out", y); save(name, "att", att)
        grads(name, y, {"qkv": qkv}, g)

    total = sum(os.path.getsize(p) for p in written)
    print(f"wrote {len(written)} files, {total} bytes, to {os.path.normpath(OUT)}")


if __name__ == "__main__":
    main()
