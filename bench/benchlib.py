"""benchlib.py — what the training benchmarks (bench/train_bench.py,
bench/train_bench_dit.py) share: the model configs, best-of-threads timing of
a PyTorch step and of a `mola` training command, the load guard, the
alternating rounds, the labels of the OpenBLAS kernel rows, the machine line
and the marked section of doc/performance.md.

The commands never choose OpenBLAS kernels themselves; the benchmarks run
them once with the environment as it is and once with
OPENBLAS_CORETYPE=SkylakeX (as a user may set it on a CPU where those
kernels are known to be correct), as labelled rows.
"""
import json
import os
import re
import statistics
import subprocess
import sys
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


def quiet_or_exit(who, force):
    """The load guard of every benchmark: the 1-minute load average must be
    < 1.5 at the start; otherwise exit 3, or with force go on and return
    valid=False (the table is then marked INVALID).  Returns (load, valid)."""
    load = os.getloadavg()
    if load[0] >= 1.5 and not force:
        print(f"{who}: load average {load[0]:.2f} >= 1.5: the machine is not quiet; not measuring "
              "(--force runs and marks the table INVALID)", file=sys.stderr)
        sys.exit(3)
    return load, load[0] < 1.5


def alternate(c_run, t_run, threads, rounds):
    """Alternating rounds: per round, per thread count, one C and one PyTorch
    measurement (c_run(th), t_run(th) -> (samples/s, samples per CPU s)), the
    order swapped each round.  Returns a summary dict: per engine the median
    over rounds of its best thread count's samples/s (and the thread count
    that won most often), its per-CPU-second rate, and the median of the
    per-round ratios C / PyTorch (each round's best thread count each)."""
    runs = {"c": [], "t": []}
    for r in range(rounds):
        per = {"c": {}, "t": {}}
        for th in threads:
            order = (("c", c_run), ("t", t_run)) if r % 2 == 0 else (("t", t_run), ("c", c_run))
            for eng, fn in order:
                per[eng][th] = fn(th)
        for eng in runs:
            th = max(per[eng], key=lambda k: per[eng][k][0])
            runs[eng].append((per[eng][th][0], per[eng][th][1], th))
    med = statistics.median
    out = {"rounds": rounds, "ratio": med([c[0] / t[0] for c, t in zip(runs["c"], runs["t"])]),
           "ratio_cpu": med([c[1] / t[1] for c, t in zip(runs["c"], runs["t"])])}
    for eng in runs:
        ths = [x[2] for x in runs[eng]]
        out[eng] = (med([x[0] for x in runs[eng]]), med([x[1] for x in runs[eng]]), max(set(ths), key=ths.count))
    return out


def validity_lines(valid, rounds):
    lines = [f"- Method: {rounds} alternating rounds (per round and thread count one C run and one PyTorch run, "
             "the order swapped each round); each figure is the median over the rounds of the best thread count, "
             "and the ratios are the medians of the per-round ratios"]
    if not valid:
        lines.insert(0, "- **INVALID**: the load average at the start was >= 1.5 (--force); not a measurement")
    return lines
