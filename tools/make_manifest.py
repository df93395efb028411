#!/usr/bin/python3
"""make_manifest.py — write vectors/MANIFEST.tsv, the index of the golden suite (doc/vectors.md).

Every row is one vector: id, engine, stage, model, comparison rule and
tolerances, rounding mode, format version, stage parameters, and the input
and output files (paths relative to vectors/) with the SHA-256 of each.
The rows are built from the files the tools/make_*_vectors.py scripts
wrote; nothing here computes a tensor.  The output is sorted and contains
no time stamp, so re-running gives the same bytes.

Tolerances (justified in doc/vectors.md, "Tolerances"):
  kernels   allclose atol = 1e-5 * max|ref|, rtol = 1e-5  (one float32 op chain)
  stages    allclose atol = 1e-4 * max|ref|, rtol = 1e-4  (a whole network)
  long runs nmse <= 1e-7                                    (10 guided DDIM steps)
  fixed     exact
It also writes a small <group>.format.txt beside each group directory
(format version, rounding mode, rule), so a file taken out of the suite
still says how it was made.

  /usr/bin/python3 tools/make_manifest.py [vectors]
"""
import hashlib
import os
import sys

import numpy as np

FORMAT_VERSION = 1
FLOAT_ROUNDING = "ieee754-binary32-rne"

ROOT = sys.argv[1] if len(sys.argv) > 1 else "vectors"
rows = []


def sha(rel):
    with open(os.path.join(ROOT, rel), "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def exists(rel):
    return os.path.exists(os.path.join(ROOT, rel))


def maxabs(rel):
    a = np.load(os.path.join(ROOT, rel))
    return float(np.max(np.abs(a.astype(np.float64)))) if a.size else 0.0


def files(pairs):
    return ",".join(f"{role}:{rel}:{sha(rel)}" for role, rel in pairs) if pairs else "-"


def add(vid, engine, stage, model, rule, atol, rtol, rounding, params, inputs, outputs):
    rows.append([vid, engine, stage, model, rule, atol, rtol, rounding, str(FORMAT_VERSION),
                 params or "-", files(inputs), files(outputs)])


def fmt(x):
    return "%.3g" % x


def allclose(scale_rel, outputs, rtol):
    m = max(maxabs(rel) for _, rel in outputs)
    return fmt(max(scale_rel * m, 1e-30)), fmt(rtol)


def float_vec(vid, stage, model, inputs, outputs, level="kernel", params=None, rule="allclose", tol=None):
    inputs = [(r, p) for r, p in inputs if exists(p)]
    if tol:
        atol, rtol = tol
    elif rule == "nmse":
        atol, rtol = "1e-07", "0"
    elif level == "kernel":
        atol, rtol = allclose(1e-5, outputs, 1e-5)
    else:
        atol, rtol = allclose(1e-4, outputs, 1e-4)
    add(vid, "float", stage, model, rule, atol, rtol, FLOAT_ROUNDING, params, inputs, outputs)


# ---- float kernels: vectors/ref/kernels/<case>_<tensor>.npy ----------------
K = "ref/kernels/"


def kcase(case, stage, ins, outs, params=None):
    float_vec("float.kernel." + case, stage, "-", [(r, f"{K}{case}_{r}.npy") for r in ins],
              [(r, f"{K}{case}_{r}.npy") for r in outs], params=params)


for c in ["conv1d_k3p1", "conv1d_s2p1k4", "conv1d_s2p1k4_odd", "conv1d_d9p9", "conv1d_d3p3", "conv1d_k1",
          "conv1d_k1_nobias", "conv1d_len1", "conv1d_s2p2", "conv1d_s3p0d2", "conv1d_wide"]:
    kcase(c, "conv1d", ["inp", "weight", "bias", "cfg"], ["out"])
for c in ["upsample2", "upsample2_len1"]:
    kcase(c, "upsample2", ["inp"], ["out"])
for c in ["linear_bias", "linear_nobias", "linear_n1", "linear_wide"]:
    kcase(c, "linear", ["inp", "weight", "bias"], ["out"])
for c in ["layernorm_nobeta", "layernorm_beta", "layernorm_n1", "layernorm_offset"]:
    kcase(c, "layernorm", ["inp", "gamma", "beta"], ["out"])
kcase("relu", "relu", ["inp"], ["out"])
kcase("leaky_relu", "leaky_relu", ["inp"], ["out"], "slope=0.01")
kcase("leaky_relu02", "leaky_relu", ["inp"], ["out"], "slope=0.2")
kcase("silu", "silu", ["inp"], ["out"])
kcase("sigmoid", "sigmoid", ["inp"], ["out"])
for c in ["swiglu", "swiglu_n1"]:
    kcase(c, "swiglu", ["inp"], ["out"])
for c in ["fourier_t0", "fourier_t1", "fourier_t500", "fourier_t999"]:
    kcase(c, "fourier_features", ["weight", "cfg"], ["out"])
for c in ["rotary_rhalf", "rotary_rfull", "rotary_official"]:
    kcase(c, "rotary", ["inp", "inv_freq", "cfg"], ["cos", "sin", "out"])
for c in ["attention_h4_rhalf", "attention_h4_rfull", "attention_h1", "attention_n1", "attention_h2_r0"]:
    kcase(c, "attention", ["qkv", "inv_freq", "cfg"], ["out", "att"])
# the backward kernels (kernels_backward.h): gradient of the input (and weights) from dout
for c in ["conv1d_k3p1", "conv1d_s2p1k4", "conv1d_s2p1k4_odd", "conv1d_d9p9", "conv1d_d3p3", "conv1d_k1",
          "conv1d_k1_nobias", "conv1d_len1", "conv1d_s2p2", "conv1d_s3p0d2", "conv1d_wide"]:
    outs = ["dinp", "dweight"] + (["dbias"] if exists(f"{K}{c}_dbias.npy") else [])
    float_vec("float.kernel." + c + "_grad", "conv1d_backward", "-",
              [(r, f"{K}{c}_{r}.npy") for r in ["inp", "weight", "cfg", "dout"]],
              [(r, f"{K}{c}_{r}.npy") for r in outs])
for c in ["linear_bias", "linear_nobias", "linear_n1", "linear_wide"]:
    outs = ["dinp", "dweight"] + (["dbias"] if exists(f"{K}{c}_dbias.npy") else [])
    float_vec("float.kernel." + c + "_grad", "linear_backward", "-",
              [(r, f"{K}{c}_{r}.npy") for r in ["inp", "weight", "dout"]],
              [(r, f"{K}{c}_{r}.npy") for r in outs])

# ---- float stages of the two small models: vectors/ref/small/ ----------------
S = "ref/small/"
for pre, model, guidance in [("", "t2m-small", "11"), ("kit_", "kit-small", "7")]:
    mdl = ("model", f"{S}{pre}model.safetensors")
    tag = "float." + model.split("-")[0] + "."
    for e in ["enc", "enc2"]:
        float_vec(tag + e, "encode", model, [mdl, ("motion", f"{S}{pre}{e}_motion.npy")],
                  [("mu", f"{S}{pre}{e}_mu.npy"), ("logvar", f"{S}{pre}{e}_logvar.npy")], "stage")
    float_vec(tag + "sample", "vae_sample", model,
              [("mu", f"{S}{pre}enc_mu.npy"), ("logvar", f"{S}{pre}enc_logvar.npy"),
               ("noise", f"{S}{pre}enc_noise.npy")], [("z", f"{S}{pre}enc_z.npy")], "stage")
    float_vec(tag + "decode_raw", "decode", model, [mdl, ("latent", f"{S}{pre}dec_latent.npy")],
              [("motion", f"{S}{pre}dec_raw.npy")], "stage", "sigmoid=0")
    float_vec(tag + "decode", "decode", model, [mdl, ("latent", f"{S}{pre}dec_latent.npy")],
              [("motion", f"{S}{pre}dec_out.npy")], "stage", "sigmoid=1")
    for t in ["999", "57", "0"]:
        ins = [mdl, ("zt", f"{S}{pre}den_zt.npy"), ("text", f"{S}{pre}den_text.npy")]
        float_vec(f"{tag}denoise_t{t}", "denoise", model, ins, [("eps", f"{S}{pre}den_eps_t{t}.npy")],
                  "stage", f"t={t},s=1")
        float_vec(f"{tag}denoise_cfg_t{t}", "denoise", model, ins, [("eps", f"{S}{pre}den_eps_cfg_t{t}.npy")],
                  "stage", f"t={t},s={guidance}")
    float_vec(f"{tag}denoise_uncond_t57", "denoise", model, [mdl, ("zt", f"{S}{pre}den_zt.npy")],
              [("eps", f"{S}{pre}den_eps_uncond_t57.npy")], "stage", "t=57,s=1")
    for run in ["ddim", "ddimlen"]:
        ins = [mdl, ("init", f"{S}{pre}{run}_init.npy"), ("text", f"{S}{pre}ddim_text.npy")]
        # one DDIM step from each of the oracle's latents (teacher forced): row k+1 from row k
        float_vec(f"{tag}{run}_step", "ddim_step", model, [mdl, ("latents", f"{S}{pre}{run}_latents.npy"),
                  ("text", f"{S}{pre}ddim_text.npy")], [("latents", f"{S}{pre}{run}_latents.npy")], "stage",
                  f"steps=10,s={guidance}")
        length = "0" if run == "ddim" else "37"
        float_vec(f"{tag}{run}_10", "sample", model, ins, [("latents", f"{S}{pre}{run}_latents.npy")],
                  "stage", f"steps=10,s={guidance}", rule="nmse")
        outs = [("features", f"{S}{pre}{run}_features.npy"), ("joints", f"{S}{pre}{run}_joints.npy")]
        if run == "ddim" and exists(f"{S}{pre}ddim_decoded.npy"):
            outs = [("decoded", f"{S}{pre}ddim_decoded.npy"), ("length", f"{S}{pre}ddim_length.npy")] + outs
        float_vec(f"{tag}{run}_generate", "generate", model, ins, outs, "stage",
                  f"steps=10,s={guidance},length={length}", rule="nmse")
    float_vec(tag + "joints", "joints", model, [mdl, ("features", f"{S}{pre}joints_features.npy")],
              [("joints", f"{S}{pre}joints_out.npy")], "stage")

# ---- the editing step and its gradient: vectors/ref/edit/ (the t2m small model) ----
# tools/make_edit_vectors.py: the control loss, dL/dz0 (float64 autograd rounded),
# the joints of z0; ten guided editing steps (cfg 11) with the quadratic and
# the constant step size and with time travel (r = 2, noise from seed 5).  The
# runner recomputes z_0 (the last row of the latents file) and the loss of
# every pass; loss, gradient and joints are separate vectors so each gets a
# tolerance scaled to its own magnitude.
ED = "ref/edit/"
if exists(f"{ED}grad_grad.npy"):
    mdl = ("model", f"{S}model.safetensors")
    gin = [mdl, ("z0", f"{ED}grad_z0.npy"), ("control", f"{ED}grad_control.npy")]
    for what in ["loss", "grad", "joints"]:
        float_vec(f"float.t2m.edit_{what}", "edit_grad", "t2m-small", gin, [(what, f"{ED}grad_{what}.npy")],
                  "stage")
    sin = [mdl, ("init", f"{ED}steps_init.npy"), ("text", f"{ED}steps_text.npy"),
           ("control", f"{ED}steps_control.npy")]
    for tag, step, scale, r, seed in [("q", 0, "2", 1, 0), ("c", 1, "0.3", 1, 0), ("r2", 0, "2", 2, 5)]:
        params = f"steps=10,s=11,scale={scale},step={step},r={r},seed={seed}"
        float_vec(f"float.t2m.edit_steps_{tag}", "edit_sample", "t2m-small", sin,
                  [("latents", f"{ED}steps_{tag}_latents.npy")], "stage", params)
        float_vec(f"float.t2m.edit_steps_{tag}_losses", "edit_sample", "t2m-small", sin,
                  [("losses", f"{ED}steps_{tag}_losses.npy")], "stage", params)

# ---- recover_from_ric and its gradient: vectors/ref/motion/ -----------------
M = "ref/motion/"
for tag in ["t2m", "kit"]:
    float_vec(f"float.{tag}.ric", "recover_from_ric", "-", [("feats", f"{M}{tag}_ric_feats.npy")],
              [("joints", f"{M}{tag}_ric_joints.npy")], "stage")
    float_vec(f"float.{tag}.ric_grad", "recover_from_ric_backward", "-",
              [("feats", f"{M}{tag}_ric_feats.npy"), ("djoints", f"{M}{tag}_ric_gjoints.npy")],
              [("dfeats", f"{M}{tag}_ric_gfeats.npy")], "stage")

# ---- joints -> HumanML3D features (process_file): vectors/ref/features/ -------
# tools/make_features_vectors.sh; oracle tools/humanml3d_process.py.  Tolerance
# 1e-5 absolute on every element (doc/data.md "mola features"), not scaled.
FE = "ref/features/"
for tag, joints in [("cmu_walk", None), ("cmu_turn", None), ("synth_a", None), ("synth_b", None),
                    ("kit", "ref/motion/kit_joints.npy")]:
    jp = joints or f"{FE}{tag}_joints.npy"
    for fix in [0, 1]:
        out = f"{FE}{tag}_feats_fix.npy" if fix and exists(f"{FE}{tag}_feats_fix.npy") else f"{FE}{tag}_feats.npy"
        float_vec(f"float.features.{tag}" + ("_fix" if fix else ""), "features", "-", [("joints", jp)],
                  [("feats", out)], "stage", params=f"fix={fix}", tol=("1e-05", "0"))
float_vec("float.features.retarget", "features", "-",
          [("joints", f"{FE}cmu_walk_joints.npy"), ("target", f"{FE}retarget_target.npy")],
          [("feats", f"{FE}retarget_feats.npy")], "stage", params="fix=0", tol=("1e-05", "0"))

# ---- losses and the optimiser: vectors/ref/losses, vectors/ref/optim ----------
L = "ref/losses/"
for k, (name, out) in enumerate([("recon", "d_recon"), ("vel", "d_vel"), ("bce", "d_bce")]):
    float_vec(f"float.loss.{name}", "loss_" + name, "-", [("pred", f"{L}pred.npy"), ("gt", f"{L}gt.npy")],
              [("grad", f"{L}{out}.npy")])
float_vec("float.loss.kl", "loss_kl", "-", [("mu", f"{L}mu.npy"), ("logvar", f"{L}logvar.npy")],
          [("dmu", f"{L}d_mu.npy"), ("dlogvar", f"{L}d_logvar.npy")])
float_vec("float.loss.mse", "loss_mse", "-", [("pred", f"{L}mse_pred.npy"), ("target", f"{L}mse_target.npy")],
          [("grad", f"{L}d_mse.npy")])
for k, n in enumerate(["real", "fake", "gen"]):
    float_vec(f"float.loss.san_{n}", "loss_san", "-", [("fun", f"{L}san_fun.npy"), ("dir", f"{L}san_dir.npy")],
              [("dfun", f"{L}d_fun_san_{n}.npy"), ("ddir", f"{L}d_dir_san_{n}.npy")], params=f"kind={k}")

O = "ref/optim/"
# five AdamW steps of torch.optim.AdamW (lr 2e-4, betas 0.9 / 0.99, eps 1e-8, weight decay 0.01)
float_vec("float.optim.adamw", "adamw", "-", [("p0", f"{O}adamw_p0.npy"), ("grads", f"{O}adamw_grads.npy")],
          [("params", f"{O}adamw_params.npy"), ("m", f"{O}adamw_m.npy"), ("v", f"{O}adamw_v.npy")],
          params="lr=2e-4,beta1=0.9,beta2=0.99,eps=1e-8,wd=0.01", tol=("1e-07", "2e-05"))
# (explicit tolerance: one update moves a parameter by ~2e-4 of itself, so a scale-based
#  atol would hide a wrong step; rtol 2e-5 does not, and float32 state keeps 1e-6)

# ---- fixed-point kernels: vectors/fixed/kernels/MANIFEST.tsv ----------------
FK = "fixed/kernels/"
fixed_rounding = set()
with open(os.path.join(ROOT, FK, "MANIFEST.tsv")) as f:
    for line in f:
        if line.startswith("#") or not line.strip():
            continue
        vid, kernel, n_in, rounding, version = line.rstrip("\n").split("\t")[:5]
        fixed_rounding.add(rounding)
        ins = [("params", f"{FK}{vid}.params.npy")] + [(f"in{i}", f"{FK}{vid}.in{i}.npy") for i in range(int(n_in))]
        add("fixed.kernel." + vid, "fixed", kernel, "-", "exact", "0", "0", rounding, None, ins,
            [("out", f"{FK}{vid}.out.npy")])

# ---- CLIP's text side: vectors/ref/clip/ (tools/make_clip_vectors.py, doc/text.md) ----
# the tokenizer with the real merges on the caption set (exact ids), and the
# small random text encoder against the PyTorch mirror (a whole network: 1e-4).
CL = "ref/clip/"
if exists(f"{CL}tokens.npy"):
    add("float.clip.tokenize", "float", "clip_tokenize", "-", "exact", "0", "0", FLOAT_ROUNDING, None,
        [("clip", f"{CL}tokenizer.safetensors"), ("captions", f"{CL}captions.npy")], [("tokens", f"{CL}tokens.npy")])
    add("float.clip.small_tokenize", "float", "clip_tokenize", "-", "exact", "0", "0", FLOAT_ROUNDING, None,
        [("clip", f"{CL}small.safetensors"), ("captions", f"{CL}small_captions.npy")],
        [("tokens", f"{CL}small_tokens.npy")])
    float_vec("float.clip.small_encode", "clip_encode", "-",
              [("clip", f"{CL}small.safetensors"), ("tokens", f"{CL}small_tokens.npy")],
              [("emb", f"{CL}small_emb.npy")], "stage")

# ---- fixed-point pipeline stages: vectors/fixed/<stage>/MANIFEST.tsv when they land ----
for group in sorted(os.listdir(os.path.join(ROOT, "fixed"))):
    man = os.path.join(ROOT, "fixed", group, "STAGES.tsv")
    if group == "kernels" or not os.path.exists(man):
        continue
    # columns: id stage model rounding params inputs(role=file,...) outputs(role=file,...)
    with open(man) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            vid, stage, model, rounding, params, ins, outs = line.rstrip("\n").split("\t")[:7]
            # a file of the group, or "/fixed/dit/small.q8": a path from the vectors root (a shared model)
            split = lambda s: [(r, p[1:] if p.startswith("/") else f"fixed/{group}/{p}")
                               for r, p in (x.split("=", 1) for x in s.split(","))]
            add(f"fixed.{group}.{vid}", "fixed", stage, model, "exact", "0", "0", rounding, params,
                split(ins), split(outs))

rows.sort(key=lambda r: (r[1] != "float", r[0]))
ids = [r[0] for r in rows]
assert len(ids) == len(set(ids)), "duplicate vector id"

# one line per group beside its directory: what every file of the group is
groups = {}
for r in rows:
    for col in (r[10], r[11]):
        if col == "-":
            continue
        for item in col.split(","):
            rel = item.split(":")[1]
            g = os.path.dirname(rel)
            groups.setdefault(g, set()).add((r[1], r[7], r[4]))
for g, info in sorted(groups.items()):
    lines = [f"mola-vectors format {FORMAT_VERSION} (doc/vectors.md); index: vectors/MANIFEST.tsv"]
    for engine, rounding, rule in sorted(info):
        lines.append(f"engine {engine}\trounding {rounding}\trule {rule}")
    with open(os.path.join(ROOT, g + ".format.txt"), "w", newline="\n") as f:
        f.write("\n".join(lines) + "\n")
# ---- every other file the suite ships: rows of stage "sha256" -------------
# (sub-manifests, format notes, test data the runner does not compare): the
# runner checks their SHA-256 and nothing else, so one changed byte in any
# file under vectors/ fails `mola conform` by name (doc/vectors.md "Shipped files").
listed = set()
for r in rows:
    for col in (r[10], r[11]):
        if col != "-":
            listed.update(item.split(":")[1] for item in col.split(","))
loose = {}
for d, dirs, names in os.walk(ROOT):
    dirs.sort()
    for name in sorted(names):
        rel = os.path.relpath(os.path.join(d, name), ROOT)
        if rel != "MANIFEST.tsv" and not rel.endswith(".tmp") and rel not in listed:
            loose.setdefault(os.path.dirname(rel), []).append(rel)
for g, paths in sorted(loose.items()):
    engine = "fixed" if g.split("/")[0] == "fixed" else "float"
    for k0 in range(0, len(paths), 12):  # CONFORM_MAX_FILES per row
        chunk = paths[k0:k0 + 12]
        gid = (g or "top").replace("/", ".")
        add(f"{engine}.files.{gid}.{k0 // 12:02d}", engine, "sha256", "-", "exact", "0", "0",
            FLOAT_ROUNDING if engine == "float" else "double-rounding-v1", None,
            [], [("file", p) for p in chunk])

rows.sort(key=lambda r: (r[1] != "float", r[0]))
ids = [r[0] for r in rows]
assert len(ids) == len(set(ids)), "duplicate vector id"

HEAD = ("# mola-vectors\t%d\tdoc/vectors.md\n" % FORMAT_VERSION +
        "# id\tengine\tstage\tmodel\trule\tatol\trtol\trounding\tversion\tparams\tinputs\toutputs\n")
with open(os.path.join(ROOT, "MANIFEST.tsv.tmp"), "w", newline="\n") as f:
    f.write(HEAD)
    for r in rows:
        f.write("\t".join(r) + "\n")
os.replace(os.path.join(ROOT, "MANIFEST.tsv.tmp"), os.path.join(ROOT, "MANIFEST.tsv"))

print(f"{ROOT}/MANIFEST.tsv: {sum(r[1] == 'float' for r in rows)} float, "
      f"{sum(r[1] == 'fixed' for r in rows)} fixed vectors")
