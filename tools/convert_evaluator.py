#!/usr/bin/python3
"""convert_evaluator.py — the official T2M evaluator checkpoint -> a safetensors file for ref/text/evaluator.c.

    /usr/bin/python3 tools/convert_evaluator.py --checkpoint checkpoints/t2m/text_mot_match/model/finest.tar \\
        [--glove glove/] --out models/evaluator-t2m.safetensors

--checkpoint  the torch file with the state dicts "text_encoder", "motion_encoder",
              "movement_encoder" (EricGuo5513/text-to-motion, also shipped by MoLA/MLD/T2M-GPT)
--glove DIR   the word vectors of the official loader (utils/word_vectorizer.py):
              DIR/our_vab_data.npy (V, 300), DIR/our_vab_words.pkl (list of words),
              DIR/our_vab_idx.pkl (word -> row).  Stored as "word_vectors" (V, 300) in the
              order of the words list, the words in metadata "vocab" (one per line).
              Optional: without it, texts must be given as word vectors.
--max-motion-len, --max-tokens  stored in the metadata (defaults 196 and 22, the official ones)

Tensor names are the state-dict names under the prefixes text_encoder., motion_encoder.,
movement_encoder. (e.g. motion_encoder.gru.weight_hh_l0_reverse), all float32; the sizes are
read from the shapes by evaluator_load().  The file is written to OUT.tmp and renamed, so an
error leaves no partial output.
"""
import argparse
import json
import os
import pickle
import struct
import zlib
import sys

import numpy as np

PARTS = ("movement_encoder", "motion_encoder", "text_encoder")


def tensors_from_checkpoint(ckpt):
    """OrderedDict-like list of (name, float32 array) from a dict holding the three state dicts."""
    out = []
    for part in PARTS:
        if part not in ckpt:
            raise SystemExit("convert_evaluator: checkpoint has no '%s' (keys: %s)" % (part, ", ".join(map(str, ckpt))))
        for k, v in ckpt[part].items():
            if k.startswith("module."):  # saved from DataParallel
                k = k[len("module."):]
            a = v.detach().cpu().numpy() if hasattr(v, "detach") else np.asarray(v)
            if not np.issubdtype(a.dtype, np.floating):
                continue  # e.g. num_batches_tracked (none in the official model)
            a = np.ascontiguousarray(a, dtype=np.float32)
            if not np.isfinite(a).all():
                raise SystemExit("convert_evaluator: %s.%s has NaN or Inf" % (part, k))
            out.append(("%s.%s" % (part, k), a))
    return out


def load_glove(d, prefix="our_vab"):
    vectors = np.load(os.path.join(d, "%s_data.npy" % prefix))
    with open(os.path.join(d, "%s_words.pkl" % prefix), "rb") as f:
        words = pickle.load(f)
    with open(os.path.join(d, "%s_idx.pkl" % prefix), "rb") as f:
        word2idx = pickle.load(f)
    for w in words:
        if "\n" in w:
            raise SystemExit("convert_evaluator: word %r contains a newline" % w)
    table = np.stack([vectors[word2idx[w]] for w in words]).astype(np.float32)
    return table, list(words)


def write_safetensors(path, tensors, metadata):
    """Minimal safetensors writer (no third-party package): header padded to 8 bytes, atomic rename."""
    header = {"__metadata__": {str(k): str(v) for k, v in metadata.items()}}
    # the integrity entry ref/io/safetensors.c checks: zlib's CRC-32 of the data section
    crc = 0
    for _, a in tensors:
        crc = zlib.crc32(a.astype("<f4").tobytes(), crc)
    header["__metadata__"]["mola_crc32"] = "%08x" % crc
    off = 0
    for name, a in tensors:
        header[name] = {"dtype": "F32", "shape": list(a.shape), "data_offsets": [off, off + a.nbytes]}
        off += a.nbytes
    h = json.dumps(header, separators=(",", ":")).encode("utf-8")
    h += b" " * (-len(h) % 8)
    tmp = path + ".tmp.%d" % os.getpid()
    try:
        with open(tmp, "wb") as f:
            f.write(struct.pack("<Q", len(h)))
            f.write(h)
            for _, a in tensors:
                f.write(a.astype("<f4").tobytes())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def convert(ckpt, out, glove=None, max_motion_len=196, max_tokens=22):
    """The converter's whole path (also used by tools/make_evaluator_vectors.py)."""
    tensors = tensors_from_checkpoint(ckpt)
    meta = {"format": "mola-evaluator", "source": "text-to-motion text_mot_match",
            "max_motion_len": max_motion_len, "max_tokens": max_tokens, "unit_length": 4}
    if glove is not None:
        table, words = glove
        tensors.append(("word_vectors", table))
        meta["vocab"] = "\n".join(words)
    write_safetensors(out, tensors, meta)
    return tensors


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--glove")
    ap.add_argument("--out", required=True)
    ap.add_argument("--max-motion-len", type=int, default=196)
    ap.add_argument("--max-tokens", type=int, default=22)
    a = ap.parse_args(argv)
    import torch  # only needed to read the checkpoint
    ckpt = torch.load(a.checkpoint, map_location="cpu")
    glove = load_glove(a.glove) if a.glove else None
    tensors = convert(ckpt, a.out, glove, a.max_motion_len, a.max_tokens)
    n = sum(t.size for name, t in tensors if name != "word_vectors")
    print("%s: %d tensors, %d parameters%s" % (a.out, len(tensors), n,
                                                 ", %d word vectors" % len(glove[1]) if glove else ""))


if __name__ == "__main__":
    sys.exit(main())
