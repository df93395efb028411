/* x86_icount.c — instructions of the integer engine's hot regions at one x86 SIMD level
 * (bench/x86_icount.sh; doc/performance.md "Integer engine against the float reference").
 *
 *   x86_icount MODEL.q8 TEXT_EMB.npy LEVEL [--trace [REGION,...]]
 *
 * Regions, each one noinline function (callgrind: --toggle-collect=icount_region_NAME):
 *   linear   one linear_s16 of the first block's ff_in on the first pass's tokens (the count
 *            check of the two counters: it is small enough to single-step at every level)
 *   denoise  one guided denoiser call (fxq_dit_guided: the conditional and the unconditional
 *            pass, the guidance) at the first DDIM timestep of seed 7's noise, L = 49 (196 frames)
 *   decode   fxq_vae_decode of the latent that call left
 * valgrind 3.19 decodes no AVX-512 and perf has no instruction counter on this virtual
 * machine, so --trace counts by single-stepping: the program forks, the child runs the
 * regions between raise(SIGSTOP) markers, the parent (ptrace) steps it through each region
 * named (all by default; the others run at full speed) and prints "region NAME instructions N".  A rep-prefixed string instruction counts once
 * per iteration there (as it does under callgrind).  With X86_ICOUNT_HIST=FILE the stepped
 * instruction addresses go to FILE, one "ADDRESS COUNT" line each, for a profile at level 2
 * (addr2line -f -e BINARY maps them to functions; the binary is not position independent
 * then only if built so: the addresses are printed relative to the program's load address,
 * PIE or not, as "0x..."; see bench/x86_icount.sh).  Linux x86-64 only. */
#define _GNU_SOURCE
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ptrace.h>
#include <sys/user.h>
#include <sys/wait.h>
#include <unistd.h>

#include "../fixed/fixed_kernels.h"
#include "mola_arch.h"
#include "model.h"
#include "../quant/quantize.h"

typedef struct {
    fxq_model q;
    int32_t *tq, *z, *eps;
    int16_t *motion, *x, *y;
    void *arena, *scratch;
    size_t asz;
    int L;
} ctx;

static int tracing;
static void mark(void)
{
    if (tracing) raise(SIGSTOP);
}

__attribute__((noinline)) void icount_region_linear(ctx *c)
{
    const fxq_linear *l = &c->q.dit.blocks[0].ff_in;
    const fx_linear_params p = {l->w, l->bias, l->mult, l->shift, -32768, 32767};
    linear_s16(c->y, c->x, &p, c->L + 1, c->q.cfg.dit_dim, 2 * c->q.cfg.ff_hidden, c->scratch);
}

__attribute__((noinline)) int icount_region_denoise(ctx *c, int t, int32_t cfg)
{
    return fxq_dit_guided(&c->q, c->eps, c->z, t, c->tq, cfg, c->L, c->arena, c->asz);
}

__attribute__((noinline)) int icount_region_decode(ctx *c)
{
    return fxq_vae_decode(&c->q, c->motion, c->eps, c->L, c->arena, c->asz);
}

static int run(ctx *c)
{
    const mola_config *cfg = &c->q.cfg;
    const int D = cfg->dit_dim, N = c->L + 1;
    for (int i = 0; i < N * D; i++) c->x[i] = (int16_t)((i * 7919) % 20001 - 10000);
    const int32_t g = mola_q16_of(cfg->guidance_x10 / 10.0);
    mark();
    icount_region_linear(c);
    mark();
    mark();
    const int rc = icount_region_denoise(c, MOLA_T_SCHEDULE - 1, g);
    mark();
    mark();
    const int rd = icount_region_decode(c);
    mark();
    return rc || rd;
}

/* The optional address histogram: open addressing on the instruction address. */
#define HIST_SIZE (1u << 20)
static unsigned long long *hist_addr, *hist_count;
static void hist_add(unsigned long long a)
{
    unsigned h = (unsigned)((a * 0x9E3779B97F4A7C15ull) >> 44) & (HIST_SIZE - 1u);
    while (hist_addr[h] && hist_addr[h] != a) h = (h + 1u) & (HIST_SIZE - 1u);
    hist_addr[h] = a;
    hist_count[h]++;
}

/* Step the child from one SIGSTOP to the next; the number of steps. */
static long long step_region(pid_t pid)
{
    long long n = 0;
    int st;
    for (;;) {
        if (hist_addr) {
            struct user_regs_struct regs;
            if (ptrace(PTRACE_GETREGS, pid, 0, &regs) == 0) hist_add(regs.rip);
        }
        if (ptrace(PTRACE_SINGLESTEP, pid, 0, 0) != 0) return -1;
        if (waitpid(pid, &st, 0) != pid || !WIFSTOPPED(st)) return -1;
        if (WSTOPSIG(st) == SIGSTOP) return n;
        n++;
    }
}

static int trace(ctx *c, const char *which)
{
    if (getenv("X86_ICOUNT_HIST")) {
        hist_addr = calloc(HIST_SIZE, sizeof *hist_addr);
        hist_count = calloc(HIST_SIZE, sizeof *hist_count);
    }
    const pid_t pid = fork();
    if (pid < 0) return 1;
    if (pid == 0) {
        tracing = 1;
        if (ptrace(PTRACE_TRACEME, 0, 0, 0) != 0) _exit(3);
        _exit(run(c));
    }
    static const char *const names[3] = {"linear", "denoise", "decode"};
    int st;
    for (int r = 0; r < 3; r++) {
        /* run to the region's opening mark (from the previous closing one), then step to its
         * closing mark; stepping or continuing from a SIGSTOP stop suppresses the signal */
        if (r > 0 && ptrace(PTRACE_CONT, pid, 0, 0) != 0) return 1;
        if (waitpid(pid, &st, 0) != pid || !WIFSTOPPED(st) || WSTOPSIG(st) != SIGSTOP) {
            fprintf(stderr, "x86_icount: the child did not stop at region %s\n", names[r]);
            return 1;
        }
        if (which && !strstr(which, names[r])) { /* not counted: run through it */
            if (ptrace(PTRACE_CONT, pid, 0, 0) != 0 || waitpid(pid, &st, 0) != pid || !WIFSTOPPED(st)) return 1;
            continue;
        }
        const long long n = step_region(pid);
        if (n < 0) {
            fprintf(stderr, "x86_icount: stepping region %s failed\n", names[r]);
            return 1;
        }
        printf("region %s instructions %lld\n", names[r], n);
        fflush(stdout);
    }
    const char *hf = getenv("X86_ICOUNT_HIST");
    if (hist_addr && hf) { /* addresses relative to the child's main executable mapping */
        char maps[64], line[512];
        unsigned long long base = 0;
        snprintf(maps, sizeof maps, "/proc/%d/maps", (int)pid);
        FILE *m = fopen(maps, "r");
        while (m && fgets(line, sizeof line, m))
            if (strstr(line, "bench_x86_icount") || strstr(line, "x86_icount")) {
                base = strtoull(line, NULL, 16);
                break;
            }
        if (m) fclose(m);
        FILE *o = fopen(hf, "w");
        for (unsigned i = 0; o && i < HIST_SIZE; i++)
            if (hist_addr[i]) fprintf(o, "0x%llx %llu\n", hist_addr[i] - base, hist_count[i]);
        if (o) fclose(o);
    }
    ptrace(PTRACE_CONT, pid, 0, 0);
    waitpid(pid, &st, 0);
    return WIFEXITED(st) ? WEXITSTATUS(st) : 1;
}

int main(int argc, char **argv)
{
    if (argc < 4) {
        fprintf(stderr, "usage: x86_icount MODEL.q8 TEXT_EMB.npy LEVEL [--trace]\n");
        return 2;
    }
    ctx c;
    memset(&c, 0, sizeof c);
    uint8_t *buf = NULL;
    if (mola_q8_load(argv[1], &c.q, &buf) || !(c.q.parts & MOLA_PART_DENOISER)) {
        fprintf(stderr, "x86_icount: %s: not a .q8 with a denoiser\n", argv[1]);
        return 2;
    }
    const mola_config *cfg = &c.q.cfg;
    float *emb = NULL;
    if (mola_read_text_emb(argv[2], cfg, 1, &emb)) {
        fprintf(stderr, "x86_icount: %s: not a text embedding\n", argv[2]);
        return 2;
    }
    const int level = atoi(argv[3]);
    if (fx_x86_set_level(level) != level) {
        fprintf(stderr, "x86_icount: level %d is not available here\n", level);
        return 2;
    }
    c.L = mola_latent_frames(cfg, 196);
    const int D = cfg->dit_dim, N = c.L + 1, Z = cfg->latent_dim;
    const size_t n = (size_t)Z * c.L, T = (size_t)c.L * mola_latent_factor(cfg);
    c.asz = fxq_generate_arena_size(&c.q, c.L);
    c.arena = aligned_alloc(64, (c.asz + 63) / 64 * 64);
    c.scratch = aligned_alloc(64, linear_s16_buffer_size(N, D, 2 * cfg->ff_hidden) + 64);
    c.tq = calloc((size_t)D, sizeof(int32_t));
    c.z = calloc(n, sizeof(int32_t));
    c.eps = calloc(n, sizeof(int32_t));
    c.motion = calloc(T * (size_t)mola_motion_channels(cfg), sizeof(int16_t));
    c.x = calloc((size_t)N * D, sizeof(int16_t));
    c.y = calloc((size_t)N * 2 * cfg->ff_hidden, sizeof(int16_t));
    if (!c.arena || !c.scratch || !c.tq || !c.z || !c.eps || !c.motion || !c.x || !c.y) return 1;
    for (int i = 0; i < D; i++) c.tq[i] = mola_q16_of(emb[i]);
    mola_rng rng;
    mola_rng_seed(&rng, 7);
    for (size_t i = 0; i < n; i++) c.z[i] = mola_randn_q16(&rng);
    return argc > 4 && !strcmp(argv[4], "--trace") ? trace(&c, argc > 5 ? argv[5] : NULL) : run(&c);
}
