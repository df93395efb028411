/* gen_main.c — a whole guided generation of the bundled model on a device of
 * cortexm/targets.tsv (qemu; cortexm/platform.h: semihosting or a bare-board UART) or
 * on the host (cortexm/plat_host.c), from the model's flash arrays.
 *
 * The model is the .q8 image as a const array (mola quantize --emit-c: mola_q8.c;
 * cortexm/gen_data.sh quantises with --no-encoder, the deployable image),
 * the text embedding, seed, length, steps and guidance come from gen_input.c
 * (cortexm/gen_data.sh).  The program parses the image in place (fxq_model_parse:
 * no copy, no malloc), runs fxq_generate (initial noise from the shared generator,
 * guided DDIM, integer decoder) in one static RAM pool, and prints
 *
 *   gen checksum latent H motion H all H
 *
 * the FNV-1a (32-bit) of the integer latent z_0 (Z, L) int32 followed by the
 * decoded motion (4L, C) int16, each value as its little-endian bytes — the
 * checksum tools compute from `mola generate --model M.q8 --raw-out`
 * (latent_q16.npy then motion_s16.npy), so device and host are compared integer
 * for integer.  Then the RAM used (arena + motion + latent) and, on a device under
 * `qemu -icount shift=0`, the instruction counts of the generation, of one
 * conditional denoiser call and of one decoder pass with their multiply-accumulate
 * counts (from the model's sizes) and instructions per MAC.
 *
 * Exit status 0 when the generation ran and (if gen_host_checksum is known) its
 * checksum equals the host's.  C99. */
#include <stdint.h>
#include <string.h>

#include "gen_input.h"
#include "mola_q8.h"
#include "model.h"
#include "platform.h"

/* One static pool for everything the generation writes: the arena, the motion
 * and the latent (the integer port's target, README "Status": the generation RAM of the bundled model <= 256 KiB). */
#ifndef GEN_POOL_BYTES
#define GEN_POOL_BYTES (256u * 1024u)
#endif
static uint64_t pool[GEN_POOL_BYTES / 8] __attribute__((aligned(16))); /* the arena must be 16-aligned */

/* ---- FNV-1a over little-endian bytes (byte-order independent) ---- */
static uint32_t fnv_bytes(uint32_t h, uint32_t v, int nbytes)
{
    for (int b = 0; b < nbytes; b++) h = (h ^ ((v >> (8 * b)) & 0xffu)) * 16777619u;
    return h;
}

/* decimal of a uint64_t without %llu (newlib-nano's printf has no long long) */
static const char *u64s(char *buf, uint64_t v)
{
    char t[24];
    int n = 0;
    do t[n++] = (char)('0' + (int)(v % 10u)), v /= 10u;
    while (v);
    for (int i = 0; i < n; i++) buf[i] = t[n - 1 - i];
    buf[n] = 0;
    return buf;
}

/* ---- instruction counts: the target's counter (cortexm/platform.h, the column counter
 * of cortexm/targets.tsv: SysTick on the Arm rows, minstret on RISC-V); under
 * qemu -icount shift=0 a deterministic count of executed instructions, not cycles of
 * real silicon.  The device builds (Arm, RISC-V) also measure the stack. */
#if defined(__arm__) || defined(__riscv)
#define ON_DEVICE 1
/* Stack high-water mark: paint STACK_PAINT bytes below the current stack pointer
 * before the generation, find the deepest overwritten word after it. */
#define STACK_PAINT (64u * 1024u)
#define PAINT 0x5AA5C33Cu
static uint32_t *paint_lo, *paint_hi;
static void __attribute__((noinline)) stack_paint(void)
{
    uint32_t here;
    paint_hi = (uint32_t *)(void *)((uintptr_t)&here & ~(uintptr_t)3) - 64; /* below this frame */
    paint_lo = paint_hi - STACK_PAINT / 4;
    for (volatile uint32_t *w = paint_lo; w < paint_hi; w++) *w = PAINT;
}
static uint32_t stack_used(void)
{
    const uint32_t *w = paint_lo;
    while (w < paint_hi && *w == PAINT) w++;
    return (uint32_t)((uintptr_t)paint_hi - (uintptr_t)w);
}
#else
#define ON_DEVICE 0
#endif

/* ---- multiply-accumulates of one denoiser call and one decoder pass ----
 * From the sizes (fixed/dit.c: N = L + 1 tokens, the global token first):
 * timestep MLP 2F D + D^2, global MLP 2 D^2, project_in L Z D, per block
 * N (3D^2 + D^2 + 2HD + HD) + 2 N^2 D (scores and P V), project_out L D Z. */
static uint64_t dit_macs(const mola_config *c, int L)
{
    const uint64_t D = (uint64_t)c->dit_dim, H = (uint64_t)c->ff_hidden, Z = (uint64_t)c->latent_dim;
    const uint64_t F = (uint64_t)c->n_fourier, N = (uint64_t)L + 1u;
    uint64_t m = 2u * F * D + D * D + 2u * D * D + (uint64_t)L * Z * D * 2u;
    m += (uint64_t)c->dit_depth * (N * (4u * D * D + 3u * H * D) + 2u * N * N * D);
    return m;
}
/* The decoder's convolutions along the arch layer list (mola_arch_vae_decoder). */
static uint64_t dec_macs(const mola_config *c, int L)
{
    mola_op ops[MOLA_MAX_OPS];
    const int n = mola_arch_vae_decoder(c, ops);
    uint64_t m = 0, T = (uint64_t)L;
    for (int i = 0; i < n; i++) {
        const mola_op *o = &ops[i];
        if (o->kind == MOLA_OP_CONV1D) {
            const int64_t span = (int64_t)o->dilation * (o->kernel - 1) + 1;
            const uint64_t To = (uint64_t)(((int64_t)T + 2 * o->pad - span) / o->stride + 1);
            m += (uint64_t)o->out_ch * (uint64_t)o->in_ch * (uint64_t)o->kernel * To;
            T = To;
        } else if (o->kind == MOLA_OP_RESBLOCK) {
            m += (uint64_t)o->out_ch * (uint64_t)o->in_ch * (3u + 1u) * T;
        } else if (o->kind == MOLA_OP_UPSAMPLE) {
            T *= 2u;
        }
    }
    return m;
}

int main(void)
{
    char b1[24], b2[24], b3[24];
    fxq_model m;
    /* The boot check: fxq_model_parse verifies the CRC-32 of the header and of every
     * part of a version-3 image before it reads a record (doc/fixed-point.md
     * "Integrity"); -DFXQ_SKIP_CRC on the library skips the CRCs (the count below
     * then is the parse alone). */
    const int timed = plat_counter_start() == 0;
    const uint64_t tb = plat_now();
    const char *err = fxq_model_parse(&m, mola_q8_model, mola_q8_model_size);
    const uint64_t n_boot = plat_instructions(tb);
    if (err) {
        plat_printf("gen FAIL: the flash image does not parse: %s\n", err);
        return 1;
    }
    const mola_config *c = &m.cfg;
    const int L = gen_L, Z = c->latent_dim, C = mola_motion_channels(c), T = 4 * L;
    if (!(m.parts & MOLA_PART_DENOISER) || gen_text_n != c->dit_dim) {
        plat_printf("gen FAIL: the model has no denoiser or the text embedding is not (%d)\n", c->dit_dim);
        return 1;
    }
    const size_t arena_bytes = (fxq_generate_arena_size(&m, L) + 15u) / 16u * 16u;
    const size_t motion_bytes = ((size_t)T * C * sizeof(int16_t) + 15u) / 16u * 16u;
    const size_t latent_bytes = ((size_t)Z * L * sizeof(int32_t) + 15u) / 16u * 16u;
    const size_t used = arena_bytes + motion_bytes + latent_bytes;
    plat_printf("gen model: %lu bytes of flash (.q8 version %d), latent %d x %d, motion %d x %d\n",
                (unsigned long)mola_q8_model_size, m.version, Z, L, T, C);
    plat_printf("gen input: \"%s\", seed %lu, %d DDIM steps, cfg_q16 %ld\n", gen_caption, (unsigned long)gen_seed,
                gen_steps, (long)gen_cfg_q16);
    plat_printf("gen RAM: arena %lu + motion %lu + latent %lu = %lu bytes (pool %lu)\n", (unsigned long)arena_bytes,
                (unsigned long)motion_bytes, (unsigned long)latent_bytes, (unsigned long)used,
                (unsigned long)sizeof pool);
    if (used > sizeof pool) {
        plat_printf("gen FAIL: needs %lu bytes of RAM, the pool has %lu (build with -DGEN_POOL_BYTES=...)\n",
                    (unsigned long)used, (unsigned long)sizeof pool);
        return 1;
    }
    uint8_t *p = (uint8_t *)pool;
    void *arena = p;
    int16_t *motion = (int16_t *)(void *)(p + arena_bytes);                 // (4L, C) s16
    int32_t *latent = (int32_t *)(void *)(p + arena_bytes + motion_bytes);  // (Z, L) Q16
    /* (the v6-M build traps unaligned accesses as an M0+ would: cortexm/startup.c) */
#if ON_DEVICE
    stack_paint();
#endif
    const uint64_t t0 = plat_now();
    if (fxq_generate(&m, motion, latent, gen_text_q16, L, gen_steps, gen_cfg_q16, gen_seed, NULL, arena,
                     arena_bytes)) {
        plat_printf("gen FAIL: fxq_generate rejected the sizes\n");
        return 1;
    }
    const uint64_t n_gen = plat_instructions(t0);
#if ON_DEVICE
    const uint32_t stk = stack_used();
    plat_printf("gen stack: %lu bytes below main's frame during fxq_generate (of %lu painted)\n", (unsigned long)stk,
                (unsigned long)STACK_PAINT);
#endif
    uint32_t hl = 2166136261u, hm = 2166136261u, ha = 2166136261u;
    for (int i = 0; i < Z * L; i++) {
        hl = fnv_bytes(hl, (uint32_t)latent[i], 4);
        ha = fnv_bytes(ha, (uint32_t)latent[i], 4);
    }
    for (int i = 0; i < T * C; i++) {
        hm = fnv_bytes(hm, (uint32_t)(uint16_t)motion[i], 2);
        ha = fnv_bytes(ha, (uint32_t)(uint16_t)motion[i], 2);
    }
    plat_printf("gen checksum latent %08lx motion %08lx all %08lx\n", (unsigned long)hl, (unsigned long)hm,
                (unsigned long)ha);
    int rc = 0;
    if (timed) {
        /* one conditional denoiser call at the first DDIM timestep, then one decoder
         * pass of z_0 (into the same motion buffer: the same integers again) */
        int ts[MOLA_T_SCHEDULE];
        mola_ddim_timesteps(gen_steps, ts);
        int32_t *eps = (int32_t *)arena; /* (Z, L) at the arena's start: the call's arena follows */
        const size_t off = latent_bytes;
        uint64_t t1 = plat_now();
        const int e1 = fxq_dit_forward(&m, eps, latent, ts[0], gen_text_q16, L, (uint8_t *)arena + off,
                                       arena_bytes - off);
        const uint64_t n_dit = plat_instructions(t1);
        t1 = plat_now();
        const int e2 = fxq_vae_decode(&m, motion, latent, L, arena, arena_bytes);
        const uint64_t n_dec = plat_instructions(t1);
        uint32_t h2 = 2166136261u;
        for (int i = 0; i < T * C; i++) h2 = fnv_bytes(h2, (uint32_t)(uint16_t)motion[i], 2);
        if (e1 || e2 || h2 != hm) {
            plat_printf("gen FAIL: the timed denoiser call / decode failed or decoded other integers\n");
            rc = 1;
        }
        const uint64_t md = dit_macs(c, L), mv = dec_macs(c, L);
        plat_printf("gen instructions: generation %s (%d guided steps + decode)\n", u64s(b1, n_gen), gen_steps);
        plat_printf("gen instructions: boot check %s (fxq_model_parse of %lu bytes, CRC-32 %s)\n", u64s(b1, n_boot),
                    (unsigned long)mola_q8_model_size, m.crc_checked ? "checked" : "skipped");
        plat_printf("gen instructions: denoiser call %s, %s MACs, %lu.%02lu instructions/MAC\n", u64s(b1, n_dit),
                    u64s(b2, md), (unsigned long)(n_dit * 100u / md / 100u), (unsigned long)(n_dit * 100u / md % 100u));
        plat_printf("gen instructions: decoder %s, %s MACs, %lu.%02lu instructions/MAC\n", u64s(b1, n_dec),
                    u64s(b3, mv), (unsigned long)(n_dec * 100u / mv / 100u), (unsigned long)(n_dec * 100u / mv % 100u));
    } else if (ON_DEVICE) {
        plat_printf("gen instructions: the counter does not count here (under qemu: -icount shift=0)\n");
    }
    if (gen_host_checksum) {
        const int same = gen_host_checksum == ha;
        plat_printf("gen host checksum %08lx: %s\n", (unsigned long)gen_host_checksum, same ? "same" : "DIFFERENT");
        if (!same) rc = 1;
    }
    plat_printf("gen %s\n", rc ? "FAIL" : "ok");
    return rc;
}
