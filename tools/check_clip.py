#!/usr/bin/python3
"""check_clip.py — the CLIP text side at the real size, and tools/convert_clip.py (doc/text.md).

  /usr/bin/python3 tools/check_clip.py [--mola build/mola] [--work DIR] [--official]

Prints "ok NAME" / "FAIL NAME: why" lines (tests/cli_clip.sh runs it when
torch is present):
  real_size         random weights at ViT-B/32's sizes (63.4 M text parameters,
                    CLIP's initialisation scales), saved as a plain state dict
                    with the vision tower and logit_scale beside them, converted;
                    `mola text-embed` on each caption below against the PyTorch
                    mirror (tools/clip_torch.py, float32 on the CPU as clip.load
                    gives): relative error max|c - ref| / max|ref| <= 1e-4, and
                    the token ids equal the Python tokenizer's;
  scripted          a small TextEncoder through torch.jit.script, in float16 (the
                    released archive's dtype), converted and compared the same way;
  refused_*         broken inputs: a missing, a misshaped, an integer and a NaN
                    tensor, a file that is no checkpoint, a missing file, a bad
                    merges file: exit 2, one line naming the problem, no output;
  official_generate (--official) an official-size random MoLA model
                    (tools/check_official.py's) with the real-size CLIP file:
                    `mola generate --clip C --text` runs and its DIR/text_emb.npy
                    is `mola text-embed`'s embedding.
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import clip_torch as C  # noqa: E402
import convert_clip as CC  # noqa: E402

TOL = 1e-4
CAPTIONS = ["a person walks forward then turns left.", "A MAN JUMPS 3 TIMES!", "someone's waving; they're happy",
            "caf\u00e9 &amp; cr\u00e8me, 2 people", "x",
            " ".join(["the person walks in a circle and then sits down"] * 12),
            "<|endoftext|> early end", "\u4e00\u4e2a\u4eba\u5411\u524d\u8d70 \U0001f3c3"]
failed = 0


def report(name, ok, why=""):
    global failed
    print(f"ok {name}" + (f" ({why})" if ok and why else "") if ok else f"FAIL {name}: {why}")
    failed += not ok


def rel_err(c, r):
    return float(np.abs(np.asarray(c, np.float64) - r).max() / max(np.abs(r).max(), 1e-30))


def run(*args):
    return subprocess.run([str(a) for a in args], capture_output=True, text=True)


def convert(src, out, *extra):
    return run(sys.executable, os.path.join(HERE, "convert_clip.py"), "--clip", src, "-o", out, *extra)


def compare(name, mola, work, clip_file, cfg, state, merges):
    """mola text-embed vs the mirror on every caption; tokens vs the Python tokenizer."""
    model = C.build(cfg, {k: v.float() for k, v in state.items()})
    tok = C.Tokenizer(merges[:cfg["vocab_size"] - 514])
    worst = 0.0
    for i, text in enumerate(CAPTIONS):
        e, t = os.path.join(work, f"{name}_e{i}.npy"), os.path.join(work, f"{name}_t{i}.npy")
        r = run(mola, "text-embed", "--clip", clip_file, "--text", text, "--tokens-out", t, "--out", e)
        if r.returncode:
            return report(name, False, f"text-embed: {r.stderr.strip()}")
        ids = tok.tokenize(text, cfg["context_length"])
        if np.load(t).tolist() != ids:
            return report(name, False, f"caption {i}: token ids differ from the Python tokenizer")
        with torch.no_grad():
            ref = model(torch.tensor([ids])).numpy()[0].astype(np.float64)
        err = rel_err(np.load(e), ref)
        worst = max(worst, err)
        if not err <= TOL:
            return report(name, False, f"caption {i}: relative error {err:.3g} > {TOL}")
    report(name, True, f"{len(CAPTIONS)} captions, worst relative error {worst:.3g}")


def check_real_size(mola, work, merges):
    cfg = C.OFFICIAL
    sd = C.random_state(cfg, seed=1)
    full = dict(sd)
    full["visual.proj"] = torch.randn(768, 512)  # the vision tower is dropped
    full["logit_scale"] = torch.tensor(4.6052)
    src, out = os.path.join(work, "plain.pt"), os.path.join(work, "clip.safetensors")
    torch.save(full, src)
    del full
    r = convert(src, out)
    os.remove(src)
    if r.returncode:
        report("real_size", False, f"convert_clip: {r.stderr.strip()}")
        return None
    n = sum(v.numel() for v in sd.values())
    print(f"# real size: {n / 1e6:.1f} M text parameters, file {os.path.getsize(out) / 2**20:.0f} MiB")
    compare("real_size", mola, work, out, cfg, sd, merges)
    return out


def check_scripted(mola, work, merges):
    cfg = dict(vocab_size=1000, context_length=77, width=64, heads=2, layers=3, embed_dim=48)
    sd = C.random_state(cfg, seed=2)
    m = C.build(cfg, sd).half()  # the released archive holds float16 weights
    try:
        sm = torch.jit.script(m)
    except Exception:  # scripting MultiheadAttention fails on some torch versions: trace instead
        sm = torch.jit.trace(m, torch.zeros(1, 77, dtype=torch.long), check_trace=False)
    src, out = os.path.join(work, "scripted.pt"), os.path.join(work, "scripted.safetensors")
    sm.save(src)
    half = {k: v.half() for k, v in sd.items()}
    r = convert(src, out, "--heads", "2")
    if r.returncode:
        return report("scripted", False, f"convert_clip: {r.stderr.strip()}")
    compare("scripted", mola, work, out, cfg, half, merges)


def check_refused(work):
    cfg = dict(vocab_size=600, context_length=77, width=64, heads=1, layers=2, embed_dim=32)
    base = C.random_state(cfg, seed=3)
    out = os.path.join(work, "refused.safetensors")

    def refused(name, src, needle, *extra):
        if os.path.exists(out):
            os.remove(out)
        r = convert(src, out, *extra)
        lines = r.stderr.strip().splitlines()
        ok = r.returncode == 2 and len(lines) == 1 and needle in lines[0] and not os.path.exists(out)
        ok = ok and not any(f.startswith("refused.safetensors.tmp") for f in os.listdir(work))
        report(f"refused_{name}", ok, f"exit {r.returncode}, stderr {r.stderr.strip()[:200]!r}")

    def saved(name, change):
        sd = dict(base)
        change(sd)
        p = os.path.join(work, f"{name}.pt")
        torch.save(sd, p)
        return p

    refused("missing", saved("missing", lambda sd: sd.pop("transformer.resblocks.1.mlp.c_fc.bias")),
            "missing tensor transformer.resblocks.1.mlp.c_fc.bias")
    refused("misshaped", saved("misshaped", lambda sd: sd.__setitem__(
        "transformer.resblocks.0.attn.out_proj.weight", torch.zeros(64, 63))),
        "tensor transformer.resblocks.0.attn.out_proj.weight has shape (64, 63), expected (64, 64)")
    refused("integer", saved("integer", lambda sd: sd.__setitem__("ln_final.bias", torch.zeros(64, dtype=torch.int32))),
            "tensor ln_final.bias is not a float tensor")
    nan = torch.zeros(64)
    nan[5] = float("nan")
    refused("nan", saved("nan", lambda sd: sd.__setitem__("ln_final.weight", nan)), "ln_final.weight holds NaN or Inf")
    junk = os.path.join(work, "junk.pt")
    with open(junk, "wb") as f:
        f.write(b"not a checkpoint at all" * 10)
    refused("junk", junk, "neither a TorchScript archive nor a torch state dict")
    refused("no_file", os.path.join(work, "absent.pt"), "absent.pt: no such file")
    good = saved("good", lambda sd: None)
    short, badline = os.path.join(work, "short_bpe.txt"), os.path.join(work, "badline_bpe.txt")
    with open(short, "w") as f:
        f.write("#version\na b\n")
    with open(badline, "w") as f:
        f.write("#version\n" + "a b c\n" * 90)
    refused("bad_merges", good, "short_bpe.txt: 2 merge lines, the vocabulary needs 86", "--bpe", short)
    refused("bad_merges_line", good, "badline_bpe.txt: merge line 1 is not two symbols", "--bpe", badline)


def check_official(mola, work, clip_file):
    import check_official as O  # noqa: E402  (needs tools/make_ref_vectors.py's helpers)
    g = torch.Generator().manual_seed(22)
    model, _, _ = O.build_models("t2m", work, g)
    out, emb = os.path.join(work, "gen"), os.path.join(work, "official_emb.npy")
    text = "a person walks forward then turns left"
    r = run(mola, "--quiet", "generate", "--model", model, "--clip", clip_file, "--text", text, "--steps", "3",
            "--seed", "1", "--out", out)
    if r.returncode:
        return report("official_generate", False, r.stderr.strip())
    r2 = run(mola, "text-embed", "--clip", clip_file, "--text", text, "--out", emb)
    joints = np.load(os.path.join(out, "joints.npy"))
    ok = r2.returncode == 0 and np.array_equal(np.load(os.path.join(out, "text_emb.npy")), np.load(emb))
    report("official_generate", ok and joints.ndim == 3 and np.isfinite(joints).all(),
           f"{joints.shape[0]} frames, text_emb.npy = text-embed's")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--mola", default="build/mola")
    ap.add_argument("--work")
    ap.add_argument("--bpe", default=CC.DEFAULT_BPE)
    ap.add_argument("--official", action="store_true")
    a = ap.parse_args()
    torch.set_num_threads(2)
    work = a.work or tempfile.mkdtemp(prefix="mola_check_clip.")
    os.makedirs(work, exist_ok=True)
    try:
        merges = C.read_merges(a.bpe)
        check_refused(work)
        check_scripted(a.mola, work, merges)
        clip_file = check_real_size(a.mola, work, merges)
        if a.official and clip_file:
            check_official(a.mola, work, clip_file)
    finally:
        if not a.work:
            shutil.rmtree(work, ignore_errors=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
