#!/usr/bin/python3
"""make_gru_vectors.py — PyTorch autograd oracle data for ref/text/gru.c and the
contrastive training's backward passes (ref/train/train_match.c).

    /usr/bin/python3 tools/make_gru_vectors.py [OUT_DIR]   (default vectors/ref/gru)

Writes two safetensors files (F32 only; integer inputs stored as floats):

  bigru.safetensors   a bidirectional torch.nn.GRU (In 5, H 4) over B 3
      sequences of lengths 6, 3, 1 (pack_padded_sequence, learned initial
      state h0 (2, H)): inputs x (3, 6, 5), lens (3,), h0 (2, 4), the eight
      gru.* weights (official names), dcat (3, 8) the loss weights
      (loss = sum(cat * dcat)); outputs cat (3, 8) = [h_fwd | h_bwd] and
      grad.<name> for x, h0 and every weight.

  match.safetensors   a small T2M-structured evaluator (the modules of
      make_evaluator_vectors.py, distinct sizes) under the official names,
      metadata max_motion_len / max_tokens, plus inputs motion (4, 16, P+4)
      with motion_lens (4,), word_emb (4, 7, W), pos_onehot (4, 7, 15),
      cap_lens (4,), group (4,) (items 1 and 3 share a caption) and tau;
      outputs text_emb, motion_emb (4, C), loss (1,) — the symmetric InfoNCE
      of train_match.h with logits -|t_i - m_j|^2 / tau, same-group
      off-diagonal pairs masked — and grad.<name> of every evaluator tensor
      and grad.word_emb.
Double precision throughout (the C code is float: tests allow 1e-4 relative).
Deterministic (fixed seeds).
"""
import os
import sys

import numpy as np
import torch
import torch.nn as nn
from torch.nn.utils.rnn import pack_padded_sequence

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import convert_evaluator  # noqa: E402
import make_evaluator_vectors as mev  # noqa: E402

GRU_NAMES = ["weight_ih_l0", "weight_hh_l0", "bias_ih_l0", "bias_hh_l0",
             "weight_ih_l0_reverse", "weight_hh_l0_reverse", "bias_ih_l0_reverse", "bias_hh_l0_reverse"]


def bigru(out):
    torch.manual_seed(11)
    In, H, B, S = 5, 4, 3, 6
    lens = np.array([6, 3, 1])
    gru = nn.GRU(In, H, batch_first=True, bidirectional=True).double()
    x = torch.randn(B, S, In, dtype=torch.float64, requires_grad=True)
    h0 = torch.randn(2, H, dtype=torch.float64, requires_grad=True)
    dcat = torch.randn(B, 2 * H, dtype=torch.float64)
    packed = pack_padded_sequence(x, lens.tolist(), batch_first=True, enforce_sorted=False)
    _, last = gru(packed, h0.unsqueeze(1).repeat(1, B, 1).contiguous())
    cat = torch.cat([last[0], last[1]], dim=-1)
    (cat * dcat).sum().backward()
    t = [("x", x.detach().numpy()), ("lens", lens.astype(np.float32)), ("h0", h0.detach().numpy())]
    t += [("gru." + n, getattr(gru, n).detach().numpy()) for n in GRU_NAMES]
    t += [("dcat", dcat.numpy()), ("cat", cat.detach().numpy())]
    t += [("grad.x", x.grad.numpy()), ("grad.h0", h0.grad.numpy())]
    t += [("grad.gru." + n, getattr(gru, n).grad.numpy()) for n in GRU_NAMES]
    convert_evaluator.write_safetensors(os.path.join(out, "bigru.safetensors"),
                                        [(n, np.asarray(a, dtype=np.float32)) for n, a in t], {"format": "mola-vectors"})


def infonce(t, m, group, tau):
    d2 = ((t[:, None, :] - m[None, :, :]) ** 2).sum(-1)
    logits = -d2 / tau
    B = t.shape[0]
    g = torch.tensor(group)
    mask = (g[:, None] == g[None, :]) & ~torch.eye(B, dtype=torch.bool)
    logits = logits.masked_fill(mask, float("-inf"))
    target = torch.arange(B)
    ce = nn.functional.cross_entropy
    return 0.5 * (ce(logits, target) + ce(logits.t(), target))


def match(out):
    torch.manual_seed(12)
    rs = np.random.RandomState(12)
    P, Hm, L, H, W, POS, Ht, C = 9, 11, 7, 6, 5, 15, 8, 4
    T, NTOK, B, tau = 16, 7, 4, 0.7
    mov = mev.MovementConvEncoder(P, Hm, L).double()
    mot = mev.MotionEncoderBiGRUCo(L, H, C).double()
    txt = mev.TextEncoderBiGRUCo(W, POS, Ht, C).double()
    with torch.no_grad():
        for m in (mot, txt):
            m.output_net[1].weight.add_(0.2 * torch.randn_like(m.output_net[1].weight))
            m.output_net[1].bias.add_(0.2 * torch.randn_like(m.output_net[1].bias))
    for m in (mov, mot, txt):
        m.eval()
    lens = np.array([16, 13, 8, 4])
    cap = np.array([7, 4, 2, 5])
    group = [0, 1, 2, 1]
    motion = rs.standard_normal((B, T, P + 4))
    padded = motion.copy()
    for b, n in enumerate(lens):
        padded[b, n:] = 0
    wemb = torch.tensor(rs.standard_normal((B, NTOK, W)), requires_grad=True)
    onehot = torch.tensor(np.eye(POS)[rs.randint(0, POS, size=(B, NTOK))])
    memb = mot(mov(torch.from_numpy(padded[..., :P])), torch.from_numpy(lens // 4))
    temb = txt(wemb, onehot, torch.from_numpy(cap))
    loss = infonce(temb, memb, group, tau)
    loss.backward()
    tensors = []
    for prefix, mod in (("movement_encoder.", mov), ("motion_encoder.", mot), ("text_encoder.", txt)):
        for n, p in mod.state_dict(keep_vars=True).items():
            tensors.append((prefix + n, p))
    t = [(n, p.detach().numpy()) for n, p in tensors]
    t += [("input.motion", motion), ("input.motion_lens", lens), ("input.word_emb", wemb.detach().numpy()),
          ("input.pos_onehot", onehot.numpy()), ("input.cap_lens", cap), ("input.group", np.array(group)),
          ("input.tau", np.array([tau])), ("text_emb", temb.detach().numpy()), ("motion_emb", memb.detach().numpy()),
          ("loss", np.array([loss.item()])), ("grad.word_emb", wemb.grad.numpy())]
    t += [("grad." + n, p.grad.numpy()) for n, p in tensors]
    convert_evaluator.write_safetensors(os.path.join(out, "match.safetensors"),
                                        [(n, np.asarray(a, dtype=np.float32)) for n, a in t],
                                        {"format": "mola-evaluator", "max_motion_len": T, "max_tokens": NTOK,
                                         "unit_length": 4})
    print("match: loss %.6f" % loss.item())


def main(out):
    os.makedirs(out, exist_ok=True)
    bigru(out)
    match(out)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else
         os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "vectors", "ref", "gru"))
