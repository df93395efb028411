/* convnet.c — batched training forward / backward of the arch layer lists
 * (see convnet.h).  Every formula cites doc/model.md "Stage 1" and
 * "SAN discriminator"; the backward of each op is the transpose of its
 * forward, written out by hand (no autograd).
 */
#include "convnet.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "kernels/kernels.h"
#include "grad/kernels_backward.h"
#include "io/util.h"

/* ---- activations ------------------------------------------------------------- */

static void act_fwd(float *out, const float *inp, size_t n, int act)
{
    if (act == MOLA_ACT_LEAKY)
        leaky_relu(out, inp, n, 0.01f);
    else
        relu(out, inp, n);
}

static void act_bwd(float *dinp, const float *dout, const float *inp, size_t n, int act)
{
    if (act == MOLA_ACT_LEAKY)
        leaky_relu_backward(dinp, dout, inp, n, 0.01f);
    else
        relu_backward(dinp, dout, inp, n);
}

/* ---- parameters of an op --------------------------------------------------------- */

static cn_param_desc pdesc(int slot, const char *suffix, int ndim, int a, int b, int c)
{
    cn_param_desc d;
    memset(&d, 0, sizeof d);
    d.slot = slot;
    d.suffix = suffix;
    d.ndim = ndim;
    d.shape[0] = a;
    d.shape[1] = b;
    d.shape[2] = c;
    d.n = (size_t)a * (ndim > 1 ? b : 1) * (ndim > 2 ? c : 1);
    return d;
}

int cn_op_params(const mola_op *o, cn_param_desc *out)
{
    switch (o->kind) {
    case MOLA_OP_CONV1D:
        out[0] = pdesc(0, ".weight", 3, o->out_ch, o->in_ch, o->kernel);
        out[1] = pdesc(1, ".bias", 1, o->out_ch, 0, 0);
        return 2;
    case MOLA_OP_RESBLOCK:
        out[0] = pdesc(0, ".conv1.weight", 3, o->out_ch, o->in_ch, 3);
        out[1] = pdesc(1, ".conv1.bias", 1, o->out_ch, 0, 0);
        out[2] = pdesc(2, ".conv2.weight", 3, o->out_ch, o->out_ch, 1);
        out[3] = pdesc(3, ".conv2.bias", 1, o->out_ch, 0, 0);
        return 4;
    case MOLA_OP_SANCONV:
        out[0] = pdesc(0, ".weight", 3, o->out_ch, o->in_ch, o->kernel);
        out[1] = pdesc(1, ".bias", 1, o->in_ch, 0, 0); /* added to the input */
        out[2] = pdesc(2, ".scale", 1, o->out_ch, 0, 0);
        return 3;
    default:
        return 0;
    }
}

float **cn_param_slot(cn_layer *l, int slot)
{
    float **s[4] = { &l->w, &l->b, &l->w2, &l->b2 };
    return s[slot & 3];
}

float **cn_grad_slot(cn_layer *l, int slot)
{
    float **s[4] = { &l->gw, &l->gb, &l->gw2, &l->gb2 };
    return s[slot & 3];
}

/* ---- setup ------------------------------------------------------------------------ */

static size_t up16(size_t n) { return (n + 15) / 16 * 16; }

size_t convnet_floats(const convnet *cn)
{
    size_t n = 0;
    for (int i = 0; i <= cn->n; i++) n += up16((size_t)cn->C[i] * cn->Bmax * cn->T[i]);
    return n; /* the activations only; an estimate for messages */
}

/* Shapes through the list at capacity (C[i], T[i], arch's mola_op_out_shape)
 * and the floats of every tensor a forward writes: sz[i] = x[i], a1, h1, a2;
 * san = x + b, u, W_hat, norm of a SANCONV layer; the largest activation and
 * conv scratch.  -1 after mola_error when the channels do not chain or a
 * layer leaves no frame. */
typedef struct {
    size_t sz[MOLA_MAX_OPS + 1][4];
    size_t san_in, san_out, san_w, san_o;
    size_t act_max, scratch;
} cn_plan;

static int plan(convnet *cn, cn_plan *p)
{
    const int n = cn->n, Bmax = cn->Bmax;
    int C = cn->Cin, T = cn->Tmax;
    memset(p, 0, sizeof *p);
    cn->C[0] = C;
    cn->T[0] = T;
    for (int i = 0; i < n; i++) {
        const mola_op *o = &cn->layer[i].op;
        p->sz[i][0] = (size_t)C * Bmax * T;
        if (o->in_ch != C) {
            mola_error("convnet: layer %d (%s) expects %d channels, gets %d", i, o->name, o->in_ch, C);
            return -1;
        }
        size_t s = 0;
        if (o->kind == MOLA_OP_CONV1D || o->kind == MOLA_OP_SANCONV)
            s = conv1d_buffer_size(C, Bmax, T, o->kernel, o->stride, o->pad, o->dilation);
        if (o->kind == MOLA_OP_RESBLOCK) {
            s = conv1d_buffer_size(C, Bmax, T, 3, 1, o->pad, o->dilation);
            p->sz[i][1] = p->sz[i][2] = p->sz[i][3] = (size_t)C * Bmax * T;
        }
        if (s > p->scratch) p->scratch = s;
        const int Ci = C, Ti = T;
        if (mola_op_out_shape(o, &C, &T)) {
            mola_error("convnet: layer %d (%s): %d frames are too few", i, o->name, Ti);
            return -1;
        }
        if (o->kind == MOLA_OP_SANCONV) {
            p->san_in = (size_t)Ci * Bmax * Ti;
            p->san_out = (size_t)C * Bmax * T;
            p->san_w = (size_t)C * Ci * o->kernel;
            p->san_o = (size_t)C;
        }
        cn->C[i + 1] = C;
        cn->T[i + 1] = T;
        if (p->sz[i][0] > p->act_max) p->act_max = p->sz[i][0];
    }
    p->sz[n][0] = (size_t)C * Bmax * T;
    if (p->sz[n][0] > p->act_max) p->act_max = p->sz[n][0];
    return 0;
}

#define TAKE(dst, nfl)                                                                                                 \
    do {                                                                                                               \
        (dst) = (nfl) ? p : NULL;                                                                                      \
        p += up16(nfl);                                                                                                \
    } while (0)

/* The SANCONV tensors, the backward's three gradient buffers (keep) and the scratch. */
static float *take_rest(convnet *cn, const cn_plan *pl, float *p)
{
    TAKE(cn->san_xb, pl->san_in);
    TAKE(cn->san_u, pl->san_out);
    TAKE(cn->san_wn, pl->san_w);
    TAKE(cn->san_norm, pl->san_o);
    if (cn->keep) {
        TAKE(cn->san_dxb, pl->san_in);
        TAKE(cn->san_dw, pl->san_w);
        for (int k = 0; k < 3; k++) TAKE(cn->g[k], pl->act_max);
    }
    TAKE(cn->scratch, pl->scratch);
    return p;
}

static size_t rest_floats(const convnet *cn, const cn_plan *pl)
{
    size_t t = up16(pl->san_in) + up16(pl->san_out) + up16(pl->san_w) + up16(pl->san_o) + up16(pl->scratch);
    if (cn->keep) t += up16(pl->san_in) + up16(pl->san_w) + 3 * up16(pl->act_max);
    return t;
}

/* keep: every layer's input and a block's inner tensors have their own
 * buffer; else x[i] alternate between two buffers and a block's a1 and a2
 * share a third (h1 lives in the output's buffer, overwritten by conv2 last). */
static int init(convnet *cn, const cn_layer *layers, int n, int Cin, int Bmax, int Tmax, int keep)
{
    memset(cn, 0, sizeof *cn);
    if (n < 1 || n > MOLA_MAX_OPS || Bmax < 1 || Tmax < 1) {
        mola_error("convnet: bad size (n %d, batch %d, frames %d)", n, Bmax, Tmax);
        return -1;
    }
    cn->n = n;
    cn->keep = keep;
    memcpy(cn->layer, layers, sizeof(cn_layer) * (size_t)n);
    cn->Cin = Cin;
    cn->Bmax = Bmax;
    cn->Tmax = Tmax;
    cn_plan pl;
    if (plan(cn, &pl)) return -1;
    size_t total = rest_floats(cn, &pl);
    if (keep)
        for (int i = 0; i <= n; i++)
            for (int k = 0; k < 4; k++) total += up16(pl.sz[i][k]);
    else
        total += 3 * up16(pl.act_max);
    cn->mem = mola_calloc(total + 16, sizeof(float));
    if (!cn->mem) return -1;
    float *p = cn->mem;
    if (keep) {
        for (int i = 0; i <= n; i++) {
            TAKE(cn->x[i], pl.sz[i][0]);
            if (i < n) {
                TAKE(cn->a1[i], pl.sz[i][1]);
                TAKE(cn->h1[i], pl.sz[i][2]);
                TAKE(cn->a2[i], pl.sz[i][3]);
            }
        }
    } else {
        float *buf[3];
        for (int k = 0; k < 3; k++) TAKE(buf[k], pl.act_max);
        for (int i = 0; i <= n; i++) {
            cn->x[i] = buf[i & 1];
            if (i < n) {
                cn->a1[i] = cn->a2[i] = buf[2];
                cn->h1[i] = buf[(i + 1) & 1];
            }
        }
    }
    take_rest(cn, &pl, p);
    cn->act_floats = pl.act_max;
    cn->scratch_floats = pl.scratch;
    return 0;
}
#undef TAKE

int convnet_init(convnet *cn, const cn_layer *layers, int n, int Cin, int Bmax, int Tmax)
{
    return init(cn, layers, n, Cin, Bmax, Tmax, 1);
}

int convnet_init_forward(convnet *cn, const cn_layer *layers, int n, int Cin, int Bmax, int Tmax)
{
    return init(cn, layers, n, Cin, Bmax, Tmax, 0);
}

void cn_layers_of(cn_layer *out, const mola_layer *in, int n)
{
    for (int i = 0; i < n; i++) {
        memset(&out[i], 0, sizeof out[i]);
        out[i].op = in[i].op;
        out[i].w = (float *)in[i].w;
        out[i].b = (float *)in[i].b;
        out[i].w2 = (float *)in[i].w2;
        out[i].b2 = (float *)in[i].b2;
    }
}

void convnet_free(convnet *cn)
{
    free(cn->mem);
    memset(cn, 0, sizeof *cn);
}

/* ---- forward ----------------------------------------------------------------------- */

static void see(const convnet *cn, cn_point p, int i, const float *x, int C, int T)
{
    if (cn->obs) cn->obs->see(cn->obs->ctx, p, i, &cn->layer[i].op, x, C, cn->B, T);
}

const float *convnet_forward(convnet *cn, const float *inp, int B, int T)
{
    cn->B = B;
    cn->T[0] = T;
    if (inp != cn->x[0]) memcpy(cn->x[0], inp, sizeof(float) * (size_t)cn->Cin * B * T); // x[0] (Cin, B, T)
    for (int i = 0; i < cn->n; i++) {
        const cn_layer *l = &cn->layer[i];
        const mola_op *o = &l->op;
        int C = cn->C[i], Ti = cn->T[i];
        size_t nel = (size_t)C * B * Ti;
        const float *x = cn->x[i];
        float *y = cn->x[i + 1];
        switch (o->kind) {
        case MOLA_OP_CONV1D:
            // y (out, B, To) = conv1d(x (in, B, T))
            see(cn, CN_SEE_CONV_IN, i, x, C, Ti);
            conv1d(y, x, l->w, l->b, C, B, Ti, o->out_ch, o->kernel, o->stride, o->pad, o->dilation, cn->scratch);
            cn->T[i + 1] = conv1d_out_len(Ti, o->kernel, o->stride, o->pad, o->dilation);
            break;
        case MOLA_OP_ACT:
            act_fwd(y, x, nel, o->act);
            cn->T[i + 1] = Ti;
            break;
        case MOLA_OP_RESBLOCK:
            /* ResConv1DBlock (doc/model.md "Resnet1D"): y = x + conv2(act(conv1(act(x)))) */
            act_fwd(cn->a1[i], x, nel, o->act);
            see(cn, CN_SEE_RES_A1, i, cn->a1[i], C, Ti);
            conv1d(cn->h1[i], cn->a1[i], l->w, l->b, C, B, Ti, C, 3, 1, o->pad, o->dilation, cn->scratch);
            see(cn, CN_SEE_RES_C1, i, cn->h1[i], C, Ti);
            act_fwd(cn->a2[i], cn->h1[i], nel, o->act);
            see(cn, CN_SEE_RES_A2, i, cn->a2[i], C, Ti);
            conv1d(y, cn->a2[i], l->w2, l->b2, C, B, Ti, C, 1, 1, 0, 1, cn->scratch);
            see(cn, CN_SEE_RES_C2, i, y, C, Ti);
            for (size_t k = 0; k < nel; k++) y[k] += x[k];
            cn->T[i + 1] = Ti;
            break;
        case MOLA_OP_UPSAMPLE:
            upsample2(y, x, C * B, Ti); /* each (c, b) row of Ti frames -> 2 Ti */
            cn->T[i + 1] = 2 * Ti;
            break;
        case MOLA_OP_SANCONV: {
            /* SANConv1d: xb = x + b (b per INPUT channel); W_hat_o = W_o / max(||W_o||, 1e-12);
             * u = conv(xb, W_hat); y = u * scale_o */
            int Co = o->out_ch, K = o->kernel;
            size_t per = (size_t)B * Ti;
            for (int c = 0; c < C; c++)
                for (size_t k = 0; k < per; k++) cn->san_xb[c * per + k] = x[c * per + k] + l->b[c];
            size_t wlen = (size_t)C * K;
            for (int oc = 0; oc < Co; oc++) {
                const float *w = l->w + oc * wlen;
                double ss = 0;
                for (size_t k = 0; k < wlen; k++) ss += (double)w[k] * w[k];
                float nrm = (float)sqrt(ss);
                if (!(nrm > 1e-12f)) nrm = 1e-12f; /* clamp_min(1e-12) */
                cn->san_norm[oc] = nrm;
                for (size_t k = 0; k < wlen; k++) cn->san_wn[oc * wlen + k] = w[k] / nrm;
            }
            conv1d(cn->san_u, cn->san_xb, cn->san_wn, NULL, C, B, Ti, Co, K, o->stride, o->pad, o->dilation,
                      cn->scratch);
            int To = conv1d_out_len(Ti, K, o->stride, o->pad, o->dilation);
            size_t po = (size_t)B * To;
            for (int oc = 0; oc < Co; oc++)
                for (size_t k = 0; k < po; k++) y[oc * po + k] = cn->san_u[oc * po + k] * l->w2[oc];
            cn->T[i + 1] = To;
            break;
        }
        }
        see(cn, CN_SEE_OUT, i, y, cn->C[i + 1], cn->T[i + 1]);
    }
    return cn->x[cn->n];
}

/* ---- backward ------------------------------------------------------------------------ */

/* SANCONV backward (convnet.h): dfun -> dxb (into dx, accumulating), db, dscale;
 * ddir -> dW through the normalisation. */
static void san_backward(convnet *cn, const cn_layer *l, int i, float *dx, const float *dfun, const float *ddir,
                         int wg)
{
    const mola_op *o = &l->op;
    int B = cn->B, C = cn->C[i], Ti = cn->T[i], Co = o->out_ch, K = o->kernel, To = cn->T[i + 1];
    size_t po = (size_t)B * To, per = (size_t)B * Ti, wlen = (size_t)C * K;
    float *gs = cn->g[2]; /* (Co, B, To) the gradient of u */
    if (dfun) {
        /* fun = u * scale with u = conv(xb, stopgrad(W_hat)): d scale_o += sum dfun * u; d u = dfun * scale */
        if (wg && l->gw2)
            for (int oc = 0; oc < Co; oc++) {
                float s = 0.0f;
                for (size_t k = 0; k < po; k++) s += dfun[oc * po + k] * cn->san_u[oc * po + k];
                l->gw2[oc] += s;
            }
        for (int oc = 0; oc < Co; oc++)
            for (size_t k = 0; k < po; k++) gs[oc * po + k] = dfun[oc * po + k] * l->w2[oc];
        int want_b = wg && l->gb;
        if (dx || want_b) {
            /* d xb = conv^T(d u; W_hat); d x = d xb; d b_c = sum over (B, T) of d xb_c */
            float *dxb = cn->san_dxb; /* (C, B, Ti) */
            memset(dxb, 0, sizeof(float) * (size_t)C * per);
            conv1d_backward(dxb, NULL, NULL, gs, cn->san_xb, cn->san_wn, C, B, Ti, Co, K, o->stride, o->pad,
                               o->dilation, cn->scratch);
            if (dx)
                for (size_t k = 0; k < (size_t)C * per; k++) dx[k] += dxb[k];
            if (want_b)
                for (int c = 0; c < C; c++) {
                    float s = 0.0f;
                    for (size_t k = 0; k < per; k++) s += dxb[c * per + k];
                    l->gb[c] += s;
                }
        }
    }
    if (ddir && wg && l->gw) {
        /* dir = conv(stopgrad(xb), W_hat) * stopgrad(scale): d W_hat = conv weight gradient of ddir * scale */
        for (int oc = 0; oc < Co; oc++)
            for (size_t k = 0; k < po; k++) gs[oc * po + k] = ddir[oc * po + k] * l->w2[oc];
        float *dwhat = cn->san_dw; /* (Co, C, K) */
        memset(dwhat, 0, sizeof(float) * Co * wlen);
        conv1d_backward(NULL, dwhat, NULL, gs, cn->san_xb, cn->san_wn, C, B, Ti, Co, K, o->stride, o->pad,
                           o->dilation, cn->scratch);
        /* W_hat = W / n, n = ||W_o||: dW = (dW_hat - W_hat <W_hat, dW_hat>) / n;
         * when the clamp at 1e-12 is active the norm is a constant: dW = dW_hat / 1e-12 */
        for (int oc = 0; oc < Co; oc++) {
            const float *wn = cn->san_wn + oc * wlen;
            const float *dw = dwhat + oc * wlen;
            float nrm = cn->san_norm[oc];
            double dot = 0;
            for (size_t k = 0; k < wlen; k++) dot += (double)wn[k] * dw[k];
            int clamped = !(nrm > 1e-12f);
            for (size_t k = 0; k < wlen; k++)
                l->gw[oc * wlen + k] += clamped ? dw[k] / nrm : (float)((dw[k] - wn[k] * dot) / nrm);
        }
    }
}

void convnet_backward(convnet *cn, float *dinp, const float *dout, const float *ddir, int wg)
{
    if (!cn->keep) return; /* a forward-only convnet kept nothing to differentiate */
    int B = cn->B, n = cn->n;
    float *gcur = cn->g[0], *gnext = cn->g[1];
    /* gcur (C[n], B, T[n]) = d loss / d x[n] */
    size_t nout = (size_t)cn->C[n] * B * cn->T[n];
    int last_san = cn->layer[n - 1].op.kind == MOLA_OP_SANCONV;
    if (!last_san) memcpy(gcur, dout, sizeof(float) * nout);
    for (int i = n - 1; i >= 0; i--) {
        const cn_layer *l = &cn->layer[i];
        const mola_op *o = &l->op;
        int C = cn->C[i], Ti = cn->T[i];
        size_t nel = (size_t)C * B * Ti;
        /* dst: d loss / d x[i], accumulated; the caller's dinp for the first layer */
        float *dst;
        if (i == 0) {
            dst = dinp;
        } else {
            dst = gnext;
            memset(dst, 0, sizeof(float) * nel);
        }
        switch (o->kind) {
        case MOLA_OP_CONV1D:
            conv1d_backward(dst, wg ? l->gw : NULL, wg ? l->gb : NULL, gcur, cn->x[i], l->w, C, B, Ti, o->out_ch,
                               o->kernel, o->stride, o->pad, o->dilation, cn->scratch);
            break;
        case MOLA_OP_ACT:
            if (dst) act_bwd(dst, gcur, cn->x[i], nel, o->act);
            break;
        case MOLA_OP_RESBLOCK: {
            /* y = x + conv2(a2), a2 = act(h1), h1 = conv1(a1), a1 = act(x) */
            float *t1 = cn->g[2];
            if (dst)
                for (size_t k = 0; k < nel; k++) dst[k] += gcur[k]; /* the residual path */
            /* the last layer's buffers: g[2] holds d a2, then d a1; reuse gcur for d h1 once it is consumed */
            memset(t1, 0, sizeof(float) * nel);
            conv1d_backward(t1, wg ? l->gw2 : NULL, wg ? l->gb2 : NULL, gcur, cn->a2[i], l->w2, C, B, Ti, C, 1, 1,
                               0, 1, cn->scratch); /* t1 = d a2 */
            memset(gcur, 0, sizeof(float) * nel);
            act_bwd(gcur, t1, cn->h1[i], nel, o->act); /* gcur = d h1 */
            int need_in = dst != NULL;
            memset(t1, 0, sizeof(float) * nel);
            conv1d_backward(need_in ? t1 : NULL, wg ? l->gw : NULL, wg ? l->gb : NULL, gcur, cn->a1[i], l->w, C, B,
                               Ti, C, 3, 1, o->pad, o->dilation, cn->scratch); /* t1 = d a1 */
            if (need_in) act_bwd(dst, t1, cn->x[i], nel, o->act);
            break;
        }
        case MOLA_OP_UPSAMPLE:
            if (dst) upsample2_backward(dst, gcur, C * B, Ti);
            break;
        case MOLA_OP_SANCONV:
            san_backward(cn, l, i, dst, i == n - 1 ? dout : gcur, i == n - 1 ? ddir : NULL, wg);
            break;
        }
        if (i > 0) {
            float *t = gcur;
            gcur = gnext;
            gnext = t;
        }
    }
}
