#!/usr/bin/python3
"""make_evaluator_vectors.py — PyTorch oracle data for ref/text/evaluator.c.

    /usr/bin/python3 tools/make_evaluator_vectors.py [OUT_DIR]   (default vectors/ref/evaluator)

Builds a small random T2M evaluator from PyTorch modules with the official
attribute names (the architecture of text-to-motion networks/modules.py:
MovementConvEncoder, MotionEncoderBiGRUCo, TextEncoderBiGRUCo, written here
from doc/model.md "Evaluator networks"), saves it as a finest.tar-like checkpoint plus GloVe-format
word vectors in a temporary directory, converts both with
tools/convert_evaluator.py's own code path, and records inputs and outputs:

  evaluator.safetensors  the converted small evaluator (config in config.npy)
  config.npy     int64 [dim_pose, movement_hidden, movement_latent, motion_hidden, word_dim,
                        pos_dim, text_hidden, coemb, max_motion_len, max_tokens, vocab]
  motion.npy     (5, 40, dim_pose + 4) float32 normalised motions (4 extra "foot contact"
                 channels the evaluator drops); motion_lens.npy int32 (5,)
  movement.npy   (5, 10, movement_latent) movement encoder output of the zero-padded motions
  motion_emb.npy (5, coemb) motion encoder output (lengths // 4 GRU steps)
  word_ids.npy, pos_ids.npy int32 (4, 8); cap_lens.npy int32 (4,)
  word_emb.npy   (4, 8, word_dim), pos_onehot.npy (4, 8, 15) float32 (the same tokens)
  text_emb.npy   (4, coemb) text encoder output
  param_count.npy int64 [official HumanML3D, official KIT] parameter counts of the
                 full-size modules (word vectors excluded)
Deterministic (fixed seeds): re-running gives identical files.
"""
import os
import pickle
import sys
import tempfile

import numpy as np
import torch
import torch.nn as nn
from torch.nn.utils.rnn import pack_padded_sequence

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import convert_evaluator  # noqa: E402


class MovementConvEncoder(nn.Module):
    def __init__(self, input_size, hidden_size, output_size):
        super().__init__()
        self.main = nn.Sequential(
            nn.Conv1d(input_size, hidden_size, 4, 2, 1), nn.Dropout(0.2), nn.LeakyReLU(0.2),
            nn.Conv1d(hidden_size, output_size, 4, 2, 1), nn.Dropout(0.2), nn.LeakyReLU(0.2))
        self.out_net = nn.Linear(output_size, output_size)

    def forward(self, x):  # x (B, T, C) -> (B, T/4, output_size)
        return self.out_net(self.main(x.permute(0, 2, 1)).permute(0, 2, 1))


class BiGRUCo(nn.Module):
    """The shared shape of MotionEncoderBiGRUCo and TextEncoderBiGRUCo after their input layers."""

    def __init__(self, hidden_size, output_size):
        super().__init__()
        self.gru = nn.GRU(hidden_size, hidden_size, batch_first=True, bidirectional=True)
        self.output_net = nn.Sequential(nn.Linear(hidden_size * 2, hidden_size), nn.LayerNorm(hidden_size),
                                        nn.LeakyReLU(0.2), nn.Linear(hidden_size, output_size))
        self.hidden = nn.Parameter(torch.randn((2, 1, hidden_size)))

    def encode(self, embs, lens):
        hidden = self.hidden.repeat(1, embs.shape[0], 1)
        packed = pack_padded_sequence(embs, lens.tolist(), batch_first=True, enforce_sorted=False)
        _, last = self.gru(packed, hidden)
        return self.output_net(torch.cat([last[0], last[1]], dim=-1))


class MotionEncoderBiGRUCo(BiGRUCo):
    def __init__(self, input_size, hidden_size, output_size):
        super().__init__(hidden_size, output_size)
        self.input_emb = nn.Linear(input_size, hidden_size)

    def forward(self, movements, steps):
        return self.encode(self.input_emb(movements), steps)


class TextEncoderBiGRUCo(BiGRUCo):
    def __init__(self, word_size, pos_size, hidden_size, output_size):
        super().__init__(hidden_size, output_size)
        self.pos_emb = nn.Linear(pos_size, word_size)
        self.input_emb = nn.Linear(word_size, hidden_size)

    def forward(self, word_embs, pos_onehot, cap_lens):
        return self.encode(self.input_emb(word_embs + self.pos_emb(pos_onehot)), cap_lens)


def count(*mods):
    return sum(p.numel() for m in mods for p in m.parameters())


def main(out):
    os.makedirs(out, exist_ok=True)
    torch.manual_seed(5)
    rs = np.random.RandomState(5)
    # small sizes: every one distinct so a transposed or swapped tensor cannot pass
    P, Hm, L, H, W, POS, Ht, C = 12, 16, 14, 24, 10, 15, 20, 8
    T, NTOK, V = 40, 8, 30
    mov = MovementConvEncoder(P, Hm, L)
    mot = MotionEncoderBiGRUCo(L, H, C)
    txt = TextEncoderBiGRUCo(W, POS, Ht, C)
    with torch.no_grad():  # LayerNorm away from its identity initialisation
        for m in (mot, txt):
            m.output_net[1].weight.add_(0.2 * torch.randn_like(m.output_net[1].weight))
            m.output_net[1].bias.add_(0.2 * torch.randn_like(m.output_net[1].bias))
    for m in (mov, mot, txt):
        m.eval()

    # checkpoint + GloVe files as the official release lays them out, then the converter
    words = ["w%02d" % i for i in range(V)]
    rows = rs.permutation(V)  # the words' rows in our_vab_data.npy are not in list order
    data = np.zeros((V, W), dtype=np.float32)
    data[rows] = rs.standard_normal((V, W)).astype(np.float32)
    with tempfile.TemporaryDirectory() as tmp:
        torch.save({"text_encoder": txt.state_dict(), "motion_encoder": mot.state_dict(),
                    "movement_encoder": mov.state_dict(), "epoch": 0}, os.path.join(tmp, "finest.tar"))
        np.save(os.path.join(tmp, "our_vab_data.npy"), data)
        with open(os.path.join(tmp, "our_vab_words.pkl"), "wb") as f:
            pickle.dump(words, f)
        with open(os.path.join(tmp, "our_vab_idx.pkl"), "wb") as f:
            pickle.dump({w: int(rows[i]) for i, w in enumerate(words)}, f)
        convert_evaluator.main(["--checkpoint", os.path.join(tmp, "finest.tar"), "--glove", tmp,
                                "--out", os.path.join(out, "evaluator.safetensors"),
                                "--max-motion-len", str(T), "--max-tokens", str(NTOK)])
    table = data[rows]  # row i = vector of words[i]
    np.save(os.path.join(out, "config.npy"), np.array([P, Hm, L, H, W, POS, Ht, C, T, NTOK, V], dtype=np.int64))

    # motions: full length, odd lengths, the shortest (one GRU step)
    lens = np.array([40, 37, 16, 4, 23], dtype=np.int32)
    motion = rs.standard_normal((5, T, P + 4)).astype(np.float32)
    padded = motion.copy()
    for b, n in enumerate(lens):
        padded[b, n:] = 0  # the official loader's zero padding beyond each length
    with torch.no_grad():
        movement = mov(torch.from_numpy(padded[..., :P]))
        memb = mot(movement, torch.from_numpy(lens // 4))
    np.save(os.path.join(out, "motion.npy"), motion)
    np.save(os.path.join(out, "motion_lens.npy"), lens)
    np.save(os.path.join(out, "movement.npy"), movement.numpy())
    np.save(os.path.join(out, "motion_emb.npy"), memb.numpy())

    # texts: sos ... eos padded; lengths full, middle, 2 and 1
    cap = np.array([8, 5, 2, 1], dtype=np.int32)
    ids = rs.randint(0, V, size=(4, NTOK)).astype(np.int32)
    pos = rs.randint(0, POS, size=(4, NTOK)).astype(np.int32)
    wemb = table[ids].astype(np.float32)
    onehot = np.eye(POS, dtype=np.float32)[pos]
    with torch.no_grad():
        temb = txt(torch.from_numpy(wemb), torch.from_numpy(onehot), torch.from_numpy(cap.astype(np.int64)))
    for name, a in (("word_ids", ids), ("pos_ids", pos), ("cap_lens", cap), ("word_emb", wemb),
                    ("pos_onehot", onehot), ("text_emb", temb.numpy())):
        np.save(os.path.join(out, name + ".npy"), a)

    counts = []
    for dim_pose in (259, 247):
        counts.append(count(MovementConvEncoder(dim_pose, 512, 512), MotionEncoderBiGRUCo(512, 1024, 512),
                            TextEncoderBiGRUCo(300, 15, 512, 512)))
    np.save(os.path.join(out, "param_count.npy"), np.array(counts, dtype=np.int64))
    print("official evaluator parameters: %d (HumanML3D), %d (KIT)" % tuple(counts))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else
         os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "vectors", "ref", "evaluator"))
