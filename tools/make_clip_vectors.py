#!/usr/bin/python3
"""make_clip_vectors.py — golden vectors of the CLIP text side (vectors/ref/clip/, doc/text.md).

  /usr/bin/python3 tools/make_clip_vectors.py [--bpe models/clip/bpe_simple_vocab_16e6.txt.gz] [--out vectors/ref/clip]

Writes
  tokenizer.safetensors   the real merges only (tools/convert_clip.py --tokenizer-only)
  captions.npy            uint8: the test captions, UTF-8, each ended by a NUL byte
  tokens.npy              (N, 77) int32: tools/clip_torch.py Tokenizer.tokenize of each
  small.safetensors       a small random text encoder (width 32, 4 heads, 2 layers,
                          embed 128 (the small MoLA model's dit_dim), context 77, vocabulary 1000 = the first 486 merges)
  small_captions.npy, small_tokens.npy (K, 77), small_emb.npy (K, 128)
                          a few captions through the small model: its tokenizer and the
                          PyTorch mirror's encode_text (float64 weights-as-float32 forward)

The captions are a fixed list (punctuation, digits, case, accents and other
scripts, apostrophes, whitespace runs, HTML entities, special tokens, long
captions) plus a seeded random mix of those ingredients: a few hundred in all.
"""
import argparse
import os
import random
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import clip_torch as C  # noqa: E402
import convert_clip as CC  # noqa: E402

FIXED = [
    "a person walks forward then turns left.",
    "A PERSON WALKS FORWARD, THEN TURNS LEFT!",
    "a man jumps 3 times, then runs 10.5 metres in 2024; 1st, 2nd & 3rd.",
    "someone waves with the right hand... twice?!",
    "it's a person who doesn't stop; they're walking, we've seen, I'm sure, he'll go, she'd run.",
    "IT'S DON'T THEY'RE WE'VE I'M HE'LL SHE'D",
    "rock'n'roll 'quoted' ''double'' 'S 'T 'RE 'x '' '",
    "it\u2019s a \u201ccurly\u201d quote",
    "caf\u00e9 na\u00efve \u00c5ngstr\u00f6m stra\u00dfe \u00fcber se\u00f1or fa\u00e7ade cr\u00e8me br\u00fbl\u00e9e",
    "\u039f\u0394\u039f\u03a3 \u03a3\u039f\u03a6\u0399\u0391\u03a3 \u03a3 a\u03a3 \u03a3a a\u03a3. \u03a3\u0345",
    "\u0130stanbul \u0130I KELVIN \u212a \u1e9e \u017ft \u017fs it'\u017f",
    "\u0447\u0435\u043b\u043e\u0432\u0435\u043a \u0438\u0434\u0451\u0442 \u0432\u043f\u0435\u0440\u0451\u0434",
    "\u4e00\u4e2a\u4eba\u5411\u524d\u8d70 \u3072\u3068\u304c\u6b69\u304f \uc0ac\ub78c\uc774 \uac77\ub294\ub2e4",
    "\u0634\u062e\u0635 \u064a\u0645\u0634\u064a \u05d0\u05d3\u05dd \u05d4\u05d5\u05dc\u05da \u0935\u094d\u092f\u0915\u094d\u0924\u093f",
    "emoji \U0001f3c3\u200d\u2642\ufe0f \U0001f600 \u2764 \u00bd \u2167 \u0663 \u00b2 \U0001d7d8",
    "   leading and trailing   ",
    "tabs\tand\nnewlines\r\nand\u00a0nbsp\u3000ideographic\u2003em\u0085nel",
    "control \x1c\x1d\x1e\x1f chars \x01 \x7f \x1b[31m",
    "&amp; &lt; &gt; &quot; &#39; &#x27; &amp;amp; &amp;amp;amp; &nbsp;x",
    "&eacute;t&eacute; &copy 2020 &notit; &not &notin; &ampx &am &#128512; &#x1F600;",
    "&#0; &#13; &#128; &#x81; &#150; &#55296; &#x110000; &#99999999999; &#x; &#; &#1 &#X41; &#65",
    "&unknown; & ; && &;; &a; &lt&gt &LT; &AMP &#x41&#x42; &;amp",
    "&" + "a" * 40 + "; &thisnameiswaytoolongtobeanentityreallylong;",
    "<|startoftext|> <|endoftext|> x<|endoftext|>y !<|endoftext|> <|ENDOFTEXT|> <|\u017ftartoftext|>",
    "a" * 300,
    "supercalifragilisticexpialidocious antidisestablishmentarianism",
    "",
    "   ",
    "&nbsp;",
    "x",
    "1",
    "'",
    "\u0301\u0301 combining first",
    "i\u0307 dotted",
]

WORDS = ("a person walks forward then turns left the man jumps up and down runs in a circle waves his "
         "right hand sits on chair stands squats kicks throws ball slowly quickly backwards sideways").split()
SPICE = ["'s", "'t", "'re", "'ve", "'m", "'ll", "'d", "n't", ",", ".", "!", "?", "...", ";", ":", "-", "--",
         "(", ")", "\"", "'", "/", "&amp;", "&lt;", "&quot;", "&#39;", "&eacute;", "&nbsp;", "&copy",
         "3", "42", "1.5", "2nd", "90\u00b0", "\u00e9", "\u00fc", "\u00df", "\u00c9", "\u00d1", "\u03a3",
         "\u0416", "\u4eba", "\u00bd", "\u2019", "\u201c", "\u2026", "\u2014", "\U0001f600", "  ", "\t",
         "\u00a0", "\n", "CAPS", "MiXeD", "O'Neil", "rock'n'roll", "e-mail", "x2", "#1", "@home", "$5",
         "100%", "<b>", "</w>", "_"]


def random_caption(rng):
    n = rng.randint(1, 30)
    parts = []
    for _ in range(n):
        r = rng.random()
        if r < 0.6:
            w = rng.choice(WORDS)
            if rng.random() < 0.15:
                w = w.upper() if rng.random() < 0.5 else w.capitalize()
            parts.append(w)
        else:
            parts.append(rng.choice(SPICE))
        parts.append(rng.choice([" ", " ", " ", "", "  "]))
    return "".join(parts)


def long_captions(rng, k):
    out = []
    for i in range(k):
        n = rng.randint(60, 120)
        out.append(" ".join(rng.choice(WORDS) for _ in range(n)) + ("." if i % 2 else ""))
    return out


def pack(captions):
    return np.frombuffer(b"".join(c.encode("utf-8") + b"\0" for c in captions), dtype=np.uint8)


def fuzz_seeds(root, bpe):
    """A tiny CLIP file (width 8, 2 heads, 1 layer, 10 merges, context 8) and a few framed captions."""
    d = os.path.join(root, "clip_file")
    os.makedirs(d, exist_ok=True)
    cfg = dict(vocab_size=524, context_length=8, width=8, heads=2, layers=1, embed_dim=4)
    CC.convert_state(C.random_state(cfg, seed=9), "random", os.path.join(d, "tiny.safetensors"), bpe, heads=2)
    d = os.path.join(root, "clip_tokenizer")
    os.makedirs(d, exist_ok=True)
    for i, text in enumerate(FIXED[:12]):
        with open(os.path.join(d, f"caption{i}"), "wb") as f:
            f.write(b"\0" + text.encode("utf-8"))
    with open(os.path.join(d, "merges"), "wb") as f:
        f.write(b"\1" + "\n".join(C.read_merges(bpe, 40)).encode("utf-8") + b"\n")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bpe", default=CC.DEFAULT_BPE)
    ap.add_argument("--out", default="vectors/ref/clip")
    ap.add_argument("--fuzz-seeds", metavar="DIR", help="also write the seeds of tests/fuzz/fuzz_clip_*.c under DIR "
                    "(tests/fuzz/corpus)")
    a = ap.parse_args()
    if a.fuzz_seeds:
        fuzz_seeds(a.fuzz_seeds, a.bpe)
    os.makedirs(a.out, exist_ok=True)
    rng = random.Random(22)
    caps = FIXED + [random_caption(rng) for _ in range(300)] + long_captions(rng, 12)
    for c in caps:
        if "\0" in c:
            raise SystemExit("a caption holds NUL, the separator")
    merges = C.read_merges(a.bpe)
    tok = C.Tokenizer(merges)
    ids = np.array([tok.tokenize(c) for c in caps], dtype=np.int32)
    CC.convert_tokenizer(os.path.join(a.out, "tokenizer.safetensors"), a.bpe)
    np.save(os.path.join(a.out, "captions.npy"), pack(caps))
    np.save(os.path.join(a.out, "tokens.npy"), ids)
    # the small model: its tokenizer is the first 486 merges
    cfg = dict(vocab_size=1000, context_length=77, width=32, heads=4, layers=2, embed_dim=128)  # 128: the dit_dim of vectors/ref/small
    sd = C.random_state(cfg, seed=5)
    CC.convert_state(sd, "random", os.path.join(a.out, "small.safetensors"), a.bpe, heads=cfg["heads"])
    small_tok = C.Tokenizer(merges[:cfg["vocab_size"] - 514])
    small_caps = ["a person walks forward then turns left.", "x", "it's CAF\u00c9 &amp; 3 jumps!",
                  " ".join(rng.choice(WORDS) for _ in range(90)), "<|endoftext|> then more words"]
    sids = torch.tensor([small_tok.tokenize(c) for c in small_caps], dtype=torch.long)
    m = C.build(cfg, sd).double()
    with torch.no_grad():
        emb = m(sids).float().numpy()
    np.save(os.path.join(a.out, "small_captions.npy"), pack(small_caps))
    np.save(os.path.join(a.out, "small_tokens.npy"), sids.numpy().astype(np.int32))
    np.save(os.path.join(a.out, "small_emb.npy"), emb)
    print(f"{a.out}: {len(caps)} captions ({int((ids[:, -1] != 0).sum())} cut at 77 tokens), "
          f"{len(small_caps)} small-model embeddings")


if __name__ == "__main__":
    main()
