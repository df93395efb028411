/* model_init.h — creating and writing MoLA model files (for the trainers).
 *
 * mola_model_init makes a model struct of ref/infer/model.h from a config alone,
 * with PyTorch's default initialisation drawn from the shared generator
 * (arch/mola_arch.h mola_rng), so the float trainers start from the same
 * distribution as the official PyTorch code; mola_model_save writes it (or a
 * loaded and trained model) in exactly the layout mola_model_load reads.
 */
#ifndef MOLA_MODEL_INIT_H
#define MOLA_MODEL_INIT_H

#include <stdint.h>

#include "infer/model.h"

/* A model of config c with the parts in `parts` (a MOLA_PART_* mask; the VAE
 * is always included), initialised as torch does (doc/model.md "Zero initialisation", the
 * official modules):
 *   Conv1d / Linear weight and bias: U(-1/sqrt(fan_in), 1/sqrt(fan_in)),
 *     fan_in = in_ch * kernel (conv) or in_features (linear)
 *     (kaiming_uniform(a = sqrt 5) and the default bias rule);
 *   SANConv1d: a Conv1d weight, then normalised per output channel with
 *     scale = its norm (so W_hat * scale is the Conv1d weight), bias = 0;
 *   timestep_features.weight: N(0, 1) (mola_randn_q16 / 65536);
 *   LayerNorm gamma 1, beta 0; rotary inv_freq = 1 / 10000^(2k/R);
 *   zero (doc/model.md "Zero initialisation"): preprocess_conv, postprocess_conv,
 *     every self_attn.to_out and ff.ff.2 (weight and bias).
 * Uniform draws are (mola_rng_next >> 40) / 2^24, in the order of
 * mola_arch_tensors and C order within a tensor.  mean = 0 and std = 1
 * (the caller sets the dataset's statistics).  m->path = "(new model)".
 * Returns 0, or -1 after mola_error (bad config, out of memory). */
int mola_model_init(mola_model *m, const mola_config *c, int parts, uint64_t seed);

/* The writable storage of tensor `name` (an official state-dict name of
 * mola_arch_tensors) of a model made by mola_model_init or mola_model_load
 * (the arena is the model's own heap memory); NULL when the model does not
 * hold it (a part that is absent or was not kept at load time). */
float *mola_model_tensor(mola_model *m, const char *name);

/* Write the parts `parts` (0: all of m->parts) of m to path (safetensors,
 * atomic: a temporary file renamed into place): the tensors of
 * mola_arch_tensors in their order, metadata "format" "mola-v2", "config"
 * (mola_config_json), "mean" / "std" (n_feats numbers, %.9g: float32
 * exact), plus n_extra extra metadata pairs extra[2i] = key, extra[2i+1] =
 * value (NULL for none; e.g. the training command).  mola_model_load reads
 * the file back bit-exactly.  -1 after mola_error naming the path or a
 * missing tensor. */
int mola_model_save(const mola_model *m, const char *path, int parts, const char *const *extra, int n_extra);

#endif
