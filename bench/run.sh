#!/bin/sh
# bench/run.sh [BUILD] — the speed benchmark (doc/performance.md): the C float
# reference (bench/bench_c.c) and the PyTorch mirror of the official modules
# (bench/bench_torch.py, its fastest thread setting) on this machine, in one
# run, at the official mola-v2 size with random weights; writes the table to
# doc/performance.md.  Run it on an otherwise idle machine: `make bench`.
set -e
build=${1:-build}
work=$(mktemp -d /tmp/mola_bench.XXXXXX)
trap 'rm -rf "$work"' EXIT INT TERM
repeats=${BENCH_REPEATS:-3}
load_start=$(cut -d' ' -f1-3 /proc/loadavg)
echo "bench: writing an official-size random model" >&2
"$build/bench_c" --make-model "$work/official.safetensors"
echo "bench: C reference" >&2
"$build/bench_c" --model "$work/official.safetensors" --repeats "$repeats" >"$work/c.json"
echo "bench: PyTorch mirror" >&2
/usr/bin/python3 bench/bench_torch.py --threads "${BENCH_TORCH_THREADS:-1,2}" --repeats "$repeats" >"$work/torch.json"
load_end=$(cut -d' ' -f1-3 /proc/loadavg)
cpu=$(lscpu | sed -n 's/^Model name: *//p' | head -1)
cores=$(nproc)
/usr/bin/python3 - "$work/c.json" "$work/torch.json" "$cpu" "$cores" "$load_start" "$load_end" >"$work/performance.md" <<'PY'
import json, subprocess, sys, datetime
c = json.load(open(sys.argv[1]))
t = json.load(open(sys.argv[2]))
cpu, cores, load0, load1 = sys.argv[3:7]
rows = [("denoise_guided", "one guided denoiser call, latent (16, 50): CFG pair as a batch of 2"),
        ("generate_50", "50-step guided DDIM generation of 200 frames + decode + joints"),
        ("decode_200", "decoding 200 frames (latent (16, 50))")]
out = []
out.append("# Performance: C float reference vs the PyTorch mirror\n")
out.append("Written by `bench/run.sh` (`make bench`); do not edit by hand.\n")
out.append(f"- Machine: {cpu}, {cores} cores ({datetime.date.today().isoformat()}); "
           f"load average (1, 5, 15 min) {load0} at the start, {load1} at the end")
out.append(f"- OpenBLAS: {c['openblas']}; kernels {c['openblas_core']} (OPENBLAS_CORETYPE={c['openblas_coretype_env']}, "
           "set by this environment on purpose: other kernels of this OpenBLAS build misbehave on this CPU)")
out.append(f"- Model: official `mola-v2` size ({t['dataset']}), random weights; cfg scale {c['cfg_scale']}")
out.append(f"- C: `bench_c` (ref/, OpenBLAS sgemm, -O2, no -ffast-math), OpenBLAS threads tried "
           f"{', '.join(c['per_threads'])}, the fastest per row")
out.append(f"- PyTorch: {t['torch']} (Debian python3-torch), `tools/mola_torch.py` modules, CPU float32, "
           f"torch.set_num_threads tried {', '.join(t['per_threads'])}, the fastest per row")
out.append(f"- Timing: {c['timing']}; {c['repeats']} repeats (generation: C {max(1, c['repeats'] - 1)} after a warm-up, PyTorch {max(1, t['repeats'] - 2)} after its denoiser runs)\n")
out.append("| case | C reference (s) | C threads | PyTorch (s) | PyTorch threads | speed-up |")
out.append("|---|---:|---:|---:|---:|---:|")
for k, what in rows:
    cs, ts = c["best"][k]["seconds"], t["best"][k]["seconds"]
    out.append(f"| {k}: {what} | {cs:.4f} | {c['best'][k]['threads']} | {ts:.4f} | {t['best'][k]['threads']} | {ts / cs:.2f}x |")
out.append("")
eff = c["denoise_gflops"] / c["sgemm512_gflops"]
out.append("| measure | value |")
out.append("|---|---:|")
out.append(f"| denoiser work per guided call (counted GEMM + attention FLOPs) | {c['denoise_gflop']:.2f} GFLOP |")
out.append(f"| C denoiser rate ({c['denoise_threads']} threads) | {c['denoise_gflops']:.1f} GFLOP/s |")
out.append(f"| OpenBLAS sgemm 512x512x512 on this machine ({c['sgemm512_batch']} back-to-back, "
           f"the work of one denoiser call) | {c['sgemm512_gflops']:.1f} GFLOP/s |")
out.append(f"| C denoiser / sgemm rate | {100 * eff:.0f} % (target > 70 %) |")
e1 = c["denoise_gflops_cpu_1thread"] / c["sgemm512_gflops_cpu_1thread"]
out.append(f"| the same in CPU time on 1 thread (robust to other load): denoiser {c['denoise_gflops_cpu_1thread']:.1f} "
           f"/ sgemm {c['sgemm512_gflops_cpu_1thread']:.1f} GFLOP/s | {100 * e1:.0f} % |")
sh = c["sgemm_shapes_gflops_cpu_1thread"]
out.append(f"| OpenBLAS sgemm on the denoiser's own GEMM shapes (the 4 linear layers x depth on 2 x 51 tokens), CPU time on 1 thread | {sh:.1f} GFLOP/s |")
out.append(f"| C denoiser / that same-shape sgemm rate (CPU time, 1 thread) | {100 * c['denoise_gflops_cpu_1thread'] / sh:.0f} % |")
w, a = c["weights_mb"], c["activations_mb"]
out.append(f"| C peak RSS (whole run) | {c['peak_rss_mb']:.0f} MB |")
out.append(f"| weights + activations (mola info) | {w:.0f} + {a:.0f} = {w + a:.0f} MB |")
out.append(f"| C peak RSS / (weights + activations) | {c['peak_rss_mb'] / (w + a):.2f} (target <= 1.3) |")
out.append(f"| PyTorch peak RSS (whole run) | {t['peak_rss_mb']:.0f} MB |")
out.append("")
g = t["best"]["generate_50"]["seconds"] / c["best"]["generate_50"]["seconds"]
out.append(f"Whole generation: C is {g:.2f}x the speed of PyTorch (target >= 2x).\n")
out.append("Timings per thread setting (s):\n")
out.append("| engine | threads | " + " | ".join(k for k, _ in rows) + " |")
out.append("|---|---|" + "---:|" * len(rows))
for eng, d in (("C", c), ("PyTorch", t)):
    for nt, v in d["per_threads"].items():
        out.append(f"| {eng} | {nt} | " + " | ".join(f"{v[k]:.4f}" for k, _ in rows) + " |")
out.append("")
out.append("Notes (bench/run.sh):\n")
out.append("- SiLU, sigmoid, SwiGLU and the attention softmax use `expf_fast` (ref/kernels/kernels.c): branch-free "
           "float/int code that GCC vectorises at -O2 with SSE2, at most 1 ulp from glibc's expf measured "
           "over every 13th float of its domain (tests/test_kernels_fast.c; stated bound 2 ulp). "
           "It took these loops from about 23 M to 11 M instructions per guided call (callgrind); "
           "the denoiser is otherwise the four linear layers' sgemm calls.")
out.append("- OpenBLAS threads: each row is timed with 1 and with 2 threads (openblas_set_num_threads) and "
           "the faster is reported; with other jobs on the cores the second thread mostly waits, so on a "
           "busy machine 1 thread wins. The CPU-time rows are on 1 thread and do not depend on the load.")
print("\n".join(out))
PY
mkdir -p doc
# keep the training tables (bench/train_bench*.py write them between markers) and the integer
# engine's section (q8-bench: bench/q8_vs_float.sh, bench/x86_icount.sh)
if [ -f doc/performance.md ]; then
    sed -n '/^<!-- [a-z0-9]*-bench/,/^<!-- [a-z0-9]*-bench[a-z-]*:end -->/p' doc/performance.md >"$work/train.md"
    if [ -s "$work/train.md" ]; then
        echo >>"$work/performance.md"
        cat "$work/train.md" >>"$work/performance.md"
    fi
fi
mv "$work/performance.md" doc/performance.md
cat doc/performance.md
