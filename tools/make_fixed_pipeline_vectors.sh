#!/bin/sh
# make_fixed_pipeline_vectors.sh [BUILD] — `make vectors` part: the pipeline-stage vectors of
# the integer engine, vectors/fixed/pipeline/ (decode, encode, denoiser calls without and with
# CFG, one guided DDIM step, a 5-step guided sampler, a whole short generation,
# recover_from_ric, the editing loss and gradient) on the small random model
# vectors/fixed/dit/small.q8 (tools/make_fixed_dit_vectors.sh; the manifest references it, no
# copy) with the text embedding vectors/ref/small/den_text.npy, L = 10.
# Builds tools/make_fixed_pipeline_vectors.c against BUILD's libraries (default build) and
# runs it; deterministic (integers only past the Q16 rounding of the embedding).
# Then `python3 tools/make_manifest.py vectors` adds the rows (fixed.pipeline.<id>, exact).
set -eu
build=${1:-build}
cc=${CC:-cc}
[ -f "$build/libmola_fixed.a" ] || { echo "build $build first (make BUILD=$build)" >&2; exit 2; }
out=vectors/fixed/pipeline
mkdir -p "$out" "$build/tools"
$cc -std=c11 -O2 -Wall -Wextra -D_POSIX_C_SOURCE=200809L -Iarch -Iref -Ifixed tools/make_fixed_pipeline_vectors.c \
  "$build/libmola_quant.a" "$build/libmola_ref.a" "$build/libmola_fixed.a" "$build/libmola_arch.a" $(pkg-config --libs openblas 2>/dev/null || echo -lopenblas) -lm -lpthread \
  -o "$build/tools/make_fixed_pipeline_vectors"
rm -f "$out"/*.npy "$out"/STAGES.tsv
"$build/tools/make_fixed_pipeline_vectors" vectors/fixed/dit/small.q8 /fixed/dit/small.q8 vectors/ref/small/den_text.npy \
  "$out" t2m-small 10
ls "$out" | wc -l
