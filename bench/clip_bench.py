#!/usr/bin/python3
"""clip_bench.py — one caption's CLIP text embedding: the C reference against PyTorch's encode_text.

  make build/bench_clip && /usr/bin/python3 bench/clip_bench.py [--pairs 15] [--block 20] [--threads 2]

Real-size random weights (tools/clip_torch.py random_state, ViT-B/32's text
side), converted with tools/convert_clip.py.  The two sides alternate in
pairs of blocks (C block, PyTorch block, C block, ...), each block encoding
the same caption `--block` times:
  A  C: build/bench_clip, clip_encode_text (tokenizer + the 12 blocks up to
     the end-of-text row + projection), weights loaded once;
  B  PyTorch: the mirror of encode_text (tools/clip_torch.py TextEncoder,
     float32 on the CPU, as clip.load gives there) on the precomputed 77
     token ids (tokenization not counted: conservative for C), no_grad,
     torch.set_num_threads(--threads).
Prints the milliseconds per caption of each block, the median of the
per-pair ratios B / A, and the load average at the start and the end; it
refuses to run when the 1-minute load average is >= 1.5 (a shared machine
gives noise, not a measurement), unless --force (then the numbers are
marked "not for the record").  The caption defaults to a HumanML3D-like one;
the C side computes only its first 14 positions, PyTorch all 77.
"""
import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools"))


def load():
    with open("/proc/loadavg") as f:
        return [float(x) for x in f.read().split()[:3]]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bench", default=os.path.join(ROOT, "build", "bench_clip"))
    ap.add_argument("--caption", default="a person walks forward, then turns left and sits down.")
    ap.add_argument("--pairs", type=int, default=15)
    ap.add_argument("--block", type=int, default=20)
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--clip", help="an existing CLIP text file (default: make a real-size random one)")
    ap.add_argument("--force", action="store_true", help="run even on a loaded machine (not for the record)")
    a = ap.parse_args()
    l0 = load()
    print(f"load average at the start: {l0[0]:.2f} {l0[1]:.2f} {l0[2]:.2f} ({os.cpu_count()} cores)")
    if l0[0] >= 1.5 and not a.force:
        print("clip_bench: refusing: the 1-minute load average is >= 1.5; run it on a quiet machine", file=sys.stderr)
        return 3
    import torch
    import clip_torch as C
    import convert_clip as CC
    torch.set_num_threads(a.threads)
    cfg = C.OFFICIAL
    work = tempfile.mkdtemp(prefix="mola_clip_bench.")
    path = a.clip
    sd = None
    if not path:
        sd = C.random_state(cfg, seed=1)
        path = os.path.join(work, "clip.safetensors")
        CC.convert_state(sd, "random", path, CC.DEFAULT_BPE)
    else:
        raise SystemExit("clip_bench: --clip needs the matching torch weights; omit it")
    model = C.build(cfg, sd)
    ids = torch.tensor([C.Tokenizer(C.read_merges(CC.DEFAULT_BPE)).tokenize(a.caption)])
    n_pos = int(ids.argmax()) + 1
    proc = subprocess.Popen([a.bench, path], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                            env=dict(os.environ, OPENBLAS_NUM_THREADS=str(a.threads)))
    if proc.stdout.readline().strip() != "ready":
        raise SystemExit("clip_bench: bench_clip did not start")

    def c_block():
        proc.stdin.write(f"run {a.block} {a.caption}\n")
        proc.stdin.flush()
        secs, first = proc.stdout.readline().split()
        return float(secs) / a.block * 1e3, float(first)

    def torch_block():
        with torch.no_grad():
            t = time.perf_counter()
            for _ in range(a.block):
                e = model(ids)
            return (time.perf_counter() - t) / a.block * 1e3, float(e[0, 0])

    c_block(), torch_block()  # warm-up (page cache, OpenBLAS threads, allocator)
    ratios, cs, ts = [], [], []
    for i in range(a.pairs):
        (c_ms, c0), (t_ms, t0) = c_block(), torch_block()
        if abs(c0 - t0) > 1e-3 * max(abs(t0), 1e-3):
            raise SystemExit(f"clip_bench: the two sides disagree ({c0} vs {t0})")
        cs.append(c_ms), ts.append(t_ms), ratios.append(t_ms / c_ms)
        print(f"pair {i + 1:2d}: C {c_ms:8.3f} ms   PyTorch {t_ms:8.3f} ms   ratio {t_ms / c_ms:6.2f}")
    proc.stdin.write("quit\n")
    proc.stdin.close()
    proc.wait()
    l1 = load()
    tag = " (NOT FOR THE RECORD: --force on a loaded machine)" if l0[0] >= 1.5 else ""
    print(f"caption {a.caption!r}: {n_pos} positions up to the end-of-text token (PyTorch computes 77)")
    print(f"median per caption: C {statistics.median(cs):.3f} ms, PyTorch encode_text {statistics.median(ts):.3f} ms "
          f"({a.threads} threads each); median ratio PyTorch / C {statistics.median(ratios):.2f} over {a.pairs} pairs"
          f"{tag}")
    print(f"load average at the end: {l1[0]:.2f} {l1[1]:.2f} {l1[2]:.2f}")
    for f in os.listdir(work):
        os.remove(os.path.join(work, f))
    os.rmdir(work)
    return 0


if __name__ == "__main__":
    sys.exit(main())
