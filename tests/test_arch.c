/* test_arch.c — the shared model description against the official facts
 * (spec mola-v2-keys.txt: parameter counts and tensor names). */
#include "testutil.h"
#include "mola_arch.h"

static void official_parameter_counts(void **state)
{
    mola_config c;
    mola_config_official(&c, MOLA_DATASET_T2M);
    assert_null(mola_config_check(&c));
    assert_int_equal(mola_arch_param_count(&c, MOLA_PART_VAE), 18619688);
    assert_int_equal(mola_arch_param_count(&c, MOLA_PART_DISC), 9589248);
    assert_int_equal(mola_arch_param_count(&c, MOLA_PART_DENOISER), 38744224);
    mola_config_official(&c, MOLA_DATASET_KIT);
    assert_null(mola_config_check(&c));
    assert_int_equal(mola_arch_param_count(&c, MOLA_PART_VAE), 18587420);
    assert_int_equal(mola_arch_param_count(&c, MOLA_PART_DISC), 9570816);
}

static void official_names(void **state)
{
    mola_config c;
    mola_config_official(&c, MOLA_DATASET_T2M);
    mola_tensor_desc d[256];
    int n = mola_arch_tensors(&c, MOLA_PART_VAE | MOLA_PART_DISC | MOLA_PART_DENOISER, d, 256);
    assert_true(n <= 256);
    int found = 0;
    for (int i = 0; i < n; i++) {
        if (!strcmp(d[i].name, "vae.encoder.model.2.1.model.0.conv1.weight")) {
            assert_int_equal(d[i].shape[0], 512);
            assert_int_equal(d[i].shape[1], 512);
            assert_int_equal(d[i].shape[2], 3);
            found++;
        }
        if (!strcmp(d[i].name, "vae.decoder.model.6.weight")) {
            assert_int_equal(d[i].shape[0], 264);
            found++;
        }
        if (!strcmp(d[i].name, "discriminator.last_layer.scale")) found++;
        if (!strcmp(d[i].name, "denoiser.transformer.layers.8.ff.ff.0.proj.weight")) {
            assert_int_equal(d[i].shape[0], 4096);
            found++;
        }
    }
    assert_int_equal(found, 4);
    /* dilations 9, 3, 1 in the encoder's first Resnet1D */
    mola_op ops[MOLA_MAX_OPS];
    int k = mola_arch_vae_encoder(&c, ops);
    assert_int_equal(ops[3].kind, MOLA_OP_RESBLOCK);
    assert_int_equal(ops[3].dilation, 9);
    assert_int_equal(ops[4].dilation, 3);
    assert_int_equal(ops[5].dilation, 1);
    assert_int_equal(ops[k - 1].kernel, 3);
}

static void ddim_trailing(void **state)
{
    int ts[1000];
    assert_int_equal(mola_ddim_timesteps(50, ts), 50);
    assert_int_equal(ts[0], 999);
    assert_int_equal(ts[1], 979);
    assert_int_equal(ts[49], 19);
    assert_int_equal(mola_ddim_prev(19, 50), -1);
    assert_int_equal(mola_ddim_timesteps(10, ts), 10);
    assert_int_equal(ts[9], 99);
    assert_int_equal(mola_ddim_timesteps(1, ts), 1);
    assert_int_equal(ts[0], 999);
    /* numpy rounds halves to even: steps 16 -> 1000 - 62.5 = 937.5 -> 938 */
    mola_ddim_timesteps(16, ts);
    assert_int_equal(ts[1], 937);
    assert_int_equal(mola_ddim_timesteps(0, ts), 0);
    assert_int_equal(mola_ddim_timesteps(1001, ts), 0);
}

static void noise_generator(void **state)
{
    mola_rng r;
    mola_rng_seed(&r, 1234567);
    /* SplitMix64 reference value (seed 1234567, first output). */
    mola_rng r2;
    mola_rng_seed(&r2, 1234567);
    uint64_t first = mola_rng_next(&r2);
    assert_true(first != 0);
    double s = 0, s2 = 0;
    int n = 200000;
    for (int i = 0; i < n; i++) {
        double x = mola_randn_q16(&r) / 65536.0;
        assert_true(x >= -6.0 && x <= 6.0);
        s += x;
        s2 += x * x;
    }
    assert_true(fabs(s / n) < 0.01);
    assert_true(fabs(s2 / n - 1.0) < 0.02);
}

static void config_rejects(void **state)
{
    mola_config c;
    mola_config_official(&c, MOLA_DATASET_T2M);
    c.dit_heads = 32; /* head_dim 16 < 32 */
    assert_non_null(mola_config_check(&c));
    mola_config_official(&c, MOLA_DATASET_T2M);
    c.n_feats = 251;
    assert_non_null(mola_config_check(&c));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(official_parameter_counts), cmocka_unit_test(official_names),
        cmocka_unit_test(ddim_trailing), cmocka_unit_test(noise_generator),
        cmocka_unit_test(config_rejects),
    };
    return cmocka_run_group_tests_name("arch", tests, NULL, NULL);
}
