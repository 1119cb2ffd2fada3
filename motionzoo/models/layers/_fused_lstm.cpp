// The LSTM cell's pointwise work in one pass per frame (motionzoo.models.layers._fused).
//
// Per frame, the gate activations, the cell update and h = o tanh(c) are seven torch ops, and
// the backward of the feedback step about ten: each a pass over (B, 4U) or (B, U) floats and a
// dispatch. Here each is one loop over the batch rows with ATen's vectorised float math (the
// same Sleef exp as torch's own CPU kernels, a faster tanh), built for this machine's ISA.
// Below them: the loops that call them with each step's GEMM (the sequence kernel's steps, a
// feedback unroll's or a generated frame's layers; the same ops as their Python loops, without
// Python between the steps), and a blocked transpose for the GEMMs' operands.
// float32, CPU, unit stride along the last axis; the Python side checks and falls back.
#include <torch/extension.h>
#include <ATen/Parallel.h>
#include <ATen/core/dispatch/Dispatcher.h>
#include <ATen/cpu/vec/vec.h>

#include <algorithm>
#include <cmath>

using Vec = at::vec::Vectorized<float>;

namespace {

enum Gate : int64_t { SIGMOID = 0, HARD_KERAS2 = 1, CLAMP = 2 };

inline Vec act(Vec z, int64_t gate) {
  if (gate == SIGMOID) return Vec(1.0f) / (Vec(1.0f) + z.neg().exp());   // torch's sigmoid
  if (gate == HARD_KERAS2) z = z * Vec(0.2f) + Vec(0.5f);
  return at::vec::clamp(z, Vec(0.0f), Vec(1.0f));
}

// tanh to 1.5 ulp (Sleef's is 1.0 and three times slower, 1.2 against 0.4 ns a float on AVX-512;
// it was most of the forward's pointwise time): an odd polynomial in x^2 below |x| = 0.55
// (fitted for relative error, 0.83 ulp), (1 - e) / (1 + e) with e = exp(-2|x|) above, which
// cannot overflow. NaN stays NaN, +-inf gives +-1. tests/test_fused_lstm.py checks the ulps.
inline Vec fast_tanh(Vec x) {
  const Vec a = x.abs(), y = x * x;
  Vec p = at::vec::fmadd(Vec(-0.0062873451970517635f), y, Vec(0.02108181081712246f));
  p = at::vec::fmadd(p, y, Vec(-0.053855050355196f));
  p = at::vec::fmadd(p, y, Vec(0.13332615792751312f));
  p = at::vec::fmadd(p, y, Vec(-0.33333319425582886f));
  const Vec small = at::vec::fmadd(x * y, p, x);
  const Vec e = (a * Vec(-2.0f)).exp();
  const Vec big = ((Vec(1.0f) - e) / (Vec(1.0f) + e)).copysign(x);
  return Vec::blendv(big, small, a < Vec(0.55f));
}

// the gate's derivative from its output a: a (1 - a), or 0.2 inside the linear part
inline Vec act_grad(Vec a, int64_t gate) {
  if (gate == SIGMOID) return a - a * a;
  return Vec::blendv(Vec(0.0f), Vec(0.2f), (a - a * a) > Vec(0.0f));
}

void check(const torch::Tensor& t, const char* name) {
  TORCH_CHECK(t.device().is_cpu() && t.scalar_type() == torch::kFloat && t.dim() == 2 && t.stride(1) == 1,
              "motionzoo fused LSTM step: ", name, " must be a 2-D float32 CPU tensor with unit stride "
              "along its last axis");
}

const float* opt_ptr(const c10::optional<torch::Tensor>& t, const char* name) {
  if (!t.has_value() || !t->defined()) return nullptr;
  check(*t, name);
  return t->data_ptr<float>();
}

}  // namespace

// g (B, 4U): pre-activations, activated in place (bias added first when given: (4U,) to every
// row, or (B, 4U) row by row, a step product that its GEMM could not add in place); gate blocks at
// column offsets i 0, f U, o oo, candidate oc. c (B, U) the previous cell. Writes h, c_new and
// tanh(c_new) (each (B, U)).
void cell_forward(torch::Tensor g, torch::Tensor c, c10::optional<torch::Tensor> bias, torch::Tensor h,
                  torch::Tensor cn, torch::Tensor tc, int64_t oo, int64_t oc, int64_t gate) {
  check(g, "gates"); check(c, "c"); check(h, "h"); check(cn, "c_new"); check(tc, "tanh(c_new)");
  const int64_t B = g.size(0), U = c.size(1);
  torch::Tensor bt = bias.has_value() && bias->defined() ? bias->contiguous() : torch::Tensor();
  TORCH_CHECK(!bt.defined() || (bt.scalar_type() == torch::kFloat && bt.size(-1) == 4 * U &&
                                (bt.dim() == 1 || (bt.dim() == 2 && bt.size(0) == B))),
              "motionzoo fused LSTM step: bias must be float32 (4U,) or (B, 4U)");
  const float* bp = bt.defined() ? bt.data_ptr<float>() : nullptr;
  const int64_t bs = bt.defined() && bt.dim() == 2 ? bt.stride(0) : 0;
  float* G = g.data_ptr<float>();
  const float* C = c.data_ptr<float>();
  float *H = h.data_ptr<float>(), *N = cn.data_ptr<float>(), *T = tc.data_ptr<float>();
  const int64_t gs = g.stride(0), cs = c.stride(0), hs = h.stride(0), ns = cn.stride(0), ts = tc.stride(0);
  at::parallel_for(0, B, 4, [&](int64_t b0, int64_t b1) {
    for (int64_t b = b0; b < b1; ++b) {
      float* gi = G + b * gs; float* gf = gi + U; float* go = gi + oo; float* gc = gi + oc;
      const float* cp = C + b * cs;
      float *hp = H + b * hs, *np = N + b * ns, *tp = T + b * ts;
      const float* bb = bp ? bp + b * bs : nullptr;
      const float *bi = bb, *bf = bb ? bb + U : nullptr, *bo = bb ? bb + oo : nullptr, *bc = bb ? bb + oc : nullptr;
      for (int64_t j = 0; j < U; j += Vec::size()) {
        const int64_t cnt = std::min<int64_t>(Vec::size(), U - j);   // the last block partial
        Vec zi = Vec::loadu(gi + j, cnt), zf = Vec::loadu(gf + j, cnt), zo = Vec::loadu(go + j, cnt), zc = Vec::loadu(gc + j, cnt);
        if (bp) {
          zi = zi + Vec::loadu(bi + j, cnt); zf = zf + Vec::loadu(bf + j, cnt);
          zo = zo + Vec::loadu(bo + j, cnt); zc = zc + Vec::loadu(bc + j, cnt);
        }
        Vec i = act(zi, gate), f = act(zf, gate), o = act(zo, gate), cc = fast_tanh(zc);
        Vec n = f * Vec::loadu(cp + j, cnt) + i * cc;
        Vec t = fast_tanh(n);
        i.store(gi + j, cnt); f.store(gf + j, cnt); o.store(go + j, cnt); cc.store(gc + j, cnt);
        n.store(np + j, cnt); t.store(tp + j, cnt); (o * t).store(hp + j, cnt);
      }
    }
  });
}

// The feedback step's backward, gate blocks (i, f, o, c): from the activated gates g, the
// previous cell c, tanh(c_new) tc and the incoming dh, dc (either may be absent: zero), writes
// the pre-activation gradient dz (B, 4U) and the previous cell's gradient dc_prev (B, U).
void feedback_backward(torch::Tensor g, torch::Tensor c, torch::Tensor tc, c10::optional<torch::Tensor> dh,
                       c10::optional<torch::Tensor> dc, torch::Tensor dz, torch::Tensor dc_prev, int64_t gate) {
  check(g, "gates"); check(c, "c"); check(tc, "tanh(c_new)"); check(dz, "dz"); check(dc_prev, "dc_prev");
  const int64_t B = g.size(0), U = c.size(1);
  const float *G = g.data_ptr<float>(), *C = c.data_ptr<float>(), *T = tc.data_ptr<float>();
  const float *DH = opt_ptr(dh, "dh"), *DC = opt_ptr(dc, "dc");
  const int64_t dhs = DH ? dh->stride(0) : 0, dcs = DC ? dc->stride(0) : 0;
  float *Z = dz.data_ptr<float>(), *P = dc_prev.data_ptr<float>();
  const int64_t gs = g.stride(0), cs = c.stride(0), ts = tc.stride(0), zs = dz.stride(0), ps = dc_prev.stride(0);
  at::parallel_for(0, B, 4, [&](int64_t b0, int64_t b1) {
    for (int64_t b = b0; b < b1; ++b) {
      const float *gi = G + b * gs, *gf = gi + U, *go = gi + 2 * U, *gc = gi + 3 * U;
      const float *cp = C + b * cs, *tp = T + b * ts;
      const float *hp = DH ? DH + b * dhs : nullptr, *dp = DC ? DC + b * dcs : nullptr;
      float *zi = Z + b * zs, *zf = zi + U, *zo = zi + 2 * U, *zc = zi + 3 * U, *pp = P + b * ps;
      for (int64_t j = 0; j < U; j += Vec::size()) {
        const int64_t cnt = std::min<int64_t>(Vec::size(), U - j);   // the last block partial
        Vec i = Vec::loadu(gi + j, cnt), f = Vec::loadu(gf + j, cnt), o = Vec::loadu(go + j, cnt), cc = Vec::loadu(gc + j, cnt);
        Vec t = Vec::loadu(tp + j, cnt);
        Vec d_h = hp ? Vec::loadu(hp + j, cnt) : Vec(0.0f);
        Vec dct = d_h * (o - o * (t * t));                   // dh o (1 - tanh(c)^2)
        if (dp) dct = Vec::loadu(dp + j, cnt) + dct;
        (dct * cc * act_grad(i, gate)).store(zi + j, cnt);
        (dct * Vec::loadu(cp + j, cnt) * act_grad(f, gate)).store(zf + j, cnt);
        (d_h * t * act_grad(o, gate)).store(zo + j, cnt);
        (dct * i * (Vec(1.0f) - cc * cc)).store(zc + j, cnt);
        (dct * f).store(pp + j, cnt);
      }
    }
  });
}

// One step of the sequence kernel's backward from the saved forward (Keras gate blocks i, f,
// c, o), in place: g (B, 4U) holds the step's activated gates and becomes dz; cp the previous
// cell, tc tanh(c); dh gets dH_t added (when given) and dc becomes the previous step's. The same
// float ops as the unfused path's factors for all steps and its step loop, without a pass over
// all saved gates between them (each step's gates are read once, while they are in cache).
void sequence_backward_cell(torch::Tensor g, torch::Tensor cp, torch::Tensor tc, torch::Tensor dh,
                            c10::optional<torch::Tensor> dH_t, torch::Tensor dc, int64_t gate) {
  check(g, "gates"); check(cp, "c_prev"); check(tc, "tanh(c)"); check(dh, "dh"); check(dc, "dc");
  const int64_t B = g.size(0), U = dc.size(1);
  const float *CP = cp.data_ptr<float>(), *TC = tc.data_ptr<float>(), *X = opt_ptr(dH_t, "dH_t");
  const int64_t xs = X ? dH_t->stride(0) : 0;
  float *G = g.data_ptr<float>(), *DH = dh.data_ptr<float>(), *DC = dc.data_ptr<float>();
  const int64_t gs = g.stride(0), ps = cp.stride(0), ts = tc.stride(0), hs = dh.stride(0), cs = dc.stride(0);
  at::parallel_for(0, B, 4, [&](int64_t b0, int64_t b1) {
    for (int64_t b = b0; b < b1; ++b) {
      float *gi = G + b * gs, *gf = gi + U, *gc = gi + 2 * U, *go = gi + 3 * U;
      const float *pp = CP + b * ps, *tp = TC + b * ts, *xp = X ? X + b * xs : nullptr;
      float *hp = DH + b * hs, *dp = DC + b * cs;
      for (int64_t j = 0; j < U; j += Vec::size()) {
        const int64_t cnt = std::min<int64_t>(Vec::size(), U - j);
        Vec i = Vec::loadu(gi + j, cnt), f = Vec::loadu(gf + j, cnt), cc = Vec::loadu(gc + j, cnt);
        Vec o = Vec::loadu(go + j, cnt), t = Vec::loadu(tp + j, cnt);
        Vec d_h = Vec::loadu(hp + j, cnt);
        if (xp) { d_h = d_h + Vec::loadu(xp + j, cnt); d_h.store(hp + j, cnt); }
        Vec d_c = Vec::loadu(dp + j, cnt) + d_h * (o - o * (t * t));
        ((t * act_grad(o, gate)) * d_h).store(go + j, cnt);
        ((act_grad(f, gate) * Vec::loadu(pp + j, cnt)) * d_c).store(gf + j, cnt);
        ((i - i * (cc * cc)) * d_c).store(gc + j, cnt);
        ((act_grad(i, gate) * cc) * d_c).store(gi + j, cnt);
        (d_c * f).store(dp + j, cnt);
      }
    }
  });
}

namespace {

// _gemm.StepGemm's paths (its `native()` gives the kind and its prepared weights)
enum GemmKind : int64_t { GEMM_MM = 0, GEMM_LINEAR = 1, GEMM_ONEDNN = 2, GEMM_PACKED = 3 };

// x (B, K) @ w (+ bias) as StepGemm._product computes it (the same ops, so the same bits): w (K, N)
// for mm, wt (N, K) for linear, the prepacked weight for oneDNN, MKL's packed one and wt for packed
at::Tensor step_product(int64_t kind, const at::Tensor& x, const at::Tensor& w,
                        const c10::optional<at::Tensor>& wt, int64_t batch,
                        const c10::optional<at::Tensor>& bias = c10::nullopt) {
  if (kind == GEMM_MM) return bias.has_value() ? at::addmm(*bias, x, w) : at::mm(x, w);
  if (kind == GEMM_LINEAR) return at::linear(x, *wt, bias);
  const at::Tensor xc = x.contiguous();
  if (kind == GEMM_ONEDNN) {
    static auto op = c10::Dispatcher::singleton().findSchemaOrThrow("mkldnn::_linear_pointwise", "")
        .typed<at::Tensor(const at::Tensor&, const at::Tensor&, const c10::optional<at::Tensor>&,
                          c10::string_view, c10::List<c10::optional<at::Scalar>>,
                          c10::optional<c10::string_view>)>();
    return op.call(xc, w, bias, "none", c10::List<c10::optional<at::Scalar>>(), c10::string_view(""));
  }
  TORCH_CHECK(kind == GEMM_PACKED && wt.has_value(), "motionzoo sequence loop: unknown GEMM kind ", kind);
  static auto op = c10::Dispatcher::singleton().findSchemaOrThrow("mkl::_mkl_linear", "")
      .typed<at::Tensor(const at::Tensor&, const at::Tensor&, const at::Tensor&,
                        const c10::optional<at::Tensor>&, int64_t)>();
  return op.call(xc, w, *wt, bias, batch);
}

}  // namespace

// The sequence kernel's forward loop over all T steps (Keras gate blocks i, f, c, o): per step
// the GEMM of StepGemm's path (added in place for mm / linear, else added in the cell's pass)
// and cell_forward, as the Python loop runs them, without Python between the steps (about 12 us
// a step). G (T, B, 4U) holds the input projections and becomes the activated gates; H, C, TC
// (T, B, U) are written.
void sequence_forward(torch::Tensor G, torch::Tensor h0, torch::Tensor c0, torch::Tensor H, torch::Tensor C,
                      torch::Tensor TC, int64_t kind, torch::Tensor w, c10::optional<torch::Tensor> wt,
                      int64_t batch, int64_t gate) {
  const int64_t T = G.size(0), U = C.size(2);
  at::Tensor h = h0, c = c0.contiguous();
  for (int64_t t = 0; t < T; ++t) {
    at::Tensor g = G.select(0, t), ht = H.select(0, t), ct = C.select(0, t);
    c10::optional<at::Tensor> product;
    if (kind == GEMM_MM) g.addmm_(h, w);
    else if (kind == GEMM_LINEAR) g.addmm_(h, wt->t());
    else product = step_product(kind, h, w, wt, batch);
    cell_forward(g, c, product, ht, ct, TC.select(0, t), 3 * U, 2 * U, gate);
    h = ht;
    c = ct;
  }
}

// The sequence kernel's backward loop: per step, from T - 1 down, sequence_backward_cell and the
// product dh_{t-1} = dz_t U^T on StepGemm's path. dh (the last step's, contiguous) and dc are
// the incoming gradients (dc is updated in place); returns dh of the initial state.
torch::Tensor sequence_backward(torch::Tensor G, torch::Tensor C, torch::Tensor TC, torch::Tensor c0,
                                torch::Tensor dh, c10::optional<torch::Tensor> dH, torch::Tensor dc,
                                int64_t kind, torch::Tensor w, c10::optional<torch::Tensor> wt,
                                int64_t batch, int64_t gate) {
  const int64_t T = G.size(0);
  for (int64_t t = T - 1; t >= 0; --t) {
    at::Tensor g = G.select(0, t);
    c10::optional<at::Tensor> dH_t;
    if (dH.has_value() && dH->defined()) dH_t = dH->select(0, t);
    sequence_backward_cell(g, t > 0 ? C.select(0, t - 1) : c0, TC.select(0, t), dh, dH_t, dc, gate);
    dh = step_product(kind, g, w, wt, batch);
  }
  return dh;
}

// One generated frame through a FrameStepper's LSTM layers (Keras gate blocks i, f, c, o), bottom
// first, as its Python loop runs them: z_k = xh_k @ [W; U] + b on the layer's GEMM path (the bias
// inside the product, as _PackedLinear adds it), the cell updating c_k in place and writing h into
// xh_k's state columns, then h copied into the next layer's input columns. Returns the top h.
at::Tensor stepper_frame(std::vector<at::Tensor> xhs, std::vector<at::Tensor> zs, std::vector<at::Tensor> cs,
                         std::vector<at::Tensor> tcs, std::vector<int64_t> kinds, std::vector<at::Tensor> ws,
                         std::vector<c10::optional<at::Tensor>> wts, std::vector<c10::optional<at::Tensor>> biases,
                         int64_t batch, int64_t gate) {
  const size_t L = xhs.size();
  TORCH_CHECK(L > 0 && zs.size() == L && cs.size() == L && tcs.size() == L && kinds.size() == L &&
              ws.size() == L && wts.size() == L && biases.size() == L,
              "motionzoo stepper frame: one buffer set, weight and bias per layer");
  at::Tensor h;
  for (size_t k = 0; k < L; ++k) {
    const int64_t U = cs[k].size(1), F = xhs[k].size(1) - U;
    const at::Tensor& x = xhs[k];
    at::Tensor z = zs[k];
    if (kinds[k] == GEMM_MM) {   // into the layer's buffer, as torch.addmm / mm with out=
      if (biases[k].has_value()) at::addmm_out(z, *biases[k], x, ws[k]);
      else at::mm_out(z, x, ws[k]);
    } else {
      z = step_product(kinds[k], x, ws[k], wts[k], batch, biases[k]);
    }
    h = x.narrow(1, F, U);
    cell_forward(z, cs[k], c10::nullopt, h, cs[k], tcs[k], 3 * U, 2 * U, gate);
    if (k + 1 < L) xhs[k + 1].narrow(1, 0, U).copy_(h);
  }
  return h;
}

// One frame of a feedback unroll through every layer (gate blocks i, f, o, c), bottom first, as
// _feedback._step_forward runs it layer by layer: [x, h_k] into the layer's store row xh_k, the
// product xh_k @ [W; U] on StepGemm's path (kinds[k], ws[k], wts[k]), the cell with the layer's
// bias. Returns [h_0, c_0, g_0, tc_0, h_1, ...]: the new states and what backward keeps.
std::vector<at::Tensor> feedback_frame_forward(at::Tensor x, std::vector<at::Tensor> hs, std::vector<at::Tensor> cs,
                                               std::vector<at::Tensor> xhs, std::vector<int64_t> kinds,
                                               std::vector<at::Tensor> ws, std::vector<c10::optional<at::Tensor>> wts,
                                               std::vector<c10::optional<at::Tensor>> biases, int64_t batch,
                                               int64_t gate) {
  const size_t L = xhs.size();
  TORCH_CHECK(hs.size() == L && cs.size() == L && kinds.size() == L && ws.size() == L && wts.size() == L &&
              biases.size() == L, "motionzoo feedback frame: one state, store row, weight and bias per layer");
  std::vector<at::Tensor> out;
  out.reserve(4 * L);
  at::Tensor below = x;
  for (size_t k = 0; k < L; ++k) {
    const int64_t F = below.size(1), U = cs[k].size(1);
    at::Tensor xh = xhs[k];
    xh.narrow(1, 0, F).copy_(below);
    xh.narrow(1, F, U).copy_(hs[k]);
    at::Tensor g = step_product(kinds[k], xh, ws[k], wts[k], batch);
    at::Tensor c = cs[k].contiguous();
    at::Tensor h_new = at::empty_like(c), c_new = at::empty_like(c), tc = at::empty_like(c);
    cell_forward(g, c, biases[k], h_new, c_new, tc, 2 * U, 3 * U, gate);
    out.insert(out.end(), {h_new, c_new, g, tc});
    below = h_new;
  }
  return out;
}

// One frame of the unroll's backward through every layer, top first, as _feedback's Python loop
// runs _step_backward: d_top is the head's gradient into the top layer's h; dhs / dcs the
// gradients of each layer's new states from the next frame (undefined: none); cs, gs, tcs what
// forward kept; dzs the layers' store rows for dz. need_input: the bottom layer's input gradient
// is wanted; first: frame 0 (its states are constants: no state gradients). Returns
// [d_x, dh_0, dc_0, dh_1, dc_1, ...] (undefined where not formed).
std::vector<at::Tensor> feedback_frame_backward(at::Tensor d_top, std::vector<c10::optional<at::Tensor>> dhs,
                                                std::vector<c10::optional<at::Tensor>> dcs, std::vector<at::Tensor> cs,
                                                std::vector<at::Tensor> gs, std::vector<at::Tensor> tcs,
                                                std::vector<at::Tensor> dzs, std::vector<int64_t> kinds,
                                                std::vector<at::Tensor> ws, std::vector<c10::optional<at::Tensor>> wts,
                                                int64_t batch, bool need_input, bool first, int64_t gate) {
  const int64_t L = static_cast<int64_t>(gs.size());
  TORCH_CHECK(static_cast<int64_t>(dhs.size()) == L && static_cast<int64_t>(dcs.size()) == L &&
              static_cast<int64_t>(cs.size()) == L && static_cast<int64_t>(tcs.size()) == L &&
              static_cast<int64_t>(dzs.size()) == L && static_cast<int64_t>(kinds.size()) == L &&
              static_cast<int64_t>(ws.size()) == L && static_cast<int64_t>(wts.size()) == L,
              "motionzoo feedback frame backward: one entry per layer");
  std::vector<at::Tensor> out(1 + 2 * L);
  at::Tensor d_below = d_top;
  for (int64_t k = L - 1; k >= 0; --k) {
    c10::optional<at::Tensor> dh = d_below.defined() ? c10::optional<at::Tensor>(d_below) : c10::nullopt;
    if (dhs[k].has_value() && dhs[k]->defined()) dh = dh.has_value() ? *dhs[k] + *dh : *dhs[k];
    c10::optional<at::Tensor> dc;
    if (dcs[k].has_value() && dcs[k]->defined()) dc = dcs[k]->contiguous();
    if (dh.has_value()) dh = dh->contiguous();
    at::Tensor d_c = at::empty_like(cs[k]);
    feedback_backward(gs[k], cs[k], tcs[k], dh, dc, dzs[k], d_c, gate);
    const bool need_x = k > 0 || need_input;
    at::Tensor d_x, d_h;
    if (need_x || !first) {
      at::Tensor d_xh = step_product(kinds[k], dzs[k], ws[k], wts[k], batch);   // (B, F + U): [dx, dh]
      const int64_t U = cs[k].size(1), F = d_xh.size(1) - U;
      if (need_x) d_x = d_xh.narrow(1, 0, F);
      if (!first) d_h = d_xh.narrow(1, F, U);
    }
    out[1 + 2 * k] = d_h;
    out[2 + 2 * k] = first ? at::Tensor() : d_c;
    d_below = d_x;
  }
  out[0] = d_below;
  return out;
}

// A whole feedback unroll with a linear head, as _feedback._Sequence.forward runs it frame by
// frame: each frame's input (the real frame, kind 0; the previous prediction, kind 1; per sequence,
// kind 2, where(mask, real, prediction)), beside the labels' embeddings when given, through every
// layer (feedback_frame_forward, store rows t0s[k] + t), then the head y = h kernel (+ bias), the
// residual, into params (B, T, P) and top (T, B, U). states: [h_0, c_0, ...] (contiguous c).
// Returns, frame after frame and layer after layer, what backward keeps: c, g, tc.
std::vector<at::Tensor> feedback_sequence_forward(
    at::Tensor frames, std::vector<int64_t> real_kind, std::vector<c10::optional<at::Tensor>> masks,
    c10::optional<at::Tensor> condition, std::vector<at::Tensor> states, std::vector<at::Tensor> stores,
    std::vector<int64_t> t0s, std::vector<int64_t> kinds, std::vector<at::Tensor> ws,
    std::vector<c10::optional<at::Tensor>> wts, std::vector<c10::optional<at::Tensor>> biases, int64_t batch,
    int64_t gate, at::Tensor kernel, c10::optional<at::Tensor> bias, bool residual, at::Tensor params,
    at::Tensor top) {
  const int64_t T = frames.size(1), D = frames.size(2), P = kernel.size(1);
  const size_t L = stores.size();
  TORCH_CHECK(static_cast<int64_t>(real_kind.size()) == T && static_cast<int64_t>(masks.size()) == T &&
              states.size() == 2 * L && t0s.size() == L, "motionzoo feedback sequence: one entry per frame / layer");
  std::vector<at::Tensor> hs(L), cs(L), kept;
  for (size_t k = 0; k < L; ++k) { hs[k] = states[2 * k]; cs[k] = states[2 * k + 1].contiguous(); }
  kept.reserve(3 * L * T);
  at::Tensor prev;
  for (int64_t t = 0; t < T; ++t) {
    at::Tensor x = frames.select(1, t);
    if (t > 0 && real_kind[t] == 1) x = prev;
    else if (t > 0 && real_kind[t] == 2) x = at::where(*masks[t], x, prev);
    at::Tensor h = x;
    if (condition.has_value() && condition->defined())
      h = at::cat({x, condition->dim() == 2 ? *condition : condition->select(1, t)}, -1);
    std::vector<at::Tensor> rows(L);
    for (size_t k = 0; k < L; ++k) rows[k] = stores[k].select(0, t0s[k] + t);
    auto out = feedback_frame_forward(h, hs, cs, rows, kinds, ws, wts, biases, batch, gate);
    for (size_t k = 0; k < L; ++k) {
      kept.insert(kept.end(), {cs[k], out[4 * k + 2], out[4 * k + 3]});
      hs[k] = out[4 * k];
      cs[k] = out[4 * k + 1];
    }
    const at::Tensor& h_top = hs[L - 1];
    top.select(0, t).copy_(h_top);
    at::Tensor y = at::matmul(h_top, kernel);   // the head's ops, as the per-frame path runs them
    if (bias.has_value() && bias->defined()) y = y + *bias;
    if (residual) {
      if (P == D) y = x + y;
      else y.narrow(1, 0, D).copy_(y.narrow(1, 0, D) + x);
    }
    at::Tensor slot = params.select(1, t);
    slot.copy_(y);
    prev = slot.narrow(1, 0, D);
  }
  return kept;
}

// The unroll's backward, as _feedback._Sequence.backward runs it from the last frame down: each
// frame's head gradient into total (T, B, P) (from d_params_out and / or d_frames_out, plus the
// gradient its prediction got as the next frame's input), through the head (kernel_t) and every
// layer (feedback_frame_backward on the kept c, g, tc and the layers' dz store rows), into the
// real frames' gradient d_frames (B, T, D), the labels' d_condition, or the previous prediction.
void feedback_sequence_backward(
    c10::optional<at::Tensor> d_frames_out, c10::optional<at::Tensor> d_params_out, at::Tensor total,
    at::Tensor kernel_t, std::vector<int64_t> real_kind, std::vector<c10::optional<at::Tensor>> masks,
    c10::optional<at::Tensor> d_frames, c10::optional<at::Tensor> d_condition, bool residual,
    std::vector<at::Tensor> kept, std::vector<at::Tensor> dz_stores, std::vector<int64_t> t0s,
    std::vector<int64_t> kinds, std::vector<at::Tensor> ws, std::vector<c10::optional<at::Tensor>> wts,
    int64_t batch, int64_t gate, int64_t D) {
  const int64_t T = total.size(0), P = total.size(2);
  const int64_t L = static_cast<int64_t>(dz_stores.size());
  TORCH_CHECK(static_cast<int64_t>(kept.size()) == 3 * L * T && static_cast<int64_t>(real_kind.size()) == T,
              "motionzoo feedback sequence backward: kept tensors for every frame and layer expected");
  auto given = [](const c10::optional<at::Tensor>& t) { return t.has_value() && t->defined(); };
  std::vector<c10::optional<at::Tensor>> dhs(L), dcs(L);
  at::Tensor carry;
  for (int64_t t = T - 1; t >= 0; --t) {
    at::Tensor g = total.select(0, t);
    if (given(d_params_out)) {
      g.copy_(d_params_out->select(1, t));
      if (given(d_frames_out)) g.narrow(1, 0, D).add_(d_frames_out->select(1, t));
    } else if (P == D) {
      g.copy_(d_frames_out->select(1, t));
    } else {
      g.zero_();
      g.narrow(1, 0, D).copy_(d_frames_out->select(1, t));
    }
    if (carry.defined()) g.narrow(1, 0, D).add_(carry);
    at::Tensor d_below = at::mm(g, kernel_t);   // into the top layer's h
    const bool fed = t > 0 && real_kind[t] != 0;
    const bool need_input = fed || given(d_frames) || given(d_condition);
    std::vector<at::Tensor> cs(L), gs(L), tcs(L), dzs(L);
    for (int64_t k = 0; k < L; ++k) {
      const size_t i = 3 * (static_cast<size_t>(t) * L + k);
      cs[k] = kept[i]; gs[k] = kept[i + 1]; tcs[k] = kept[i + 2];
      dzs[k] = dz_stores[k].select(0, t0s[k] + t);
    }
    auto res = feedback_frame_backward(d_below, dhs, dcs, cs, gs, tcs, dzs, kinds, ws, wts, batch, need_input,
                                       t == 0, gate);
    for (int64_t k = 0; k < L; ++k) {
      dhs[k] = res[1 + 2 * k].defined() ? c10::optional<at::Tensor>(res[1 + 2 * k]) : c10::nullopt;
      dcs[k] = res[2 + 2 * k].defined() ? c10::optional<at::Tensor>(res[2 + 2 * k]) : c10::nullopt;
    }
    d_below = res[0];
    at::Tensor d_x = d_below.defined() ? d_below.narrow(1, 0, D) : at::Tensor();
    if (given(d_condition)) {
      at::Tensor d_e = d_below.narrow(1, D, d_below.size(1) - D);
      if (d_condition->dim() == 2) d_condition->add_(d_e);
      else d_condition->select(1, t).copy_(d_e);
    }
    if (residual) d_x = d_x.defined() ? d_x + g.narrow(1, 0, D) : g.narrow(1, 0, D);
    if (!fed) {
      carry = at::Tensor();
      if (given(d_frames)) d_frames->select(1, t).copy_(d_x);
    } else if (real_kind[t] == 1) {
      carry = d_x;
    } else {   // per sequence: the real frame's rows to the frames, the others to prediction t - 1
      carry = at::where(*masks[t], at::zeros_like(d_x), d_x);
      if (given(d_frames)) d_frames->select(1, t).copy_(at::where(*masks[t], d_x, at::zeros_like(d_x)));
    }
  }
}

namespace {

// dst (n, m) = src (m, n)^T for one tile of at most 16 x 16, in registers where the ISA has a kernel
inline void transpose_tile(const float* src, int64_t ls, float* dst, int64_t ld, int m, int n) {
#if defined(CPU_CAPABILITY_AVX512)
  at::vec::transpose_mxn<float>(src, ls, dst, ld, m, n);   // masked loads and stores at the edges
#else
  if (m == 16 && n == 16) {
    at::vec::transpose_mxn<float, 16, 16>(src, ls, dst, ld);
    return;
  }
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j) dst[j * ld + i] = src[i * ls + j];
#endif
}

}  // namespace

// src (R, C) with unit stride along its last axis -> a new contiguous (C + ones, R): src^T, then
// `ones` rows of ones (X^T with a row of ones times dZ gives the weight and the bias gradient in
// one product, without a pass over dZ for the bias's column sums). torch's
// copy of a transposed view runs 5-12x slower than a plain copy at the kernels' shapes (1 ms for
// a 512 x 2048 weight, 1.5 ms for a 3840 x 256 sequence), and the oneDNN paths need row-major
// operands: the recurrent weights once per sequence, X^T and H^T in every weight gradient.
torch::Tensor transpose(torch::Tensor src, int64_t ones) {
  check(src, "src");
  TORCH_CHECK(ones >= 0, "motionzoo transpose: ones must be >= 0, got ", ones);
  const int64_t R = src.size(0), C = src.size(1), ls = src.stride(0);
  auto out = torch::empty({C + ones, R}, src.options());
  if (ones) out.narrow(0, C, ones).fill_(1.0f);
  const float* S = src.data_ptr<float>();
  float* D = out.data_ptr<float>();
  // tasks of 64 x 64 blocks (16 KB in and out: in L1), ordered along the output's rows
  constexpr int64_t TILE = 16, BLOCK = 64;
  const int64_t rb = (R + BLOCK - 1) / BLOCK, cb = (C + BLOCK - 1) / BLOCK;
  at::parallel_for(0, rb * cb, 1, [&](int64_t k0, int64_t k1) {
    for (int64_t k = k0; k < k1; ++k) {
      const int64_t c0 = (k / rb) * BLOCK, r0 = (k % rb) * BLOCK;
      const int64_t c1 = std::min(C, c0 + BLOCK), r1 = std::min(R, r0 + BLOCK);
      for (int64_t c = c0; c < c1; c += TILE)
        for (int64_t r = r0; r < r1; r += TILE)
          transpose_tile(S + r * ls + c, ls, D + c * R + r, R, static_cast<int>(std::min(TILE, r1 - r)),
                         static_cast<int>(std::min(TILE, c1 - c)));
    }
  });
  return out;
}

// tanh of a float32 tensor as the fused ops compute it (for tests of its accuracy)
torch::Tensor tanh_op(torch::Tensor x) {
  x = x.contiguous();
  TORCH_CHECK(x.device().is_cpu() && x.scalar_type() == torch::kFloat, "tanh: float32 CPU tensor expected");
  auto out = torch::empty_like(x);
  const float* p = x.data_ptr<float>();
  float* o = out.data_ptr<float>();
  for (int64_t j = 0, n = x.numel(); j < n; j += Vec::size()) {
    const int64_t cnt = std::min<int64_t>(Vec::size(), n - j);
    fast_tanh(Vec::loadu(p + j, cnt)).store(o + j, cnt);
  }
  return out;
}

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  m.def("tanh", &tanh_op);
  m.def("transpose", &transpose, pybind11::arg("src"), pybind11::arg("ones") = 0);
  m.def("cell_forward", &cell_forward);
  m.def("feedback_backward", &feedback_backward);
  m.def("sequence_backward_cell", &sequence_backward_cell);
  m.def("sequence_forward", &sequence_forward);
  m.def("sequence_backward", &sequence_backward);
  m.def("feedback_frame_forward", &feedback_frame_forward);
  m.def("feedback_frame_backward", &feedback_frame_backward);
  m.def("stepper_frame", &stepper_frame);
  m.def("feedback_sequence_forward", &feedback_sequence_forward);
  m.def("feedback_sequence_backward", &feedback_sequence_backward);
}
