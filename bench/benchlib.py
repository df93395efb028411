"""benchlib.py — what the training benchmarks (bench/train_bench.py,
bench/train_bench_dit.py) share: the model configs, best-of-threads timing of
a PyTorch step and of a `mola` training command, the labels of the OpenBLAS
kernel rows, the machine line and the marked section of doc/performance.md.

The commands never choose OpenBLAS kernels themselves; the benchmarks run
them once with the environment as it is and once with
OPENBLAS_CORETYPE=SkylakeX (as a user may set it on a CPU where those
kernels are known to be correct), as labelled rows.
"""
import json
import os
import re
import subprocess
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# kernel sets measured: None = whatever the environment selects
CORETYPES = (None, "SkylakeX")


def load_cfg(name):
    with open(os.path.join(ROOT, "models", "configs", name + ".json")) as fh:
        return json.load(fh)


def core_label(core):
    """Row label of a kernel set of CORETYPES."""
    return f"C, OpenBLAS {core}" if core else f"C, OpenBLAS {os.environ.get('OPENBLAS_CORETYPE', 'default')}"


def best_torch(make_step, B, iters, threads):
    """Best (samples/s wall, samples per CPU second, threads) of a PyTorch
    step over the thread counts; make_step() builds a fresh step (seeded)."""
    import torch
    best = None
    for th in threads:
        torch.set_num_threads(th)
        torch.manual_seed(0)
        step = make_step()
        step()  # warm-up
        t, c = time.perf_counter(), time.process_time()
        for _ in range(iters):
            step()
        sps, spc = B * iters / (time.perf_counter() - t), B * iters / (time.process_time() - c)
        if best is None or sps > best[0]:
            best = (sps, spc, th)
    return best


def best_c(who, cmd_of_threads, threads, coretype=None):
    """Best (samples/s, samples per CPU second, threads) of a `mola train-*`
    command (read from its final stderr line) over the thread counts."""
    env = dict(os.environ)
    if coretype:
        env["OPENBLAS_CORETYPE"] = coretype
    best = None
    for th in threads:
        cmd = cmd_of_threads(th)
        p = subprocess.run(cmd, capture_output=True, text=True, env=env)
        if p.returncode != 0:
            raise SystemExit(f"{who}: {' '.join(cmd)} failed: {p.stderr.strip()[-300:]}")
        m = re.search(r"\(([0-9.]+) samples/s; ([0-9.]+) samples per CPU second\)", p.stderr)
        sps, spc = float(m.group(1)), float(m.group(2))
        if best is None or sps > best[0]:
            best = (sps, spc, th)
    return best


def machine_line(load0, load1):
    return (f"- Machine: {os.cpu_count()} cores; load average (1, 5, 15 min) "
            f"{load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f} at the start, "
            f"{load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f} at the end")


def write_section(lines, begin, end):
    """Print the section (lines, without the markers) and put it between
    begin/end in doc/performance.md (appended if absent), atomically."""
    section = "\n".join([begin] + lines + [end]) + "\n"
    print(section)
    path = os.path.join(ROOT, "doc", "performance.md")
    text = open(path).read() if os.path.exists(path) else ""
    if begin in text and end in text:
        text = text[:text.index(begin)] + section + text[text.index(end) + len(end) + 1:]
    else:
        text = text.rstrip("\n") + ("\n\n" if text else "") + section
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)
