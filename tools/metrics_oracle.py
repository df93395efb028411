#!/usr/bin/python3
"""metrics_oracle.py — independent numpy/scipy values of the five metrics.

    /usr/bin/python3 tools/metrics_oracle.py [OUT_DIR]      (default tests/data/metrics)
    /usr/bin/python3 tools/metrics_oracle.py --json R.npy G.npy T.npy [M.npy] SEED
        (print the metrics of given files as `mola metrics` would, for checking by hand)
    /usr/bin/python3 tools/metrics_oracle.py --check-cli build/mola [N D]
        (official-size check: N x D random features (default 4384 x 512, the HumanML3D
        test split), MModality 100 x 30; runs `mola metrics` and prints the relative
        error of every figure against this oracle)

Writes small random feature matrices and what the released evaluation code
(EricGuo5513/text-to-motion utils/metrics.py, MoLA utils/eval_mola.py)
computes from them, in float64:
  * distances   sqrt(|a|^2 + |b|^2 - 2ab) (numpy broadcasting)
  * R-Precision np.argsort(dist, axis=1, kind="stable") per text, batches of 32
  * MMDist      trace of each batch distance matrix / rows used
  * FID         scipy.linalg.sqrtm(S1 @ S2) exactly as calculate_frechet_distance
                (1e-6 I added when not finite, real part kept); the value
                through numpy's eigh is stored beside it for comparison
  * Diversity / MModality with the pair indices drawn by a Python replay of
    the C generator (SplitMix64, rand_below = next % m, partial
    Fisher-Yates) in the order the CLI uses: diversity of the generated
    rows, diversity of the real rows, then MModality.
Each case is a directory CASE/ with
  text.npy gen.npy real.npy (N, D) float32, mm.npy (K, 30, D) float32 (some cases),
  params.npy   int64 [seed, S_d, S_l]
  dist0.npy    (32, 32) float64 distance matrix of the first batch (text x gen)
  rp_gen.npy, rp_real.npy  float64 [top1, top2, top3, mm_dist, n_used]
  fid.npy      float64 [fid via sqrtm (the released code), fid via eigh]
  div_gen.npy, div_real.npy  float64 [diversity];  div_gen_idx.npy, div_real_idx.npy int64 (2, S_d)
  mmod.npy     float64 [mmodality];  mmod_idx.npy int64 (2, S_l)
  expected.txt the same figures as "key value" lines, for tests/cli_metrics.sh
  seed.txt     the seed (also params.npy[0])
bad/ holds malformed inputs for the CLI test (16 rows, rank 1, float64, a NaN,
MModality files of the wrong width / too few motions / rank 2),
and rng.npy: int64 (uint64 bits) first 16 outputs of SplitMix64 for seeds 0 and 12345
(the test checks that the replay matches arch/mola_arch.c).
Deterministic: re-running gives identical files.
"""
import os
import sys

import numpy as np
from scipy import linalg

MASK = (1 << 64) - 1


class SplitMix64:
    """Python replay of mola_rng (arch/mola_arch.c)."""

    def __init__(self, seed):
        self.s = seed & MASK

    def next(self):
        self.s = (self.s + 0x9E3779B97F4A7C15) & MASK
        z = self.s
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        return z ^ (z >> 31)

    def below(self, m):
        return self.next() % m

    def choice(self, n, k):
        """k distinct indices of range(n), partial Fisher-Yates (metrics_choice)."""
        p = list(range(n))
        for i in range(k):
            j = i + self.below(n - i)
            p[i], p[j] = p[j], p[i]
        return np.array(p[:k], dtype=np.int64)


def euclidean_distance_matrix(m1, m2):
    d1 = -2 * np.dot(m1, m2.T)
    d2 = np.sum(np.square(m1), axis=1, keepdims=True)
    d3 = np.sum(np.square(m2), axis=1)
    return np.sqrt(np.maximum(d1 + d2 + d3, 0))


def r_precision(text, motion, batch=32):
    n = (len(text) // batch) * batch
    hits = np.zeros(3)
    trace = 0.0
    for b in range(0, n, batch):
        d = euclidean_distance_matrix(text[b:b + batch], motion[b:b + batch])
        trace += d.trace()
        order = np.argsort(d, axis=1, kind="stable")
        gt = np.arange(batch)[:, None]
        correct = np.zeros(batch, dtype=bool)
        for k in range(3):
            correct |= order[:, k] == gt[:, 0]
            hits[k] += correct.sum()
    return np.array([hits[0] / n, hits[1] / n, hits[2] / n, trace / n, n], dtype=np.float64)


def fid_sqrtm(x1, x2, eps=1e-6):
    """calculate_activation_statistics + calculate_frechet_distance of the released code."""
    mu1, mu2 = x1.mean(axis=0), x2.mean(axis=0)
    s1, s2 = np.cov(x1, rowvar=False), np.cov(x2, rowvar=False)
    diff = mu1 - mu2
    covmean, _ = linalg.sqrtm(s1.dot(s2), disp=False)
    if not np.isfinite(covmean).all():
        offset = np.eye(s1.shape[0]) * eps
        covmean = linalg.sqrtm((s1 + offset).dot(s2 + offset))
    if np.iscomplexobj(covmean):
        if not np.allclose(np.diagonal(covmean).imag, 0, atol=1e-3):
            raise ValueError("Imaginary component %g" % np.max(np.abs(covmean.imag)))
        covmean = covmean.real
    return diff.dot(diff) + np.trace(s1) + np.trace(s2) - 2 * np.trace(covmean)


def fid_eigh(x1, x2):
    mu1, mu2 = x1.mean(axis=0), x2.mean(axis=0)
    s1, s2 = np.cov(x1, rowvar=False), np.cov(x2, rowvar=False)
    l, v = np.linalg.eigh(s1)
    r = (v * np.sqrt(np.maximum(l, 0))) @ v.T
    m = r @ s2 @ r
    lam = np.linalg.eigvalsh((m + m.T) / 2)
    diff = mu1 - mu2
    return diff.dot(diff) + np.trace(s1) + np.trace(s2) - 2 * np.sqrt(np.maximum(lam, 0)).sum()


def diversity_pairs(n):
    if n > 300:
        return 300
    if n > 100:
        return 100
    return n - 1


def diversity(x, s, rng):
    a = rng.choice(len(x), s)
    b = rng.choice(len(x), s)
    return np.linalg.norm(x[a] - x[b], axis=1).mean(), np.stack([a, b])


def mmodality(x, s, rng):
    a = rng.choice(x.shape[1], s)
    b = rng.choice(x.shape[1], s)
    return np.linalg.norm(x[:, a] - x[:, b], axis=2).mean(), np.stack([a, b])


def all_metrics(real, gen, text, mm, seed):
    """Everything `mola metrics` reports, computed in float64 from float32 inputs."""
    r, g, t = (a.astype(np.float64) for a in (real, gen, text))
    rng = SplitMix64(seed)
    out = {}
    n = len(g)
    sd = diversity_pairs(n)
    out["rp_gen"] = r_precision(t, g) if n >= 32 else None
    out["rp_real"] = r_precision(t, r) if n >= 32 else None
    out["fid"] = np.array([fid_sqrtm(r, g), fid_eigh(r, g)])
    dg, ig = diversity(g, sd, rng)
    dr, ir = diversity(r, sd, rng)
    out["div_gen"], out["div_gen_idx"] = np.array([dg]), ig
    out["div_real"], out["div_real_idx"] = np.array([dr]), ir
    if mm is not None:
        v, im = mmodality(mm.astype(np.float64), 10, rng)
        out["mmod"], out["mmod_idx"] = np.array([v]), im
    out["params"] = np.array([seed, sd, 10], dtype=np.int64)
    return out


def expected_lines(m):
    lines = ["fid %.17g" % m["fid"][0]]
    if m["rp_gen"] is not None:
        lines.append("r_precision %.17g %.17g %.17g" % tuple(m["rp_gen"][:3]))
        lines.append("mm_dist %.17g" % m["rp_gen"][3])
    lines.append("diversity %.17g" % m["div_gen"][0])
    if "mmod" in m:
        lines.append("mmodality %.17g" % m["mmod"][0])
    if m["rp_real"] is not None:
        lines.append("real.r_precision %.17g %.17g %.17g" % tuple(m["rp_real"][:3]))
        lines.append("real.mm_dist %.17g" % m["rp_real"][3])
    lines.append("real.diversity %.17g" % m["div_real"][0])
    return "\n".join(lines) + "\n"


def write_case(root, name, real, gen, text, mm, seed):
    d = os.path.join(root, name)
    os.makedirs(d, exist_ok=True)
    for f in os.listdir(d):
        os.remove(os.path.join(d, f))
    real, gen, text = (a.astype(np.float32) for a in (real, gen, text))
    np.save(os.path.join(d, "real.npy"), real)
    np.save(os.path.join(d, "gen.npy"), gen)
    np.save(os.path.join(d, "text.npy"), text)
    if mm is not None:
        mm = mm.astype(np.float32)
        np.save(os.path.join(d, "mm.npy"), mm)
    m = all_metrics(real, gen, text, mm, seed)
    if len(gen) >= 32:
        np.save(os.path.join(d, "dist0.npy"),
                euclidean_distance_matrix(text[:32].astype(np.float64), gen[:32].astype(np.float64)))
    for k, v in m.items():
        if v is not None:
            np.save(os.path.join(d, k + ".npy"), v)
    with open(os.path.join(d, "expected.txt"), "w") as f:
        f.write(expected_lines(m))
    with open(os.path.join(d, "seed.txt"), "w") as f:
        f.write("%d\n" % seed)
    rel = abs(m["fid"][0] - m["fid"][1]) / max(abs(m["fid"][0]), 1e-12)
    print("%-10s N %4d D %3d  fid %.8g (sqrtm) vs %.8g (eigh), rel %.2g" % (name, len(gen), gen.shape[1],
                                                                          m["fid"][0], m["fid"][1], rel))


def pairs(rs, n, d, scale=1.0, noise=0.5, shift=0.0):
    """Matched text/motion-like features: motion = text + noise (so R-Precision is neither 0 nor 1)."""
    text = rs.standard_normal((n, d)) * scale
    motion = text + noise * scale * rs.standard_normal((n, d)) + shift
    return text, motion


def main(root):
    rs = np.random.RandomState(20261212)
    # 1. small: two full batches, D 8, with MModality (K 4)
    t, g = pairs(rs, 64, 8, noise=0.8)
    r = t + 0.3 * rs.standard_normal(t.shape)
    mm = g[:4, None, :] + 0.5 * rs.standard_normal((4, 30, 8))
    write_case(root, "small", r, g, t, mm, 1)
    # 2. partial: 100 rows -> 3 batches used, 4 dropped; D 16; gen shifted and scaled
    t, g = pairs(rs, 100, 16, noise=1.0, shift=0.3)
    r = t + 0.5 * rs.standard_normal(t.shape)
    g = 1.3 * g
    mm = rs.standard_normal((7, 30, 16)) * np.linspace(0.5, 2, 7)[:, None, None]
    write_case(root, "partial", r, g, t, mm, 12345)
    # 3. large: 320 rows (S_d = 300), D 32, magnitudes like the evaluator's (|f| ~ 10)
    t, g = pairs(rs, 320, 32, scale=2.0, noise=0.7)
    r = t + 0.7 * 2.0 * rs.standard_normal(t.shape)
    write_case(root, "large", r, g, t, None, 987654321987654321)
    # 4. ill-conditioned covariances: a spectrum over 8 decades, rotated, N 200, D 24
    d = 24
    q, _ = np.linalg.qr(rs.standard_normal((d, d)))
    spec = np.logspace(-4, 2, d)
    r = (rs.standard_normal((200, d)) * np.sqrt(spec)) @ q.T
    g = (rs.standard_normal((200, d)) * np.sqrt(spec[::-1] * 0.5)) @ q.T + 0.1
    t = r + 0.2 * rs.standard_normal(r.shape)
    write_case(root, "illcond", r, g, t, None, 7)
    # 4b. extreme: 12 decades (eigenvalues 1e-10 .. 1e2), N 128, D 32
    rx = np.random.RandomState(4242)  # its own stream: the other cases stay as they were
    d = 32
    q, _ = np.linalg.qr(rx.standard_normal((d, d)))
    spec = np.logspace(-10, 2, d)
    r = (rx.standard_normal((128, d)) * np.sqrt(spec)) @ q.T
    g = (rx.standard_normal((128, d)) * np.sqrt(spec[::-1])) @ q.T
    t = r + 0.3 * rx.standard_normal(r.shape)
    write_case(root, "extreme", r, g, t, None, 2026)
    # 5. nearly collinear columns: column j+1 = column j + 1e-3 noise
    base = rs.standard_normal((96, 10))
    r = np.repeat(base, 2, axis=1) + 1e-3 * rs.standard_normal((96, 20))
    base2 = rs.standard_normal((96, 10)) * 1.1
    g = np.repeat(base2, 2, axis=1) + 1e-3 * rs.standard_normal((96, 20))
    t = r + 0.4 * rs.standard_normal(r.shape)
    write_case(root, "collinear", r, g, t, None, 99)
    # 6. rank-deficient: N 40 < D 48 (covariances of rank 39)
    r = rs.standard_normal((40, 48))
    g = rs.standard_normal((40, 48)) * 0.8 + 0.2
    t = r + 0.5 * rs.standard_normal(r.shape)
    write_case(root, "rankdef", r, g, t, None, 3)
    # 7. identical real and generated: FID ~ 0
    t, g = pairs(rs, 64, 12)
    write_case(root, "same", g, g.copy(), t, None, 5)
    # malformed inputs for tests/cli_metrics.sh (shape errors the CLI must reject)
    bad = os.path.join(root, "bad")
    os.makedirs(bad, exist_ok=True)
    np.save(os.path.join(bad, "rows16.npy"), rs.standard_normal((16, 8)).astype(np.float32))
    np.save(os.path.join(bad, "rank1.npy"), rs.standard_normal(64).astype(np.float32))
    np.save(os.path.join(bad, "f64.npy"), rs.standard_normal((64, 8)))
    nan = rs.standard_normal((64, 8)).astype(np.float32)
    nan[5, 3] = np.nan
    np.save(os.path.join(bad, "nan.npy"), nan)
    np.save(os.path.join(bad, "mm_d4.npy"), rs.standard_normal((2, 30, 4)).astype(np.float32))
    np.save(os.path.join(bad, "mm_r10.npy"), rs.standard_normal((2, 10, 8)).astype(np.float32))
    np.save(os.path.join(bad, "mm_rank2.npy"), rs.standard_normal((60, 8)).astype(np.float32))
    # the generator replay itself
    outs = []
    for seed in (0, 12345):
        s = SplitMix64(seed)
        outs.append([s.next() for _ in range(16)])
    np.save(os.path.join(root, "rng.npy"), np.array(outs, dtype=np.uint64).view(np.int64))


def check_cli(mola, n=4384, d=512):
    import json
    import subprocess
    import tempfile
    rs = np.random.RandomState(1)
    t = rs.standard_normal((n, d)).astype(np.float32) * 2
    g = (t + 12 * rs.standard_normal(t.shape) + 0.1).astype(np.float32)
    r = (t + 8 * rs.standard_normal(t.shape)).astype(np.float32)
    mm = (g[:100, None] + rs.standard_normal((100, 30, d))).astype(np.float32)
    with tempfile.TemporaryDirectory() as tmp:
        paths = [os.path.join(tmp, f + ".npy") for f in ("r", "g", "t", "m")]
        for p, a in zip(paths, (r, g, t, mm)):
            np.save(p, a)
        out = os.path.join(tmp, "m.json")
        subprocess.run([mola, "metrics", "--real", paths[0], "--gen", paths[1], "--text", paths[2],
                        "--mm", paths[3], "--seed", "42", "--out", out], check=True)
        with open(out) as f:
            c = json.load(f)
    m = all_metrics(r, g, t, mm, 42)
    pairs_ = [("fid", c["fid"], m["fid"][0]), ("fid (eigh oracle)", c["fid"], m["fid"][1]),
              ("mm_dist", c["mm_dist"], m["rp_gen"][3]), ("diversity", c["diversity"], m["div_gen"][0]),
              ("mmodality", c["mmodality"], m["mmod"][0]), ("real.mm_dist", c["real"]["mm_dist"], m["rp_real"][3]),
              ("real.diversity", c["real"]["diversity"], m["div_real"][0])]
    pairs_ += [("r_precision top%d" % (k + 1), c["r_precision"][k], m["rp_gen"][k]) for k in range(3)]
    pairs_ += [("real.r_precision top%d" % (k + 1), c["real"]["r_precision"][k], m["rp_real"][k]) for k in range(3)]
    worst = 0
    for name, a, b in pairs_:
        e = abs(a - b) / max(abs(b), 1e-300)
        worst = max(worst, e)
        print("%-24s C %-22.17g oracle %-22.17g rel %.2g" % (name, a, b, e))
    print("N %d D %d: max relative error %.2g" % (n, d, worst))
    return 0 if worst < 1e-5 else 1


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--check-cli":
        sys.exit(check_cli(sys.argv[2], *(int(x) for x in sys.argv[3:5])))
    if len(sys.argv) > 1 and sys.argv[1] == "--json":
        a = sys.argv[2:]
        mm = np.load(a[3]) if len(a) == 5 else None
        sys.stdout.write(expected_lines(all_metrics(np.load(a[0]), np.load(a[1]), np.load(a[2]), mm, int(a[-1]))))
    else:
        main(sys.argv[1] if len(sys.argv) > 1 else
             os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "data", "metrics"))
