#!/usr/bin/python3
"""clip_torch.py — the oracle of the C CLIP text side (ref/text/clip.c, ref/text/clip_tokenizer.c).

Written from the facts in doc/text.md, "CLIP text encoder" (OpenAI's
clip/model.py, clip/simple_tokenizer.py, clip/clip.py), not copied:

  tokenize(texts, merges)   clip.tokenize(texts, truncate=True) without ftfy:
                            html.unescape twice, strip, \\s+ -> ' ', strip,
                            lower, the `regex` split pattern, bytes_to_unicode,
                            BPE by merge rank, the 77-token framing;
  TextEncoder(cfg)          encode_text as a torch module with the released
                            state-dict names (nn.MultiheadAttention, causal
                            -inf mask, QuickGELU, ln_final, argmax row @
                            text_projection);
  random_state(cfg, seed)   weights at CLIP's initialisation scales.

Needs Debian's python3-torch, python3-numpy and python3-regex (tools/deps.sh python).

  /usr/bin/python3 tools/clip_torch.py --bpe models/clip/bpe_simple_vocab_16e6.txt.gz --text "a person walks"
"""
import argparse
import gzip
import html
import sys

import regex
import torch
from torch import nn

# ViT-B/32's text side (doc/text.md)
OFFICIAL = dict(vocab_size=49408, context_length=77, width=512, heads=8, layers=12, embed_dim=512)

PATTERN = regex.compile(
    r"""<\|startoftext\|>|<\|endoftext\|>|'s|'t|'re|'ve|'m|'ll|'d|[\p{L}]+|[\p{N}]|[^\s\p{L}\p{N}]+""",
    regex.IGNORECASE)


# ---- tokenizer ---------------------------------------------------------------

def bytes_to_unicode():
    """byte -> printable character: 33-126, 161-172, 174-255 to themselves, the other 68 to 256, 257, ..."""
    kept = list(range(33, 127)) + list(range(161, 173)) + list(range(174, 256))
    table = {b: chr(b) for b in kept}
    extra = 0
    for b in range(256):
        if b not in table:
            table[b] = chr(256 + extra)
            extra += 1
    order = kept + [b for b in range(256) if b not in kept]
    return table, order


def read_merges(path, n=None):
    """Lines 1 .. n of the released merges file (.txt.gz or plain text); n defaults to 48894."""
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rb") as f:
        lines = f.read().decode("utf-8").split("\n")
    n = 49152 - 256 - 2 if n is None else n
    return lines[1:1 + n]


class Tokenizer:
    def __init__(self, merge_lines):
        self.byte_sym, order = bytes_to_unicode()
        merges = [tuple(m.split()) for m in merge_lines]
        vocab = [self.byte_sym[b] for b in order]
        vocab += [v + "</w>" for v in vocab]
        vocab += ["".join(m) for m in merges]
        vocab += ["<|startoftext|>", "<|endoftext|>"]
        self.ids = {s: i for i, s in enumerate(vocab)}
        self.rank = {m: r for r, m in enumerate(merges)}
        self.sot, self.eot = self.ids["<|startoftext|>"], self.ids["<|endoftext|>"]

    @staticmethod
    def clean(text):
        text = html.unescape(html.unescape(text)).strip()  # ftfy.fix_text is not reproduced
        return regex.sub(r"\s+", " ", text).strip().lower()

    def bpe(self, token):
        if token in ("<|startoftext|>", "<|endoftext|>"):
            return [token]
        word = list(token[:-1]) + [token[-1] + "</w>"]
        while len(word) > 1:
            pairs = [(word[i], word[i + 1]) for i in range(len(word) - 1)]
            best = min(pairs, key=lambda p: self.rank.get(p, float("inf")))
            if best not in self.rank:
                break
            out, i = [], 0
            while i < len(word):  # every occurrence, left to right
                if i + 1 < len(word) and (word[i], word[i + 1]) == best:
                    out.append(word[i] + word[i + 1])
                    i += 2
                else:
                    out.append(word[i])
                    i += 1
            word = out
        return word

    def encode(self, text):
        ids = []
        for piece in PATTERN.findall(self.clean(text)):
            sym = "".join(self.byte_sym[b] for b in piece.encode("utf-8"))
            ids += [self.ids[s] for s in self.bpe(sym)]
        return ids

    def tokenize(self, text, context=77):
        t = [self.sot] + self.encode(text) + [self.eot]
        if len(t) > context:  # truncate=True
            t = t[:context]
            t[-1] = self.eot
        return t + [0] * (context - len(t))


# ---- the text transformer ----------------------------------------------------

class QuickGELU(nn.Module):
    def forward(self, x):
        return x * torch.sigmoid(1.702 * x)


class Block(nn.Module):
    def __init__(self, w, heads):
        super().__init__()
        self.attn = nn.MultiheadAttention(w, heads)
        self.ln_1 = nn.LayerNorm(w)
        self.mlp = nn.Sequential()
        self.mlp.add_module("c_fc", nn.Linear(w, 4 * w))
        self.mlp.add_module("gelu", QuickGELU())
        self.mlp.add_module("c_proj", nn.Linear(4 * w, w))
        self.ln_2 = nn.LayerNorm(w)

    def forward(self, x, mask):  # x (L, N, D), the layout of nn.MultiheadAttention
        h = self.ln_1(x)
        x = x + self.attn(h, h, h, need_weights=False, attn_mask=mask)[0]
        return x + self.mlp(self.ln_2(x))


class Transformer(nn.Module):
    def __init__(self, w, layers, heads):
        super().__init__()
        self.resblocks = nn.ModuleList([Block(w, heads) for _ in range(layers)])


class TextEncoder(nn.Module):
    """encode_text with the released names: token_embedding, positional_embedding,
    transformer.resblocks.i.*, ln_final, text_projection."""

    def __init__(self, cfg):
        super().__init__()
        w, c = cfg["width"], cfg["context_length"]
        self.cfg = dict(cfg)
        self.token_embedding = nn.Embedding(cfg["vocab_size"], w)
        self.positional_embedding = nn.Parameter(torch.empty(c, w))
        self.transformer = Transformer(w, cfg["layers"], cfg["heads"])
        self.ln_final = nn.LayerNorm(w)
        self.text_projection = nn.Parameter(torch.empty(w, cfg["embed_dim"]))
        mask = torch.full((c, c), float("-inf")).triu_(1)  # j > i masked
        self.register_buffer("mask", mask, persistent=False)

    def forward(self, ids):  # ids (B, context) int
        x = self.token_embedding(ids) + self.positional_embedding
        x = x.permute(1, 0, 2)
        for b in self.transformer.resblocks:
            x = b(x, self.mask)
        x = self.ln_final(x.permute(1, 0, 2))
        return x[torch.arange(x.shape[0]), ids.argmax(dim=-1)] @ self.text_projection


def random_state(cfg, seed=0):
    """A state dict at CLIP's initialisation scales (initialize_parameters of clip/model.py)."""
    g = torch.Generator().manual_seed(seed)
    m = TextEncoder(cfg)
    w, L = cfg["width"], cfg["layers"]
    proj_std, attn_std, fc_std = (w ** -0.5) * ((2 * L) ** -0.5), w ** -0.5, (2 * w) ** -0.5
    sd = {}
    for k, v in m.state_dict().items():
        if k.endswith("ln_1.weight") or k.endswith("ln_2.weight") or k == "ln_final.weight":
            t = 1 + 0.1 * torch.randn(v.shape, generator=g)  # not exactly 1: the gains matter
        elif k.endswith("bias"):
            t = 0.02 * torch.randn(v.shape, generator=g)
        elif k == "token_embedding.weight":
            t = 0.02 * torch.randn(v.shape, generator=g)
        elif k == "positional_embedding":
            t = 0.01 * torch.randn(v.shape, generator=g)
        elif k.endswith("in_proj_weight"):
            t = attn_std * torch.randn(v.shape, generator=g)
        elif k.endswith("out_proj.weight") or k.endswith("c_proj.weight"):
            t = proj_std * torch.randn(v.shape, generator=g)
        elif k.endswith("c_fc.weight"):
            t = fc_std * torch.randn(v.shape, generator=g)
        elif k == "text_projection":
            t = (w ** -0.5) * torch.randn(v.shape, generator=g)
        else:
            raise KeyError(k)
        sd[k] = t.float()
    return sd


def build(cfg, state):
    m = TextEncoder(cfg)
    m.load_state_dict(state)
    return m.eval()


def main():
    ap = argparse.ArgumentParser(description="tokenize captions the way clip.tokenize does (without ftfy)")
    ap.add_argument("--bpe", required=True)
    ap.add_argument("--text", action="append", required=True)
    a = ap.parse_args()
    tok = Tokenizer(read_merges(a.bpe))
    for t in a.text:
        print(" ".join(str(i) for i in tok.tokenize(t)))


if __name__ == "__main__":
    sys.exit(main())
