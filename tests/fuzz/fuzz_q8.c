/* fuzz_q8.c — libFuzzer target for the .q8 model parser (fixed/model.c,
 * fxq_model_parse) and, on every image it accepts, the integer VAE
 * (fixed/vae.c) on a tiny latent and a tiny motion.
 *
 * The input is the whole file.  It is copied into a 16-byte aligned buffer
 * (the parser's contract: a .q8 image is parsed in place from aligned memory,
 * as a flash array is) of exactly its size, so ASan sees any read past the
 * end.  Whatever version the file claims, the parser decides: the target has
 * no knowledge of the format beyond the public contract of fixed/model.h.
 *
 * Properties checked beyond "no crash, no leak, no UB" (ASan/UBSan):
 *  - a rejection returns a non-empty, one-line message;
 *  - an accepted image passes mola_config_check, records its own size
 *    (file_bytes), has layer counts within MOLA_MAX_OPS, and parses again to
 *    the same struct (no hidden state);
 *  - the decoder (L = 1 and 2 latent frames) and the encoder (T = one and
 *    two latent factors of frames) accept an arena of exactly the size the
 *    model asks for (fxq_*_arena_size), refuse one 16 bytes smaller, and
 *    give the same output twice; the flag length is within [1, T];
 *  - an encoder-less image (MOLA_Q8_PART_VAE_DECODER, mola quantize
 *    --no-encoder) has no encoder layers and its encoder refuses to run (-1);
 *    its flash split (stats + encoder + decoder + denoiser bytes) adds up to
 *    weight_bytes in every accepted image;
 *  - with the text part (version 3, MOLA_Q8_PART_TEXT): fxq_text_encode on one
 *    token sequence with the same arena rules and determinism, ids out of range refused;
 *  - with a denoiser (version 2, MOLA_PART_DENOISER): one unconditional
 *    denoiser call at t = 999 and one guided call (cfg 11) at t = 0 on L = 1
 *    and 2 latent frames, with the same arena rules and determinism.
 *  - a version-3 image is accepted only with every CRC of its part table
 *    right (crc_checked 1): a mutated version-3 input mostly stops at a CRC,
 *    so the records behind them are fuzzed through the version-1 / -2 seeds
 *    (the same record parser, no CRC) and through resealed inputs: a
 *    version-3 input whose part sizes still tile it is resealed
 *    (fxq_model_seal) once and parsed again.
 * Output values are not checked (a fuzzed weight gives any s16): the
 * integer kernels saturate by design, what matters is no overflow UB.
 *
 * Also compiled into tests/test_fuzz_q8.c (FUZZ_Q8_NO_ENTRY), which replays
 * the seeds and tests/fuzz/regress/q8-* through q8_check.
 * fuzz-max-len: 262144
 */
// fuzz-sources: arch/mola_arch.c fixed/*.c
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "../../fixed/model.h"

/* Arenas above this are skipped (a valid image of a huge config would have to
 * hold its weights, so the input size bounds the config; this only keeps one
 * fuzz run fast). */
#define Q8_FUZZ_MAX_ARENA ((size_t)64 << 20)

static void *q8_alloc16(size_t n) { return aligned_alloc(16, (n + 16) / 16 * 16); }

/* Decode L latent frames: exact arena accepted, a smaller one refused, deterministic. */
static void q8_decode_check(const fxq_model *m, int L)
{
    const mola_config *c = &m->cfg;
    size_t need = fxq_decode_arena_size(m, L);
    if (need > Q8_FUZZ_MAX_ARENA) return;
    const int Z = c->latent_dim, T = L * mola_latent_factor(c), Cm = mola_motion_channels(c);
    int32_t *latent = q8_alloc16(sizeof(int32_t) * (size_t)Z * L); // latent (Z, L) Q16
    int16_t *motion = q8_alloc16(sizeof(int16_t) * (size_t)T * Cm);  // motion (T, Cm) s16
    int16_t *again = q8_alloc16(sizeof(int16_t) * (size_t)T * Cm);
    void *arena = q8_alloc16(need);
    if (!latent || !motion || !again || !arena) abort();
    /* a latent across the prior's range, both signs, +-3 in Q16 */
    for (int i = 0; i < Z * L; i++) latent[i] = (int32_t)((i * 7919 % 393217) - 196608);
    if (need >= 16 && fxq_vae_decode(m, motion, latent, L, arena, need - 16) != -1) abort();
    if (fxq_vae_decode(m, motion, latent, L, arena, need) != 0) abort();
    memset(arena, 0xA5, need); /* a stale arena must not change the result */
    if (fxq_vae_decode(m, again, latent, L, arena, need) != 0) abort();
    if (memcmp(motion, again, sizeof(int16_t) * (size_t)T * Cm)) abort();
    int len = fxq_flag_length(m, motion, T);
    if (len < 1 || len > T) abort();
    free(latent);
    free(motion);
    free(again);
    free(arena);
}

/* Encode T frames (a multiple of the latent factor). */
static void q8_encode_check(const fxq_model *m, int T)
{
    const mola_config *c = &m->cfg;
    size_t need = fxq_encode_arena_size(m, T);
    if (need > Q8_FUZZ_MAX_ARENA) return;
    const int Z = c->latent_dim, Lz = T / mola_latent_factor(c), Cm = mola_motion_channels(c);
    if (!fxq_has_encoder(m)) { /* --no-encoder image: refused, whatever the arena */
        int16_t *mo = q8_alloc16(sizeof(int16_t) * (size_t)T * Cm);
        int32_t *z = q8_alloc16(sizeof(int32_t) * (size_t)Z * Lz);
        void *a = q8_alloc16(need + 4096);
        if (!mo || !z || !a) abort();
        memset(mo, 0, sizeof(int16_t) * (size_t)T * Cm);
        if (fxq_vae_encode(m, z, NULL, mo, T, a, need + 4096) != -1) abort();
        free(mo);
        free(z);
        free(a);
        return;
    }
    int16_t *motion = q8_alloc16(sizeof(int16_t) * (size_t)T * Cm); // motion (T, Cm) s16
    int32_t *mu = q8_alloc16(sizeof(int32_t) * (size_t)Z * Lz);      // mu (Z, Lz) Q16
    int32_t *logvar = q8_alloc16(sizeof(int32_t) * (size_t)Z * Lz);
    int32_t *mu2 = q8_alloc16(sizeof(int32_t) * (size_t)Z * Lz);
    void *arena = q8_alloc16(need);
    if (!motion || !mu || !logvar || !mu2 || !arena) abort();
    /* full-scale s16 of both signs, the extremes included */
    for (int i = 0; i < T * Cm; i++) motion[i] = (int16_t)(i % 3 == 0 ? 32767 : i % 3 == 1 ? -32768 : i * 31);
    if (need >= 16 && fxq_vae_encode(m, mu, logvar, motion, T, arena, need - 16) != -1) abort();
    if (fxq_vae_encode(m, mu, logvar, motion, T, arena, need) != 0) abort();
    memset(arena, 0x5A, need);
    if (fxq_vae_encode(m, mu2, NULL, motion, T, arena, need) != 0) abort();
    if (memcmp(mu, mu2, sizeof(int32_t) * (size_t)Z * Lz)) abort();
    free(motion);
    free(mu);
    free(logvar);
    free(mu2);
    free(arena);
}

/* The denoiser on L latent frames: unconditional at t = 999, guided (cfg 11) at t = 0. */
static void q8_dit_check(const fxq_model *m, int L)
{
    const mola_config *c = &m->cfg;
    size_t need = fxq_dit_arena_size(m, L);
    if (need > Q8_FUZZ_MAX_ARENA) return;
    const int Z = c->latent_dim, D = c->dit_dim;
    int32_t *z = q8_alloc16(sizeof(int32_t) * (size_t)Z * L);    // z (Z, L) Q16
    int32_t *text = q8_alloc16(sizeof(int32_t) * (size_t)D);     // text_emb (D) Q16
    int32_t *eps = q8_alloc16(sizeof(int32_t) * (size_t)Z * L);  // eps (Z, L) Q16
    int32_t *eps2 = q8_alloc16(sizeof(int32_t) * (size_t)Z * L);
    void *arena = q8_alloc16(need);
    if (!z || !text || !eps || !eps2 || !arena) abort();
    for (int i = 0; i < Z * L; i++) z[i] = (int32_t)((i * 40503 % 524289) - 262144); /* +-4 */
    for (int i = 0; i < D; i++) text[i] = (int32_t)((i * 2654435761u) % 131073) - 65536; /* +-1 */
    if (need >= 16 && fxq_dit_forward(m, eps, z, 999, NULL, L, arena, need - 16) != -1) abort();
    if (fxq_dit_forward(m, eps, z, 999, NULL, L, arena, need) != 0) abort();
    memset(arena, 0xC3, need);
    if (fxq_dit_forward(m, eps2, z, 999, NULL, L, arena, need) != 0) abort();
    if (memcmp(eps, eps2, sizeof(int32_t) * (size_t)Z * L)) abort();
    if (fxq_dit_guided(m, eps, z, 0, text, 11 << 16, L, arena, need) != 0) abort();
    free(z);
    free(text);
    free(eps);
    free(eps2);
    free(arena);
}

/* The text encoder (fixed/textenc.c) on a few token sequences: the exact arena
 * accepted, one 16 bytes smaller refused, the same integers twice, ids out of range
 * refused. */
static void q8_text_check(const fxq_model *m)
{
    const fxq_text *t = &m->text;
    const size_t need = fxq_text_arena_size(m);
    if (need > Q8_FUZZ_MAX_ARENA) return;
    const int D = m->cfg.dit_dim, n = t->max_tokens < 5 ? t->max_tokens : 5;
    int32_t ids[5], pos[5];
    int32_t *e1 = q8_alloc16(sizeof(int32_t) * (size_t)D), *e2 = q8_alloc16(sizeof(int32_t) * (size_t)D);
    void *arena = q8_alloc16(need);
    if (!e1 || !e2 || !arena) abort();
    for (int i = 0; i < n; i++) {
        ids[i] = (int32_t)((i * 7 + 1) % t->vocab);
        pos[i] = (int32_t)(i % t->pos_dim);
    }
    if (need >= 16 && fxq_text_encode(m, e1, ids, pos, n, arena, need - 16) != -1) abort();
    if (fxq_text_encode(m, e1, ids, pos, n, arena, need) != 0) abort();
    memset(arena, 0x3C, need);
    if (fxq_text_encode(m, e2, ids, pos, n, arena, need) != 0) abort();
    if (memcmp(e1, e2, sizeof(int32_t) * (size_t)D)) abort();
    ids[0] = t->vocab;
    if (fxq_text_encode(m, e1, ids, pos, n, arena, need) != -1) abort();
    free(e1);
    free(e2);
    free(arena);
}

/* 1: accepted and the VAE ran; 0: rejected with a message.  Aborts on a
 * broken property. */
static int q8_check(const uint8_t *data, size_t size)
{
    uint8_t *buf = q8_alloc16(size);
    if (!buf) abort();
    if (size) memcpy(buf, data, size);
    fxq_model m, m2;
    const char *err = fxq_model_parse(&m, buf, size);
    if (err) {
        if (!err[0] || strchr(err, '\n')) abort();
        free(buf);
        return 0;
    }
    if (mola_config_check(&m.cfg)) abort();
    if (m.file_bytes != size || m.weight_bytes > size) abort();
    if (m.n_enc < 0 || m.n_enc > MOLA_MAX_OPS || m.n_dec < 0 || m.n_dec > MOLA_MAX_OPS) abort();
    if (fxq_has_encoder(&m) != (m.n_enc >= 1) || (!fxq_has_encoder(&m) && (m.n_enc != 0 || m.enc_bytes != 0))) abort();
    if (m.stats_bytes + m.enc_bytes + m.dec_bytes + m.dit_bytes + m.text_bytes != m.weight_bytes) abort();
    if (!(m.parts & MOLA_Q8_PART_TEXT) && m.text_bytes != 0) abort();
    if (!(m.parts & MOLA_PART_DENOISER) && m.dit_bytes != 0) abort();
    if (fxq_model_parse(&m2, buf, size) || memcmp(&m, &m2, sizeof m)) abort();
    const int f = mola_latent_factor(&m.cfg);
    q8_decode_check(&m, 1);
    q8_decode_check(&m, 2);
    q8_encode_check(&m, f);
    q8_encode_check(&m, 2 * f);
    if (m.parts & MOLA_PART_DENOISER) {
        q8_dit_check(&m, 1);
        q8_dit_check(&m, 2);
    }
    if (m.parts & MOLA_Q8_PART_TEXT) q8_text_check(&m);
    free(buf);
    return 1;
}

/* A version-3 input refused (most mutations break a CRC) is resealed once when its
 * part table's sizes still tile it, so the mutated records are parsed too. */
static void q8_check_resealed(const uint8_t *data, size_t size)
{
    if (q8_check(data, size) || size < MOLA_Q8_HEADER_BYTES + MOLA_Q8_PART_TABLE_BYTES) return;
    const uint32_t v = (uint32_t)data[8] | (uint32_t)data[9] << 8 | (uint32_t)data[10] << 16 | (uint32_t)data[11] << 24;
    if (v != MOLA_Q8_VERSION) return;
    uint32_t pb[MOLA_Q8_N_PARTS];
    for (int i = 0; i < MOLA_Q8_N_PARTS; i++) {
        const uint8_t *p = data + MOLA_Q8_HEADER_BYTES + 8 * i;
        pb[i] = (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
    }
    uint8_t *c = malloc(size);
    if (!c) abort();
    memcpy(c, data, size);
    if (fxq_model_seal(c, size, pb) == 0) q8_check(c, size);
    free(c);
}

#ifndef FUZZ_Q8_NO_ENTRY
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    q8_check_resealed(data, size);
    return 0;
}
#endif
