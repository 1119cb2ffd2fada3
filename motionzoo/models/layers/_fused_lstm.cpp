// The LSTM cell's pointwise work in one pass per frame (motionzoo.models.layers._fused).
//
// Per frame, the gate activations, the cell update and h = o tanh(c) are seven torch ops, and
// the backward of the feedback step about ten: each a pass over (B, 4U) or (B, U) floats and a
// dispatch. Here each is one loop over the batch rows with ATen's vectorised float math (the
// same Sleef exp / tanh as torch's own CPU kernels), built for this machine's ISA.
// float32, CPU, unit stride along the last axis; the Python side checks and falls back.
#include <torch/extension.h>
#include <ATen/Parallel.h>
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

// g (B, 4U): pre-activations, activated in place (bias added first when given); gate blocks at
// column offsets i 0, f U, o oo, candidate oc. c (B, U) the previous cell. Writes h, c_new and
// tanh(c_new) (each (B, U)).
void cell_forward(torch::Tensor g, torch::Tensor c, c10::optional<torch::Tensor> bias, torch::Tensor h,
                  torch::Tensor cn, torch::Tensor tc, int64_t oo, int64_t oc, int64_t gate) {
  check(g, "gates"); check(c, "c"); check(h, "h"); check(cn, "c_new"); check(tc, "tanh(c_new)");
  const int64_t B = g.size(0), U = c.size(1);
  const float* bp = bias.has_value() && bias->defined() ? bias->contiguous().data_ptr<float>() : nullptr;
  float* G = g.data_ptr<float>();
  const float* C = c.data_ptr<float>();
  float *H = h.data_ptr<float>(), *N = cn.data_ptr<float>(), *T = tc.data_ptr<float>();
  const int64_t gs = g.stride(0), cs = c.stride(0), hs = h.stride(0), ns = cn.stride(0), ts = tc.stride(0);
  at::parallel_for(0, B, 4, [&](int64_t b0, int64_t b1) {
    for (int64_t b = b0; b < b1; ++b) {
      float* gi = G + b * gs; float* gf = gi + U; float* go = gi + oo; float* gc = gi + oc;
      const float* cp = C + b * cs;
      float *hp = H + b * hs, *np = N + b * ns, *tp = T + b * ts;
      const float *bi = bp, *bf = bp ? bp + U : nullptr, *bo = bp ? bp + oo : nullptr, *bc = bp ? bp + oc : nullptr;
      for (int64_t j = 0; j < U; j += Vec::size()) {
        const int64_t cnt = std::min<int64_t>(Vec::size(), U - j);   // the last block partial
        Vec zi = Vec::loadu(gi + j, cnt), zf = Vec::loadu(gf + j, cnt), zo = Vec::loadu(go + j, cnt), zc = Vec::loadu(gc + j, cnt);
        if (bp) {
          zi = zi + Vec::loadu(bi + j, cnt); zf = zf + Vec::loadu(bf + j, cnt);
          zo = zo + Vec::loadu(bo + j, cnt); zc = zc + Vec::loadu(bc + j, cnt);
        }
        Vec i = act(zi, gate), f = act(zf, gate), o = act(zo, gate), cc = zc.tanh();
        Vec n = f * Vec::loadu(cp + j, cnt) + i * cc;
        Vec t = n.tanh();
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

// One step of the sequence kernel's backward loop (Keras gate blocks i, f, c, o), in place:
// k (B, 4U) holds the step's factors K_i, K_f, K_c, K_o and becomes dz; od is o (1 - tanh(c)^2),
// f the forget gate; dh gets dH_t added (when given) and dc becomes the previous step's.
void sequence_backward_step(torch::Tensor k, torch::Tensor od, torch::Tensor f, torch::Tensor dh,
                            c10::optional<torch::Tensor> dH_t, torch::Tensor dc) {
  check(k, "factors"); check(od, "od"); check(f, "f"); check(dh, "dh"); check(dc, "dc");
  const int64_t B = k.size(0), U = dc.size(1);
  const float *O = od.data_ptr<float>(), *F = f.data_ptr<float>(), *X = opt_ptr(dH_t, "dH_t");
  const int64_t xs = X ? dH_t->stride(0) : 0;
  float *K = k.data_ptr<float>(), *DH = dh.data_ptr<float>(), *DC = dc.data_ptr<float>();
  const int64_t ks = k.stride(0), os = od.stride(0), fs = f.stride(0), hs = dh.stride(0), cs = dc.stride(0);
  at::parallel_for(0, B, 4, [&](int64_t b0, int64_t b1) {
    for (int64_t b = b0; b < b1; ++b) {
      float *ki = K + b * ks, *kf = ki + U, *kc = ki + 2 * U, *ko = ki + 3 * U;
      const float *op = O + b * os, *fp = F + b * fs, *xp = X ? X + b * xs : nullptr;
      float *hp = DH + b * hs, *cp = DC + b * cs;
      for (int64_t j = 0; j < U; j += Vec::size()) {
        const int64_t cnt = std::min<int64_t>(Vec::size(), U - j);   // the last block partial
        Vec d_h = Vec::loadu(hp + j, cnt);
        if (xp) { d_h = d_h + Vec::loadu(xp + j, cnt); d_h.store(hp + j, cnt); }
        Vec d_c = Vec::loadu(cp + j, cnt) + d_h * Vec::loadu(op + j, cnt);
        (Vec::loadu(ko + j, cnt) * d_h).store(ko + j, cnt);
        (Vec::loadu(ki + j, cnt) * d_c).store(ki + j, cnt);
        (Vec::loadu(kf + j, cnt) * d_c).store(kf + j, cnt);
        (Vec::loadu(kc + j, cnt) * d_c).store(kc + j, cnt);
        (d_c * Vec::loadu(fp + j, cnt)).store(cp + j, cnt);
      }
    }
  });
}

// The sequence kernel's backward factors for every step at once (Keras gate blocks i, f, c, o),
// in place: G (T, B, 4U) holds the activated gates and becomes K_i = tanh(z_c) g'(i),
// K_f = c_prev g'(f), K_c = i (1 - tanh(z_c)^2), K_o = tanh(c) g'(o); C (T, B, U) becomes f;
// OD (T, B, U) gets o (1 - tanh(c)^2). Steps run backwards so C[t - 1] is read before it is
// overwritten; c0 (B, U) is the cell before step 0.
void sequence_backward_factors(torch::Tensor G, torch::Tensor C, torch::Tensor TC, torch::Tensor c0,
                               torch::Tensor OD, int64_t gate) {
  TORCH_CHECK(G.is_contiguous() && C.is_contiguous() && TC.is_contiguous() && OD.is_contiguous() &&
              G.scalar_type() == torch::kFloat && C.scalar_type() == torch::kFloat &&
              TC.scalar_type() == torch::kFloat && OD.scalar_type() == torch::kFloat && G.dim() == 3,
              "motionzoo fused LSTM step: the saved sequence buffers must be contiguous float32");
  check(c0, "c0");
  const int64_t T = G.size(0), B = G.size(1), U = C.size(2);
  float *Gp = G.data_ptr<float>(), *Cp = C.data_ptr<float>(), *Op = OD.data_ptr<float>();
  const float *Tp = TC.data_ptr<float>(), *C0 = c0.data_ptr<float>();
  const int64_t c0s = c0.stride(0);
  at::parallel_for(0, B, 4, [&](int64_t b0, int64_t b1) {
    for (int64_t t = T - 1; t >= 0; --t) {
      for (int64_t b = b0; b < b1; ++b) {
        float *gi = Gp + (t * B + b) * 4 * U, *gf = gi + U, *gc = gi + 2 * U, *go = gi + 3 * U;
        float *cp = Cp + (t * B + b) * U, *op = Op + (t * B + b) * U;
        const float *tp = Tp + (t * B + b) * U;
        const float* prev = t > 0 ? Cp + ((t - 1) * B + b) * U : C0 + b * c0s;
        for (int64_t j = 0; j < U; j += Vec::size()) {
          const int64_t cnt = std::min<int64_t>(Vec::size(), U - j);
          Vec i = Vec::loadu(gi + j, cnt), f = Vec::loadu(gf + j, cnt), cc = Vec::loadu(gc + j, cnt);
          Vec o = Vec::loadu(go + j, cnt), tc = Vec::loadu(tp + j, cnt);
          (o - o * (tc * tc)).store(op + j, cnt);
          (tc * act_grad(o, gate)).store(go + j, cnt);
          (act_grad(i, gate) * cc).store(gi + j, cnt);
          (i - i * (cc * cc)).store(gc + j, cnt);
          (act_grad(f, gate) * Vec::loadu(prev + j, cnt)).store(gf + j, cnt);
          f.store(cp + j, cnt);
        }
      }
    }
  });
}

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  m.def("sequence_backward_factors", &sequence_backward_factors);
  m.def("cell_forward", &cell_forward);
  m.def("feedback_backward", &feedback_backward);
  m.def("sequence_backward_step", &sequence_backward_step);
}
