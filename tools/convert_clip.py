#!/usr/bin/python3
"""convert_clip.py — CLIP ViT-B/32 (text side) -> one safetensors file for ref/text/clip.c.

  /usr/bin/python3 tools/convert_clip.py --clip ViT-B-32.pt -o clip.safetensors
        [--bpe models/clip/bpe_simple_vocab_16e6.txt.gz] [--heads H]
  /usr/bin/python3 tools/convert_clip.py --tokenizer-only -o tokenizer.safetensors

--clip takes the released TorchScript archive (torch.jit.load(f).state_dict())
or a plain state dict saved with torch.save (a dict of tensors, or a dict
holding one under "state_dict").  The text side is kept under its own names
(doc/text.md, "CLIP text encoder"), converted to float32 as clip.load does on
the CPU; the vision tower (visual.*) and logit_scale are dropped.  A missing
or misshaped text tensor, a non-float or non-finite one, is refused by name
(one line on stderr, exit 2, no output).

The file:
  tensors      token_embedding.weight (V, W), positional_embedding (C, W),
               transformer.resblocks.{i}.* (the released names), ln_final.*,
               text_projection (W, E): F32;
               tokenizer.bpe_merges (U8, 1-D): the UTF-8 text of the V - 514 merge
               lines used by the tokenizer (lines 1 .. V - 514 of --bpe, each
               "a b\\n"), last in the data section;
  __metadata__ format "clip-text"; clip_config {"vocab_size", "context_length",
               "width", "heads", "layers", "embed_dim"} (JSON); bpe_sha256 (of
               the merges text stored).
The config comes from the shapes (heads = width / 64, CLIP's rule, unless --heads).
"""
import argparse
import hashlib
import json
import os
import struct
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import clip_torch as C  # noqa: E402

DEFAULT_BPE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "models", "clip",
                           "bpe_simple_vocab_16e6.txt.gz")
BLOCK = [("ln_1.weight", "W"), ("ln_1.bias", "W"), ("attn.in_proj_weight", "3W,W"), ("attn.in_proj_bias", "3W"),
         ("attn.out_proj.weight", "W,W"), ("attn.out_proj.bias", "W"), ("ln_2.weight", "W"), ("ln_2.bias", "W"),
         ("mlp.c_fc.weight", "4W,W"), ("mlp.c_fc.bias", "4W"), ("mlp.c_proj.weight", "W,4W"),
         ("mlp.c_proj.bias", "W")]


class ConvertError(Exception):
    pass


def load_state(path):
    if not os.path.exists(path):
        raise ConvertError(f"{path}: no such file")
    try:  # the released archive is TorchScript
        return torch.jit.load(path, map_location="cpu").state_dict()
    except Exception:
        pass
    try:
        obj = torch.load(path, map_location="cpu")
    except Exception as e:
        raise ConvertError(f"{path}: neither a TorchScript archive nor a torch state dict ({type(e).__name__})")
    if isinstance(obj, dict) and isinstance(obj.get("state_dict"), dict):
        obj = obj["state_dict"]
    if isinstance(obj, torch.nn.Module):
        obj = obj.state_dict()
    if not isinstance(obj, dict):
        raise ConvertError(f"{path}: not a state dict")
    return obj


def expected(cfg):
    W, V, Cn, E = cfg["width"], cfg["vocab_size"], cfg["context_length"], cfg["embed_dim"]
    dims = {"W": W, "3W": 3 * W, "4W": 4 * W}
    want = [("token_embedding.weight", (V, W)), ("positional_embedding", (Cn, W))]
    for i in range(cfg["layers"]):
        for name, shape in BLOCK:
            want.append((f"transformer.resblocks.{i}.{name}", tuple(dims[d] for d in shape.split(","))))
    want += [("ln_final.weight", (W,)), ("ln_final.bias", (W,)), ("text_projection", (W, E))]
    return want


def tensor(sd, name, path):
    if name not in sd:
        raise ConvertError(f"{path}: missing tensor {name}")
    t = sd[name]
    if not isinstance(t, torch.Tensor) or not t.is_floating_point():
        raise ConvertError(f"{path}: tensor {name} is not a float tensor")
    return t


def infer_config(sd, path, heads):
    tok = tensor(sd, "token_embedding.weight", path)
    pos = tensor(sd, "positional_embedding", path)
    proj = tensor(sd, "text_projection", path)
    if tok.dim() != 2 or pos.dim() != 2 or proj.dim() != 2:
        raise ConvertError(f"{path}: token_embedding.weight, positional_embedding and text_projection must be 2-D")
    layers = 0
    while f"transformer.resblocks.{layers}.attn.in_proj_weight" in sd:
        layers += 1
    if layers == 0:
        raise ConvertError(f"{path}: missing tensor transformer.resblocks.0.attn.in_proj_weight")
    W = tok.shape[1]
    heads = heads or max(W // 64, 1)
    if W % heads:
        raise ConvertError(f"{path}: width {W} is not a multiple of {heads} heads")
    return dict(vocab_size=tok.shape[0], context_length=pos.shape[0], width=W, heads=heads, layers=layers,
                embed_dim=proj.shape[1])


def merges_text(bpe, n):
    try:
        lines = C.read_merges(bpe, n)
    except FileNotFoundError:
        raise ConvertError(f"{bpe}: no such file")
    except Exception as e:
        raise ConvertError(f"{bpe}: not a readable merges file ({type(e).__name__})")
    if len(lines) < n:
        raise ConvertError(f"{bpe}: {len(lines)} merge lines, the vocabulary needs {n}")
    for i, l in enumerate(lines):
        if len(l.split(" ")) != 2 or len(l.split()) != 2:
            raise ConvertError(f"{bpe}: merge line {i + 1} is not two symbols separated by one space")
    return ("\n".join(lines) + "\n").encode("utf-8")


def write_safetensors(path, tensors, metadata):
    """tensors: list of (name, numpy array of float32 or uint8). Header padded to 8 bytes; atomic."""
    header, off = {}, 0
    for name, a in tensors:
        dt = {np.dtype(np.float32): "F32", np.dtype(np.uint8): "U8"}[a.dtype]
        header[name] = {"dtype": dt, "shape": list(a.shape), "data_offsets": [off, off + a.nbytes]}
        off += a.nbytes
    header["__metadata__"] = metadata
    hb = json.dumps(header, separators=(",", ":")).encode("utf-8")
    hb += b" " * (-len(hb) % 8)
    tmp = f"{path}.tmp.{os.getpid()}"
    try:
        with open(tmp, "wb") as fh:
            fh.write(struct.pack("<Q", len(hb)))
            fh.write(hb)
            for _, a in tensors:
                fh.write(np.ascontiguousarray(a).astype(a.dtype.newbyteorder("<")).tobytes())
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def convert_state(sd, path, out, bpe, heads=0):
    cfg = infer_config(sd, path, heads)
    if cfg["vocab_size"] <= 514:
        raise ConvertError(f"{path}: token_embedding.weight has {cfg['vocab_size']} rows, at least 515 needed")
    tensors = []
    for name, shape in expected(cfg):
        t = tensor(sd, name, path)
        if tuple(t.shape) != shape:
            raise ConvertError(f"{path}: tensor {name} has shape {tuple(t.shape)}, expected {shape}")
        a = t.detach().float().cpu().numpy()
        if not np.isfinite(a).all():
            raise ConvertError(f"{path}: tensor {name} holds NaN or Inf")
        tensors.append((name, np.ascontiguousarray(a, dtype=np.float32)))
    text = merges_text(bpe, cfg["vocab_size"] - 514)
    tensors.append(("tokenizer.bpe_merges", np.frombuffer(text, dtype=np.uint8)))
    meta = {"format": "clip-text", "clip_config": json.dumps(cfg, separators=(",", ":")),
            "bpe_sha256": hashlib.sha256(text).hexdigest()}
    write_safetensors(out, tensors, meta)
    return cfg


def convert_tokenizer(out, bpe):
    text = merges_text(bpe, 49152 - 256 - 2)
    write_safetensors(out, [("tokenizer.bpe_merges", np.frombuffer(text, dtype=np.uint8))],
                      {"format": "clip-tokenizer", "bpe_sha256": hashlib.sha256(text).hexdigest()})


def main(argv=None):
    ap = argparse.ArgumentParser(description="CLIP (ViT-B/32) text side -> safetensors for ref/text/clip.c")
    ap.add_argument("--clip", help="ViT-B-32.pt (TorchScript) or a torch state dict")
    ap.add_argument("--bpe", default=DEFAULT_BPE, help="bpe_simple_vocab_16e6.txt.gz (default: the copy in models/clip)")
    ap.add_argument("--heads", type=int, default=0, help="attention heads (default width / 64)")
    ap.add_argument("--tokenizer-only", action="store_true", help="write only tokenizer.bpe_merges")
    ap.add_argument("-o", "--out", required=True)
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    try:
        if a.tokenizer_only:
            convert_tokenizer(a.out, a.bpe)
        elif not a.clip:
            raise ConvertError("--clip is required (or --tokenizer-only)")
        else:
            if a.heads < 0:
                raise ConvertError(f"--heads {a.heads}: must be >= 1")
            convert_state(load_state(a.clip), a.clip, a.out, a.bpe, a.heads)
    except ConvertError as e:
        print(f"convert_clip: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"convert_clip: {a.out}: {e.strerror}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
