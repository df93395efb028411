#!/usr/bin/python3
"""convert_checkpoint.py — official MoLA v2 checkpoints -> one safetensors model file.

Usage:
  tools/convert_checkpoint.py --stage1 A.pth --stage2 B.pth [--mean M.npy --std S.npy]
      [--vae-act leakyrelu|relu] [--heads 4] [--dilation-growth 3] -o model.safetensors

Inputs (torch pickles, read with Debian's python3-torch):
  stage 1: a dict whose key 'net' is the HumanVAESAN state dict
           (vae.encoder.*, vae.decoder.*, discriminator.*);
  stage 2: a dict whose key 'stage2_model' (or 'trans', the key the official
           training loop saves under) is the Text2Motion_LatentDiffusion state
           dict; the denoiser lives under 'denoiser.*'; the wrapper's unused
           top-level copies (timestep_features, to_timestep_embed,
           to_global_embed, preprocess_conv, postprocess_conv) are dropped.
Sizes are inferred from the tensor shapes; what the checkpoints do not hold
(attention heads, dilation growth, VAE activation) comes from the options,
with the released values as defaults.  Every expected tensor must be present
with its exact shape and nothing else may be there: otherwise a one-line
error naming the tensor, exit status 2, and no output file.

Output: a safetensors file (written here by hand, atomically: tmp + rename):
  u64 little-endian N, N bytes of JSON header (padded with spaces to a
  multiple of 8), then the data section.  Header: for every tensor
  "name": {"dtype": "F32", "shape": [...], "data_offsets": [a, b]}, offsets
  relative to the data section, contiguous, in the order below, little-endian
  float32, C order.  Tensor names are the official state-dict names:
    vae.encoder.*, vae.decoder.*, discriminator.*   (stage 1)
    denoiser.*                                      (stage 2)
  "__metadata__" (all values are strings):
    "format": "mola-v2"
    "config": a JSON object (compact) with the keys
        dataset          "t2m" | "kit"
        n_joints         22 | 21
        n_feats          263 | 251 (motion features without the flag)
        encoder_input    "root_pos_rot" | "all" | "root_pos"
        latent_dim       latent channels (16)
        width            VAE conv width (512)
        down_t           stride-2 blocks (2)
        depth            ResConv1DBlocks per Resnet1D (3)
        dilation_growth  Resnet1D dilation growth (3)
        vae_act          "relu" | "leakyrelu"
        dit_dim          transformer width = text embedding width (512)
        dit_depth        transformer blocks (9)
        dit_heads        attention heads (4)
        ff_hidden        SwiGLU hidden width (2048)
        n_fourier        learned Fourier frequencies (128)
        max_frames       200
        min_frames       10
        guidance         default CFG scale, 11.0 (t2m) or 7.0 (kit)
        latent_factor    2 ** down_t (4)
    "mean", "std": JSON arrays of the n_feats normalisation values (float32,
        printed with Python's repr of the float, so parsing as double and
        rounding to float gives the stored float32 exactly).  Without
        --mean/--std the file stores mean 0 / std 1 and says so on stderr.
"""
import argparse
import json
import os
import struct
import zlib
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mola_torch as M  # noqa: E402


class ConvertError(Exception):
    pass


def _shape(sd, name, path):
    if name not in sd:
        raise ConvertError(f"{path}: missing tensor {name}")
    return tuple(sd[name].shape)


def infer_config(s1, s2, p1, p2, heads, growth, vae_act):
    """Sizes from the tensor shapes (+ the options for what is not stored)."""
    out_ch = _shape(s1, "vae.decoder.model.0.weight", p1)
    width = out_ch[0]
    latent = _shape(s1, "vae.encoder.final_mu.weight", p1)[0]
    down_t = 0
    while f"vae.encoder.model.{2 + down_t}.0.weight" in s1:
        down_t += 1
    depth = 0
    while f"vae.encoder.model.2.1.model.{depth}.conv1.weight" in s1:
        depth += 1
    last = _shape(s1, f"vae.decoder.model.{4 + down_t}.weight", p1)
    motion_ch = last[0]
    if motion_ch == 264:
        dataset, n_joints, n_feats = "t2m", 22, 263
    elif motion_ch == 252:
        dataset, n_joints, n_feats = "kit", 21, 251
    else:
        raise ConvertError(f"{p1}: tensor vae.decoder.model.{4 + down_t}.weight has {motion_ch} output "
                           "channels, expected 264 (HumanML3D) or 252 (KIT-ML)")
    enc_in = _shape(s1, "vae.encoder.model.0.weight", p1)[1]
    j1 = n_joints - 1
    enc = {n_feats + 1: "all", 4 + 9 * j1 + 1: "root_pos_rot", 4 + 3 * j1 + 1: "root_pos"}.get(enc_in)
    if enc is None:
        raise ConvertError(f"{p1}: tensor vae.encoder.model.0.weight has {enc_in} input channels, "
                           "not an encoder input set of this dataset")
    dit_dim = _shape(s2, "transformer.project_in.weight", p2)[0]
    dit_depth = 0
    while f"transformer.layers.{dit_depth}.pre_norm.gamma" in s2:
        dit_depth += 1
    ff_hidden = _shape(s2, "transformer.layers.0.ff.ff.2.weight", p2)[1]
    n_fourier = _shape(s2, "timestep_features.weight", p2)[0]
    if down_t < 1 or depth < 1 or dit_depth < 1:
        raise ConvertError(f"{p1 if dit_depth else p2}: no down blocks / resnet blocks / transformer layers")
    if dit_dim % heads or (dit_dim // heads) < 32 or (dit_dim // heads) % 2:
        raise ConvertError(f"{p2}: --heads {heads} does not give an even head dimension >= 32 "
                           f"for width {dit_dim}")
    cfg = dict(dataset=dataset, n_joints=n_joints, n_feats=n_feats, encoder_input=enc,
               latent_dim=latent, width=width, down_t=down_t, depth=depth, dilation_growth=growth,
               vae_act=vae_act, dit_dim=dit_dim, dit_depth=dit_depth, dit_heads=heads,
               ff_hidden=ff_hidden, n_fourier=n_fourier, max_frames=200, min_frames=10,
               guidance=7.0 if dataset == "kit" else 11.0, latent_factor=2 ** down_t)
    rot = _shape(s2, "transformer.rotary_pos_emb.inv_freq", p2)[0] * 2
    if rot != M.rotary_dim(cfg):
        raise ConvertError(f"{p2}: tensor transformer.rotary_pos_emb.inv_freq has shape ({rot // 2},), "
                           f"expected ({M.rotary_dim(cfg) // 2},) for {heads} heads (wrong --heads?)")
    return cfg


def check_tensors(got, want, path, prefix, allowed_extra=()):
    """got/want: name -> tensor; raise on the first missing, extra or misshaped one."""
    for name, ref in want.items():
        if name not in got:
            raise ConvertError(f"{path}: missing tensor {prefix}{name}")
        g = got[name]
        if not torch.is_tensor(g):
            raise ConvertError(f"{path}: {prefix}{name} is not a tensor")
        if tuple(g.shape) != tuple(ref.shape):
            raise ConvertError(f"{path}: tensor {prefix}{name} has shape {tuple(g.shape)}, "
                               f"expected {tuple(ref.shape)}")
        if not g.is_floating_point():
            raise ConvertError(f"{path}: tensor {prefix}{name} has dtype {g.dtype}, expected a float")
        if not torch.isfinite(g).all():
            raise ConvertError(f"{path}: tensor {prefix}{name} holds NaN or Inf")
    for name in got:
        if name not in want and not any(name.startswith(a) for a in allowed_extra):
            raise ConvertError(f"{path}: unexpected tensor {prefix}{name}")


def _load(path, keys):
    try:
        obj = torch.load(path, map_location="cpu")
    except FileNotFoundError:
        raise ConvertError(f"{path}: no such file")
    except Exception as e:  # truncated or not a pickle
        raise ConvertError(f"{path}: not a readable torch checkpoint ({type(e).__name__}: "
                           f"{str(e).splitlines()[0] if str(e) else ''})")
    if not isinstance(obj, dict):
        raise ConvertError(f"{path}: not a dict checkpoint")
    for k in keys:
        if k in obj and isinstance(obj[k], dict):
            return obj[k]
    raise ConvertError(f"{path}: no key {' or '.join(repr(k) for k in keys)} holding a state dict")


def _load_stats(path, n, what):
    try:
        a = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise ConvertError(f"{path}: no such file")
    except Exception as e:
        raise ConvertError(f"{path}: not a readable .npy ({type(e).__name__})")
    if a.shape != (n,):
        raise ConvertError(f"{path}: {what} has shape {a.shape}, expected ({n},)")
    a = a.astype(np.float32)
    if not np.isfinite(a).all():
        raise ConvertError(f"{path}: {what} holds NaN or Inf")
    if what == "std" and not (a > 0).all():
        raise ConvertError(f"{path}: std has a value <= 0")
    return a


def write_safetensors(path, tensors, metadata):
    """tensors: list of (name, float32 C-order numpy array); metadata: str -> str.  Atomic."""
    header = {}
    off = 0
    for name, a in tensors:
        nb = a.size * 4
        header[name] = {"dtype": "F32", "shape": list(a.shape), "data_offsets": [off, off + nb]}
        off += nb
    # the integrity entry ref/io/safetensors.c checks (doc/fixed-point.md "Integrity"):
    # zlib's CRC-32 of the whole data section, 8 lowercase hex digits
    crc = 0
    for _, a in tensors:
        crc = zlib.crc32(np.ascontiguousarray(a, dtype="<f4").tobytes(), crc)
    header["__metadata__"] = dict(metadata, mola_crc32="%08x" % crc)
    hb = json.dumps(header, separators=(",", ":")).encode("utf-8")
    hb += b" " * ((8 - len(hb) % 8) % 8)
    tmp = f"{path}.tmp.{os.getpid()}"
    try:
        with open(tmp, "wb") as fh:
            fh.write(struct.pack("<Q", len(hb)))
            fh.write(hb)
            for _, a in tensors:
                fh.write(np.ascontiguousarray(a, dtype="<f4").tobytes())
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def float_list_json(a):
    return "[" + ",".join(repr(float(x)) for x in np.asarray(a, dtype=np.float32)) + "]"


def convert(stage1, stage2, out, mean=None, std=None, vae_act="leakyrelu", heads=4, growth=3, quiet=False):
    s1 = _load(stage1, ("net",))
    s2full = _load(stage2, ("stage2_model", "trans"))
    s2 = {k[len("denoiser."):]: v for k, v in s2full.items() if k.startswith("denoiser.")}
    for k in s2full:
        if not k.startswith("denoiser.") and not k.startswith(M.WRAPPER_COPIES):
            raise ConvertError(f"{stage2}: unexpected tensor {k}")
    cfg = infer_config(s1, s2, stage1, stage2, heads, growth, vae_act)
    ref1, ref2 = M.build(cfg)
    want1 = ref1.state_dict()
    want2 = ref2.denoiser.state_dict()
    check_tensors(s1, want1, stage1, "")
    check_tensors(s2, want2, stage2, "denoiser.")
    n = cfg["n_feats"]
    if (mean is None) != (std is None):
        raise ConvertError("--mean and --std go together")
    if mean is None:
        mean_a, std_a = np.zeros(n, np.float32), np.ones(n, np.float32)
        print("convert_checkpoint: no --mean/--std given: storing mean 0 and std 1 "
              "(joints will be computed from un-normalised features)", file=sys.stderr)
    else:
        mean_a, std_a = _load_stats(mean, n, "mean"), _load_stats(std, n, "std")
    tensors = [("" + k, s1[k].detach().to(torch.float32).contiguous().numpy()) for k in want1]
    tensors += [("denoiser." + k, s2[k].detach().to(torch.float32).contiguous().numpy()) for k in want2]
    meta = {"format": "mola-v2", "config": json.dumps(cfg, separators=(",", ":")),
            "mean": float_list_json(mean_a), "std": float_list_json(std_a)}
    write_safetensors(out, tensors, meta)
    if not quiet:
        nparams = sum(a.size for _, a in tensors)
        print(f"convert_checkpoint: wrote {out}: {len(tensors)} tensors, {nparams} values, "
              f"{cfg['dataset']} width {cfg['width']} dit {cfg['dit_dim']}x{cfg['dit_depth']}", file=sys.stderr)
    return cfg


def main(argv=None):
    ap = argparse.ArgumentParser(description="official MoLA v2 checkpoints -> safetensors model file")
    ap.add_argument("--stage1", required=True, help="stage-1 .pth (key 'net')")
    ap.add_argument("--stage2", required=True, help="stage-2 .pth (key 'stage2_model')")
    ap.add_argument("--mean", help="normalisation mean .npy (n_feats,)")
    ap.add_argument("--std", help="normalisation std .npy (n_feats,)")
    ap.add_argument("--vae-act", default="leakyrelu", choices=["leakyrelu", "relu"])
    ap.add_argument("--heads", type=int, default=4)
    ap.add_argument("--dilation-growth", type=int, default=3)
    ap.add_argument("-o", "--out", required=True)
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    try:
        if a.heads < 1:
            raise ConvertError(f"--heads {a.heads}: must be >= 1")
        if not 1 <= a.dilation_growth <= 4:
            raise ConvertError(f"--dilation-growth {a.dilation_growth}: must be 1..4")
        convert(a.stage1, a.stage2, a.out, a.mean, a.std, a.vae_act, a.heads, a.dilation_growth, a.quiet)
    except ConvertError as e:
        print(f"convert_checkpoint: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"convert_checkpoint: {a.out}: {e.strerror}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
