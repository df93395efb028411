/* model.c — parsing a .q8 model in place (doc/fixed-point.md "The .q8 file").
 *
 * The file is a 128-byte header and a sequence of records, each a 16-byte
 * record header {tag, element bytes, count, sequence number} and its data
 * padded to 16 bytes.  The parser walks the arch layer lists and takes the
 * records in the order the quantiser (quant/quantize.c) wrote them, checking
 * every tag, element size and count against the config: the file carries
 * no names, the architecture is arch/mola_arch.h.  C99, no allocation.
 */
#include <string.h>

#include "fixed_kernels.h"
#include "model.h"
#include "requant.h"

typedef struct {
    const uint8_t *buf;
    size_t n, pos;
    uint32_t seq;
    const char *err;
} reader;

static uint32_t rd32(const uint8_t *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

/* Take the next record: tag, element size, count must match; returns its data. */
static const void *take(reader *r, uint32_t tag, uint32_t esize, uint32_t count)
{
    if (r->err) return NULL;
    if (r->n - r->pos < 16) {
        r->err = "truncated: a record is missing";
        return NULL;
    }
    const uint8_t *h = r->buf + r->pos;
    if (rd32(h) != tag) {
        r->err = "record out of order (unexpected tag)";
        return NULL;
    }
    if (rd32(h + 4) != esize || rd32(h + 8) != count) {
        r->err = "record of the wrong size for the config";
        return NULL;
    }
    if (rd32(h + 12) != r->seq) {
        r->err = "record sequence number out of order";
        return NULL;
    }
    uint64_t bytes = (uint64_t)esize * count, padded = (bytes + 15) / 16 * 16;
    if ((uint64_t)(r->n - r->pos - 16) < padded) {
        r->err = "truncated record data";
        return NULL;
    }
    const void *d = h + 16;
    r->pos += 16 + (size_t)padded;
    r->seq++;
    return d;
}

static int shift_ok(int32_t e) { return e >= -31 && e <= 30; }
static int mult_ok(int32_t m) { return m >= 0; }

/* lo..hi: the output range the conv may clamp to (int16, or int32 for a Q16 head) */
static void check_conv(reader *r, const fxq_conv *c, int cout, int32_t lo, int32_t hi)
{
    if (r->err) return;
    if (c->act_min < lo || c->act_max > hi || c->act_min > c->act_max) {
        r->err = "conv clamp out of range";
        return;
    }
    for (int o = 0; o < cout; o++)
        if (!mult_ok(c->mult[o]) || !shift_ok(c->shift[o])) {
            r->err = "conv multiplier or shift out of range";
            return;
        }
}

static void conv_scalars(fxq_conv *c, const int32_t *p)
{
    c->act_min = p[0];
    c->act_max = p[1];
}

static void act_scalars(reader *r, fxq_act *a, const int32_t *p)
{
    a->leaky = p[0];
    a->m_neg = p[1];
    a->e_neg = p[2];
    if (!r->err && ((a->leaky != 0 && a->leaky != 1) || !mult_ok(a->m_neg) || !shift_ok(a->e_neg)))
        r->err = "activation parameters out of range";
}

/* Biases must leave room for the accumulator: |acc| < Cin K 2^22 < 2^42 for
 * every layer the config allows, so |bias| <= 2^62 keeps acc + bias inside
 * int64 (a hostile file with bias -2^63 would overflow it: fuzz finding
 * q8-bias-overflow, doc/reliability.md). */
#define FXQ_BIAS_MAX ((int64_t)1 << 62)
static void check_bias(reader *r, const int64_t *bias, int n)
{
    for (int o = 0; bias && o < n && !r->err; o++)
        if (bias[o] > FXQ_BIAS_MAX || bias[o] < -FXQ_BIAS_MAX) r->err = "bias out of range (|bias| > 2^62)";
}

/* The arrays of one conv: weight (Cout, Cin, K) i8, bias (Cout) i64, mult, shift (Cout) i32. */
static void conv_arrays(reader *r, fxq_conv *c, int cin, int cout, int k)
{
    c->w = take(r, 'W', 1, (uint32_t)cout * (uint32_t)cin * (uint32_t)k);
    c->bias = take(r, 'B', 8, (uint32_t)cout);
    c->mult = take(r, 'M', 4, (uint32_t)cout);
    c->shift = take(r, 'S', 4, (uint32_t)cout);
    check_bias(r, c->bias, cout);
}

/* lo..hi: output range of a plain conv (int16 inside, int32 for the Q16 heads) */
static void parse_layer(reader *r, fxq_layer *l, const mola_op *op, int32_t lo, int32_t hi)
{
    memset(l, 0, sizeof *l);
    l->op = *op;
    const int32_t *p = take(r, 'P', 4, MOLA_Q8_PARAMS);
    if (!p) return;
    if (p[0] != (int32_t)op->kind) {
        r->err = "layer record of another op kind";
        return;
    }
    switch (op->kind) {
    case MOLA_OP_CONV1D:
        conv_scalars(&l->conv, p + 1);
        conv_arrays(r, &l->conv, op->in_ch, op->out_ch, op->kernel);
        check_conv(r, &l->conv, op->out_ch, lo, hi);
        break;
    case MOLA_OP_ACT:
        act_scalars(r, &l->act, p + 5);
        break;
    case MOLA_OP_RESBLOCK:
        conv_scalars(&l->conv, p + 1);
        act_scalars(r, &l->act, p + 5);
        conv_scalars(&l->conv2, p + 11);
        act_scalars(r, &l->act2, p + 15);
        l->add.a_m = p[21];
        l->add.a_e = p[22];
        l->add.b_m = p[23];
        l->add.b_e = p[24];
        l->add.out_m = p[25];
        l->add.out_e = p[26];
        conv_arrays(r, &l->conv, op->in_ch, op->in_ch, 3);
        conv_arrays(r, &l->conv2, op->in_ch, op->in_ch, 1);
        check_conv(r, &l->conv, op->in_ch, -32768, 32767);
        check_conv(r, &l->conv2, op->in_ch, -32768, 32767);
        if (!r->err && (l->add.a_m < 0 || l->add.b_m < 0 || l->add.out_m < 0 || !shift_ok(l->add.a_e) ||
                        !shift_ok(l->add.b_e) || !shift_ok(l->add.out_e)))
            r->err = "residual add parameters out of range";
        break;
    case MOLA_OP_UPSAMPLE:
        break;
    case MOLA_OP_SANCONV:
        r->err = "a SAN conv in an inference layer list";
        break;
    }
}

static void parse_head(reader *r, fxq_head *h, const mola_op *op, int32_t lo, int32_t hi)
{
    if (op->kind != MOLA_OP_CONV1D) {
        if (!r->err) r->err = "a head that is not a conv";
        return;
    }
    parse_layer(r, &h->l, op, lo, hi);
    uint32_t n = (uint32_t)op->out_ch;
    h->scale_m = take(r, 'H', 4, n);
    h->scale_e = take(r, 'H', 4, n);
    if (r->err) return;
    for (uint32_t i = 0; i < n && !r->err; i++)
        if (h->scale_m[i] < 0) r->err = "head scale out of range";
}

/* ---- the denoiser's records (version 2; quant/quantize.c dit_records) ------ */

static void check_ms(reader *r, int32_t m_, int32_t e, const char *what)
{
    if (!r->err && (!mult_ok(m_) || !shift_ok(e))) r->err = what;
}

/* W (Dout*Din) i8, [B (Dout) i64], M, S (Dout) i32 */
static void parse_linear(reader *r, fxq_linear *l, int din, int dout, int has_bias)
{
    l->w = take(r, 'W', 1, (uint32_t)dout * (uint32_t)din);
    l->bias = has_bias ? take(r, 'B', 8, (uint32_t)dout) : NULL;
    l->mult = take(r, 'M', 4, (uint32_t)dout);
    l->shift = take(r, 'S', 4, (uint32_t)dout);
    check_bias(r, l->bias, dout);
    for (int o = 0; o < dout && !r->err; o++)
        check_ms(r, l->mult[o], l->shift[o], "denoiser linear multiplier or shift out of range");
}

static void parse_ln(reader *r, fxq_ln *ln, const int32_t *p, int D)
{
    ln->eps_q = p[0];
    ln->mult = p[1];
    ln->shift = p[2];
    ln->gamma = take(r, 'G', 2, (uint32_t)D);
    ln->beta = take(r, 'B', 8, (uint32_t)D);
    check_bias(r, ln->beta, D);
    if (!r->err && (ln->eps_q < 0 || ln->eps_q > (1 << 20))) r->err = "layernorm eps out of range";
    check_ms(r, ln->mult, ln->shift, "layernorm multiplier out of range");
}

static void silu_scalars(reader *r, fxq_silu *s, const int32_t *p)
{
    s->t_m = p[0];
    s->t_e = p[1];
    s->y_m = p[2];
    s->y_e = p[3];
    check_ms(r, s->t_m, s->t_e, "silu parameters out of range");
    check_ms(r, s->y_m, s->y_e, "silu parameters out of range");
}

static void add_scalars(reader *r, fxq_add *a, const int32_t *p)
{
    a->a_m = p[0];
    a->a_e = p[1];
    a->b_m = p[2];
    a->b_e = p[3];
    a->out_m = p[4];
    a->out_e = p[5];
    check_ms(r, a->a_m, a->a_e, "residual add parameters out of range");
    check_ms(r, a->b_m, a->b_e, "residual add parameters out of range");
    check_ms(r, a->out_m, a->out_e, "residual add parameters out of range");
}

/* The order of doc/fixed-point.md "The .q8 file (version 2)". */
static void parse_dit(reader *r, fxq_dit *d, const mola_config *c)
{
    const int D = c->dit_dim, F = c->n_fourier, H = c->ff_hidden, Z = c->latent_dim, R = mola_rotary_dim(c);
    const int32_t *p = take(r, 'P', 4, MOLA_Q8_PARAMS);
    if (!p) return;
    if (p[0] != FXQ_DIT_KIND_GLOBAL) {
        r->err = "denoiser record of another kind";
        return;
    }
    d->text_m = p[1];
    d->text_e = p[2];
    d->z_m = p[3];
    d->z_e = p[4];
    check_ms(r, d->text_m, d->text_e, "denoiser input scales out of range");
    check_ms(r, d->z_m, d->z_e, "denoiser input scales out of range");
    silu_scalars(r, &d->t_silu, p + 5);
    silu_scalars(r, &d->g_silu, p + 9);
    add_scalars(r, &d->glob_add, p + 13);
    d->fourier_q26 = take(r, 'T', 4, (uint32_t)F);
    d->rot_inc = take(r, 'T', 4, (uint32_t)(R / 2));
    d->sqrt_ab_q30 = take(r, 'T', 4, MOLA_T_SCHEDULE);
    d->sqrt_1mab_q30 = take(r, 'T', 4, MOLA_T_SCHEDULE);
    d->inv_sqrt_ab_q26 = take(r, 'T', 4, MOLA_T_SCHEDULE);
    for (int t = 0; t < MOLA_T_SCHEDULE && !r->err; t++)
        if (d->sqrt_ab_q30[t] < 0 || d->sqrt_ab_q30[t] > (1 << 30) || d->sqrt_1mab_q30[t] < 0 ||
            d->sqrt_1mab_q30[t] > (1 << 30) || d->inv_sqrt_ab_q26[t] < (1 << 26))
            r->err = "noise schedule table out of range";
    parse_linear(r, &d->t1, 2 * F, D, 1);
    parse_linear(r, &d->t2, D, D, 1);
    parse_linear(r, &d->g1, D, D, 0);
    parse_linear(r, &d->g2, D, D, 0);
    parse_linear(r, &d->proj_in, Z, D, 0);
    for (int k = 0; k < c->dit_depth && !r->err; k++) {
        fxq_dit_block *b = &d->blocks[k];
        p = take(r, 'P', 4, MOLA_Q8_PARAMS);
        if (!p) return;
        if (p[0] != FXQ_DIT_KIND_BLOCK) {
            r->err = "denoiser block record of another kind";
            return;
        }
        parse_ln(r, &b->ln1, p + 1, D);
        parse_linear(r, &b->qkv, D, 3 * D, 0);
        b->sm_m = p[4];
        b->sm_e = p[5];
        b->av_m = p[6];
        b->av_e = p[7];
        check_ms(r, b->sm_m, b->sm_e, "attention parameters out of range");
        check_ms(r, b->av_m, b->av_e, "attention parameters out of range");
        if (!r->err && b->sm_m <= 0) r->err = "attention parameters out of range";
        parse_linear(r, &b->out, D, D, 0);
        add_scalars(r, &b->add1, p + 8);
        parse_ln(r, &b->ln2, p + 14, D);
        parse_linear(r, &b->ff_in, D, 2 * H, 1);
        silu_scalars(r, &b->sw, p + 17);
        parse_linear(r, &b->ff_out, H, D, 1);
        add_scalars(r, &b->add2, p + 21);
    }
    parse_linear(r, &d->proj_out, D, Z, 0);
}

/* ---- integrity (version 3; doc/fixed-point.md "Integrity") --------------- */

static const char *const part_names[MOLA_Q8_N_PARTS + 1] = { "statistics", "encoder", "decoder", "denoiser", "text",
                                                             "header" };
const char *fxq_part_name(int i) { return i >= 0 && i <= MOLA_Q8_N_PARTS ? part_names[i] : "?"; }

static void wr32(uint8_t *p, uint32_t v)
{
    for (int j = 0; j < 4; j++) p[j] = (uint8_t)(v >> (8 * j));
}

int fxq_model_seal(uint8_t *img, size_t n, const uint32_t *part_bytes)
{
    const size_t first = MOLA_Q8_HEADER_BYTES + MOLA_Q8_PART_TABLE_BYTES;
    if (n < first) return -1;
    size_t at = first;
    for (int i = 0; i < MOLA_Q8_N_PARTS; i++) {
        if (part_bytes[i] > n - at) return -1;
        wr32(img + MOLA_Q8_HEADER_BYTES + 8 * i, part_bytes[i]);
        wr32(img + MOLA_Q8_HEADER_BYTES + 8 * i + 4, mola_crc32(0, img + at, part_bytes[i]));
        at += part_bytes[i];
    }
    if (at != n) return -1;
    wr32(img + MOLA_Q8_HEADER_CRC_AT, mola_crc32(0, img, MOLA_Q8_HEADER_CRC_AT));
    return 0;
}

/* The part table of a version-3 image: the header's CRC first (it covers the
 * config, the sizes and the CRCs of the parts), then every part's CRC over its
 * bytes, before any record is read: a flipped bit anywhere is refused by the
 * name of the part that holds it.  -DFXQ_SKIP_CRC (a device's boot-time option)
 * keeps the size checks and skips the two CRC passes. */
static const char *check_table(fxq_model *m, const uint8_t *buf, size_t n, uint32_t *part_bytes)
{
    const size_t first = MOLA_Q8_HEADER_BYTES + MOLA_Q8_PART_TABLE_BYTES;
    if (n < first) return "truncated: no part table";
#ifndef FXQ_SKIP_CRC
    if (mola_crc32(0, buf, MOLA_Q8_HEADER_CRC_AT) != rd32(buf + MOLA_Q8_HEADER_CRC_AT))
        return "part header: CRC mismatch";
#endif
    for (size_t i = MOLA_Q8_HEADER_BYTES + 8 * MOLA_Q8_N_PARTS; i < MOLA_Q8_HEADER_CRC_AT; i++)
        if (buf[i] != 0) return "part table: reserved bytes not zero";
    size_t at = first;
    for (int i = 0; i < MOLA_Q8_N_PARTS; i++) {
        part_bytes[i] = rd32(buf + MOLA_Q8_HEADER_BYTES + 8 * i);
        m->part_crc[i] = rd32(buf + MOLA_Q8_HEADER_BYTES + 8 * i + 4);
        if (part_bytes[i] > n - at) return "part table: the parts do not fit in the file";
        at += part_bytes[i];
    }
    if (at != n) return "file size does not match the part table (truncated or padded)";
#ifndef FXQ_SKIP_CRC
    static const char *const bad[MOLA_Q8_N_PARTS] = { "part statistics: CRC mismatch", "part encoder: CRC mismatch",
                                                      "part decoder: CRC mismatch", "part denoiser: CRC mismatch",
                                                      "part text: CRC mismatch" };
    at = first;
    for (int i = 0; i < MOLA_Q8_N_PARTS; i++) {
        if (mola_crc32(0, buf + at, part_bytes[i]) != m->part_crc[i]) return bad[i];
        at += part_bytes[i];
    }
    m->crc_checked = 1;
#endif
    return NULL;
}

/* The text part (version 3, MOLA_Q8_PART_TEXT; quant/quantize.c text_records):
 * P, V words, E word table, E pos table, E h0, per direction gi W B M S and
 * gh W B M S, lin1 W B M S, LN G B, lin2 W B M S. */
static void parse_text(reader *r, fxq_text *t, const mola_config *c)
{
    const int32_t *p = take(r, 'P', 4, MOLA_Q8_PARAMS);
    if (!p) return;
    if (p[0] != FXQ_TEXT_KIND) {
        r->err = "text record of another kind";
        return;
    }
    t->vocab = p[1];
    t->word_dim = p[2];
    t->pos_dim = p[3];
    t->hidden = p[4];
    t->max_tokens = p[5];
    if (t->vocab < 3 || t->vocab > 65536 || t->word_dim < 1 || t->word_dim > 1024 || t->pos_dim < 1 ||
        t->pos_dim > 64 || t->hidden < 1 || t->hidden > MOLA_Q8_MAX_TEXT_HIDDEN || t->max_tokens < 2 ||
        t->max_tokens > MOLA_Q8_MAX_TEXT_TOKENS || p[15] < t->vocab || p[15] > (1 << 24)) {
        r->err = "text encoder sizes out of range";
        return;
    }
    t->sig_m = p[6];
    t->sig_e = p[7];
    t->tanh_m = p[8];
    t->tanh_e = p[9];
    t->leaky_m = p[13];
    t->leaky_e = p[14];
    check_ms(r, t->sig_m, t->sig_e, "text encoder gate parameters out of range");
    check_ms(r, t->tanh_m, t->tanh_e, "text encoder gate parameters out of range");
    check_ms(r, t->leaky_m, t->leaky_e, "text encoder activation parameters out of range");
    const int W = t->word_dim, H = t->hidden, D = c->dit_dim;
    t->words_bytes = (size_t)p[15];
    t->words = take(r, 'V', 1, (uint32_t)p[15]);
    if (r->err) return;
    int nw = 0, empty = 0; /* exactly vocab non-empty NUL-terminated words */
    for (size_t i = 0; i < t->words_bytes; i++)
        if (t->words[i] == 0) {
            if (i == 0 || t->words[i - 1] == 0) empty = 1;
            nw++;
        }
    if (empty || nw != t->vocab || t->words[t->words_bytes - 1] != 0) {
        r->err = "text encoder vocabulary malformed";
        return;
    }
    t->word_tab = take(r, 'E', 2, (uint32_t)t->vocab * (uint32_t)W);
    t->pos_tab = take(r, 'E', 2, (uint32_t)t->pos_dim * (uint32_t)W);
    t->h0 = take(r, 'E', 2, (uint32_t)(2 * H));
    for (int d = 0; d < 2; d++) {
        parse_linear(r, &t->gi[d], W, 3 * H, 1);
        parse_linear(r, &t->gh[d], H, 3 * H, 1);
    }
    parse_linear(r, &t->lin1, 2 * H, H, 1);
    parse_ln(r, &t->ln, p + 10, H);
    parse_linear(r, &t->lin2, H, D, 1);
}

const char *fxq_model_parse(fxq_model *m, const uint8_t *buf, size_t n)
{
    memset(m, 0, sizeof *m);
    if (!buf || ((uintptr_t)buf % MOLA_Q8_ALIGN) != 0) return "buffer not 16-byte aligned";
    if (n < MOLA_Q8_HEADER_BYTES || memcmp(buf, MOLA_Q8_MAGIC, 8) != 0) return "not a .q8 model (bad magic)";
    const uint32_t version = rd32(buf + 8);
    if (version != MOLA_Q8_VERSION && version != MOLA_Q8_VERSION_NO_CRC && version != MOLA_Q8_VERSION_VAE_ONLY)
        return "unsupported .q8 version";
    uint32_t part_bytes[MOLA_Q8_N_PARTS] = { 0 };
    m->records_at = MOLA_Q8_HEADER_BYTES;
    if (version == MOLA_Q8_VERSION) {
        const char *bad = check_table(m, buf, n, part_bytes);
        if (bad) return bad;
        m->records_at = MOLA_Q8_HEADER_BYTES + MOLA_Q8_PART_TABLE_BYTES;
    }
    if (rd32(buf + 12) != MOLA_FIXED_ROUNDING_ID) return "made for another rounding mode";
    if (rd32(buf + 16) != n) return "file size does not match the header (truncated or padded)";
    m->version = (int)version;
    m->parts = s32_from_u32(rd32(buf + 20)); /* any 32 bits: checked against the masks below */
    const int has_text = (m->parts & MOLA_Q8_PART_TEXT) != 0;
    if (has_text && (version != MOLA_Q8_VERSION || !(m->parts & MOLA_PART_DENOISER)))
        return "unknown parts mask (the text encoder needs version 3 and the denoiser)";
    m->parts &= ~MOLA_Q8_PART_TEXT; /* the checks below are the version-2 masks */
    if (version == MOLA_Q8_VERSION_VAE_ONLY && m->parts != MOLA_PART_VAE)
        return "unknown parts mask (version 1 holds the VAE only)";
    if (version != MOLA_Q8_VERSION_VAE_ONLY && m->parts != MOLA_PART_VAE && m->parts != (MOLA_PART_VAE | MOLA_PART_DENOISER) &&
        m->parts != MOLA_Q8_PART_VAE_DECODER && m->parts != (MOLA_Q8_PART_VAE_DECODER | MOLA_PART_DENOISER))
        return "unknown parts mask (VAE or VAE decoder, with or without the denoiser)";
    int32_t cf[18];
    for (int i = 0; i < 18; i++) cf[i] = s32_from_u32(rd32(buf + 32 + 4 * i)); /* little-endian int32 */
    mola_config *c = &m->cfg;
    c->flag_threshold_x1000 = 0; /* not in the header: the length rule is flag_end_q (the quantiser's) */
    c->dataset = cf[0];
    c->n_joints = cf[1];
    c->n_feats = cf[2];
    c->encoder_input = cf[3];
    c->latent_dim = cf[4];
    c->width = cf[5];
    c->down_t = cf[6];
    c->depth = cf[7];
    c->dilation_growth = cf[8];
    c->vae_act = cf[9];
    c->dit_dim = cf[10];
    c->dit_depth = cf[11];
    c->dit_heads = cf[12];
    c->ff_hidden = cf[13];
    c->n_fourier = cf[14];
    c->max_frames = cf[15];
    c->min_frames = cf[16];
    c->guidance_x10 = cf[17];
    const char *bad = mola_config_check(c);
    if (bad) return bad;

    reader r = { buf, n, m->records_at, 0, NULL };
    m->mean_q16 = take(&r, 'N', 4, (uint32_t)c->n_feats);
    m->std_q16 = take(&r, 'N', 4, (uint32_t)c->n_feats);
    size_t at = r.pos; /* the flash split: record bytes of each part */
    m->stats_bytes = at - m->records_at;

    mola_op ops[MOLA_MAX_OPS], mu, lv;
    const int32_t *p;
    if (m->parts & MOLA_PART_VAE) { /* the encoder (absent with MOLA_Q8_PART_VAE_DECODER) */
        p = take(&r, 'P', 4, MOLA_Q8_PARAMS);
        if (p) {
            m->enc_in_scale.m = p[0];
            m->enc_in_scale.e = p[1];
            if (p[0] < 0) r.err = "encoder input scale out of range";
        }
        m->n_enc = mola_arch_vae_encoder(c, ops);
        for (int i = 0; i < m->n_enc; i++) parse_layer(&r, &m->enc[i], &ops[i], -32768, 32767);
        mola_arch_vae_heads(c, &mu, &lv);
        parse_head(&r, &m->enc_mu, &mu, INT32_MIN, INT32_MAX);
        parse_head(&r, &m->enc_logvar, &lv, INT32_MIN, INT32_MAX);
    }
    m->enc_bytes = r.pos - at;
    at = r.pos;

    p = take(&r, 'P', 4, MOLA_Q8_PARAMS);
    if (p) {
        m->dec_in_m = p[0];
        m->dec_in_e = p[1];
        m->flag_end_q = p[3];
        if (p[0] < 0 || !shift_ok(p[1])) r.err = "decoder input parameters out of range";
    }
    int nd = mola_arch_vae_decoder(c, ops);
    if (nd < 1 || ops[nd - 1].kind != MOLA_OP_CONV1D) return "the decoder list does not end with a conv";
    m->n_dec = nd - 1;
    for (int i = 0; i < m->n_dec; i++) parse_layer(&r, &m->dec[i], &ops[i], -32768, 32767);
    parse_head(&r, &m->dec_out, &ops[nd - 1], -32768, 32767);
    m->dec_bytes = r.pos - at;
    at = r.pos;
    if (!r.err && (m->parts & MOLA_PART_DENOISER)) {
        if (c->dit_depth > MOLA_Q8_MAX_DIT_DEPTH) return "denoiser deeper than MOLA_Q8_MAX_DIT_DEPTH blocks";
        parse_dit(&r, &m->dit, c);
    }
    m->dit_bytes = r.pos - at;
    at = r.pos;
    if (has_text) m->parts |= MOLA_Q8_PART_TEXT;
    if (!r.err && has_text) parse_text(&r, &m->text, c);
    m->text_bytes = r.pos - at;
    if (r.err) return r.err;
    if (r.pos != n) return "trailing bytes after the last record";
    if (rd32(buf + 24) != r.seq) return "record count does not match the header";
    if (version == MOLA_Q8_VERSION) { /* the walk must end each part where the table says */
        const size_t walked[MOLA_Q8_N_PARTS] = { m->stats_bytes, m->enc_bytes, m->dec_bytes, m->dit_bytes,
                                                 m->text_bytes };
        for (int i = 0; i < MOLA_Q8_N_PARTS; i++)
            if (walked[i] != part_bytes[i]) return "a part's records do not match its size in the part table";
    }
    m->file_bytes = n;
    m->weight_bytes = n - m->records_at;
    return NULL;
}
