// DeviceFieldObjective's hooks: the CPU model's N-sized loops
// (field_model.cc, interaction.cc, objective.cc) as cuBLAS products and the
// row-wise kernels of cuda/field_kernels.h, in the same order of
// operations, on the default stream. Host reads are the W x d results the
// keys' algebra needs, a view's BCE and dL/dlogits sums, and the pooled
// feature: each a synchronisation, a few per step.
#include "carf/refer/device_objective.h"

#include <cmath>
#include <vector>

#include "carf/core/error.h"
#include "carf/refer/attention_keys.h"
#include "carf/splat/device_raster.h"
#include "model/cuda/blas.h"
#include "model/cuda/field_kernels.h"

namespace carf::refer {

using carf::cuda::DeviceBuffer;
using Index = Eigen::Index;

namespace {

// One interaction pass's per-Gaussian state and its small device inputs.
struct PassBuffers {
  DeviceBuffer<float> rstd, base, proj, gnorm, dm, mark;  // N (proj N x U)
  DeviceBuffer<float> ebar, units, share, sums;           // d, d x U, d, 2d + 1
  size_t pooled = 0;                                      // rows marked by Pool
};

template <typename M>
void UploadMat(const M& m, DeviceBuffer<float>* dst) {
  const Mat<float> rm = m;  // row-major, contiguous
  dst->Upload(rm.data(), static_cast<size_t>(rm.size()));
}

Mat<float> DownloadMat(const DeviceBuffer<float>& src, Index rows, Index cols) {
  Mat<float> m(rows, cols);
  src.Download(m.data(), static_cast<size_t>(m.size()));
  return m;
}

}  // namespace

struct DeviceFieldObjective::Buffers {
  refer::cuda::Blas blas;
  const Mat<float>* positions = nullptr;  // what X holds
  DeviceBuffer<float> X;                  // N x 3
  std::vector<DeviceBuffer<float>> feature_outs, position_outs;
  DeviceBuffer<float> P, norms;
  DeviceBuffer<float> E, A, AP, Kq, Kqp, c, V, B;  // A: W x N (softmax over Gaussians)
  std::vector<std::unique_ptr<PassBuffers>> passes;
  DeviceBuffer<float> H, dH, dG, dP, dS, dA, dAP, dots, dKq, dKqp, dc, dV, dE, back[2];
  DeviceBuffer<float> logits, mask, dimage, pooled, fg, grads_host;
  DeviceBuffer<double> partials, sum;
  DeviceBuffer<uint32_t> keys, rows, keys_sorted, rows_sorted;

  Buffers(size_t mlp_feature_layers, size_t mlp_position_layers)
      : feature_outs(mlp_feature_layers), position_outs(mlp_position_layers) {}

  PassBuffers& pass(size_t p) {
    while (passes.size() <= p) passes.push_back(std::make_unique<PassBuffers>());
    return *passes[p];
  }
  // The sum of one reducing kernel's partials (a synchronising read).
  template <typename Launch>
  double Sum(size_t n, Launch&& launch) {
    const size_t blocks = refer::cuda::SumBlocks(n);
    launch(partials.Reserve(blocks));
    refer::cuda::FinishSum(partials.data(), blocks, sum.Reserve(1));
    double v = 0;
    sum.Download(&v, 1);
    return v;
  }
};

DeviceFieldObjective::DeviceFieldObjective(const FieldLayout& layout) : FieldStep<float>(layout, 1) {
  if (!DeviceFieldAvailable())
    ThrowInput("the referring field on the GPU: no usable CUDA device on this machine; use --device cpu");
  buf_ = std::make_unique<Buffers>(layout.feature_mlp.size(), layout.position_mlp.size());
  host_params_.assign(layout.params.total(), 0.0f);
  host_grads_.assign(layout.params.total(), 0.0f);
}

DeviceFieldObjective::~DeviceFieldObjective() = default;

size_t DeviceFieldObjective::DeviceBytes() const {
  const Buffers& b = *buf_;
  size_t total = 0;
  for (const auto* v : {&b.X, &b.P, &b.norms, &b.E, &b.A, &b.AP, &b.Kq, &b.Kqp, &b.c, &b.V, &b.B, &b.H,
                        &b.dH, &b.dG, &b.dP, &b.dS, &b.dA, &b.dAP, &b.dots, &b.dKq, &b.dKqp, &b.dc, &b.dV, &b.dE,
                        &b.back[0], &b.back[1], &b.logits, &b.mask, &b.dimage, &b.pooled, &b.fg,
                        &b.grads_host}) {
    total += v->bytes();
  }
  for (const auto& o : b.feature_outs) total += o.bytes();
  for (const auto& o : b.position_outs) total += o.bytes();
  for (const auto& p : b.passes) {
    for (const auto* v : {&p->rstd, &p->base, &p->proj, &p->gnorm, &p->dm, &p->mark, &p->ebar, &p->units, &p->share,
                          &p->sums}) {
      total += v->bytes();
    }
  }
  return total + b.partials.bytes() + b.sum.bytes() + b.keys.bytes() + b.rows.bytes() + b.keys_sorted.bytes() +
         b.rows_sorted.bytes();
}

StepLosses DeviceFieldObjective::Evaluate(const float* params, const StepProblem<float>& pb,
                                          DeviceLogitRenderer& renderer, float* grads) {
  const FieldLayout& l = *layout_;
  const size_t begin = l.shared_begin(), total = l.params.total();
  Buffers& b = *buf_;
  if (b.positions != pb.positions) {
    CARF_ASSERT(pb.positions->rows() == static_cast<Index>(l.num_gaussians) && pb.positions->cols() == 3);
    UploadMat(*pb.positions, &b.X);
    b.positions = pb.positions;
  }
  dparams_ = params;
  dgrads_ = grads;
  drenderer_ = &renderer;
  // The host's copy of everything after the features (the MLPs, attention, text and camera branches).
  CARF_CUDA_CHECK(cudaMemcpy(host_params_.data() + begin, params + begin, (total - begin) * sizeof(float),
                             cudaMemcpyDeviceToHost));
  if (grads) std::fill(host_grads_.begin() + static_cast<std::ptrdiff_t>(begin), host_grads_.end(), 0.0f);
  const StepLosses losses = Run(host_params_.data(), pb, grads ? host_grads_.data() : nullptr);
  if (grads) {
    // The host's share of the gradient (keys, LayerNorm, text, camera) added to the device's.
    b.grads_host.Upload(host_grads_.data() + begin, total - begin);
    refer::cuda::Add(b.grads_host.data(), total - begin, grads + begin);
  }
  return losses;
}

namespace {

// y = MLP(x) layer by layer (ReLU between layers), outs[k] the layer outputs.
void MlpForwardOnDevice(refer::cuda::Blas& blas, const MlpSlots& mlp, const float* params, const float* x, size_t n,
                        std::vector<DeviceBuffer<float>>& outs) {
  for (size_t k = 0; k < mlp.size(); ++k) {
    const LinearSlot& s = mlp[k];
    const float* in = k == 0 ? x : outs[k - 1].data();
    float* out = outs[k].Reserve(n * static_cast<size_t>(s.out));
    blas.Gemm(false, false, n, static_cast<size_t>(s.out), static_cast<size_t>(s.in), 1.0f, in,
              static_cast<size_t>(s.in), params + s.w, static_cast<size_t>(s.out), 0.0f, out,
              static_cast<size_t>(s.out));
    refer::cuda::BiasRelu(out, s.has_bias ? params + s.b : nullptr, n, s.out, k + 1 < mlp.size());
  }
}

// layers.cc's MlpBackward: dW += in^T d, db += column sums of d, d <- d W^T
// masked by the ReLU; dx (when non-null) += the input's gradient.
void MlpBackwardOnDevice(refer::cuda::Blas& blas, const MlpSlots& mlp, const float* params, const float* x, size_t n,
                         const std::vector<DeviceBuffer<float>>& outs, const float* dy, float* grads,
                         DeviceBuffer<float>* back, float* dx) {
  const float* cur = dy;
  for (size_t kk = mlp.size(); kk-- > 0;) {
    const LinearSlot& s = mlp[kk];
    const size_t in_cols = static_cast<size_t>(s.in), out_cols = static_cast<size_t>(s.out);
    const float* in = kk == 0 ? x : outs[kk - 1].data();
    blas.Gemm(true, false, in_cols, out_cols, n, 1.0f, in, in_cols, cur, out_cols, 1.0f, grads + s.w, out_cols);
    if (s.has_bias) blas.RowCombination(n, out_cols, 1.0f, cur, out_cols, blas.Ones(n), 1.0f, grads + s.b);
    if (kk > 0) {
      float* prev = back[kk % 2].Reserve(n * in_cols);
      blas.Gemm(false, true, n, in_cols, out_cols, 1.0f, cur, out_cols, params + s.w, out_cols, 0.0f, prev, in_cols);
      refer::cuda::ReluMask(prev, outs[kk - 1].data(), n * in_cols);
      cur = prev;
    } else if (dx) {
      blas.Gemm(false, true, n, in_cols, out_cols, 1.0f, cur, out_cols, params + s.w, out_cols, 1.0f, dx, in_cols);
    }
  }
}

}  // namespace

void DeviceFieldObjective::GaussiansForward(const float*, const Mat<float>&) {
  const FieldLayout& l = *layout_;
  Buffers& b = *buf_;
  const size_t n = l.num_gaussians, d = static_cast<size_t>(l.config.dim);
  MlpForwardOnDevice(b.blas, l.feature_mlp, dparams_, dparams_ + l.features, n, b.feature_outs);
  MlpForwardOnDevice(b.blas, l.position_mlp, dparams_, b.X.data(), n, b.position_outs);
  refer::cuda::NormaliseRows(b.position_outs.back().data(), n, static_cast<int>(d), b.P.Reserve(n * d),
                             b.norms.Reserve(n));
}

void DeviceFieldObjective::InteractionForward(const float* params) {
  const FieldLayout& l = *layout_;
  Buffers& b = *buf_;
  const size_t n = l.num_gaussians, d = static_cast<size_t>(l.config.dim);
  const float* G = b.feature_outs.back().data();
  Index W = 0;
  for (size_t p = 0; p < num_passes_; ++p) {
    tapes_[p].word0 = W;
    W += tapes_[p].words();
  }
  const size_t w = static_cast<size_t>(W);
  stack_.E.resize(W, static_cast<Index>(d));
  for (size_t p = 0; p < num_passes_; ++p) stack_.E.middleRows(tapes_[p].word0, tapes_[p].words()) = tapes_[p].E;
  UploadMat(stack_.E, &b.E);

  // The softmax over Gaussians of E G^T per word, and A P.
  float* A = b.A.Reserve(w * n);
  const float softmax_scale = static_cast<float>(l.config.gaussian_softmax_scale());
  b.blas.Gemm(false, true, w, n, d, softmax_scale, b.E.data(), d, G, d, 0.0f, A, n);
  refer::cuda::SoftmaxOverGaussians(A, w, n);
  b.blas.Gemm(false, false, w, d, n, 1.0f, A, n, b.P.data(), d, 0.0f, b.AP.Reserve(w * d), d);
  stack_.AP = DownloadMat(b.AP, W, static_cast<Index>(d));
  KeysForward(l, params, &stack_);
  UploadMat(stack_.Kq, &b.Kq);
  UploadMat(stack_.Kqp, &b.Kqp);
  UploadMat(stack_.c, &b.c);
  UploadMat(stack_.V, &b.V);

  // Scores of every pass at once, then per pass its softmax over words, the
  // residual and the LayerNorm reduced to the logit and projections.
  float* B = b.B.Reserve(n * w);
  b.blas.Gemm(false, true, n, w, d, 1.0f, G, d, b.Kq.data(), d, 0.0f, B, w);
  b.blas.Gemm(false, true, n, w, d, 1.0f, b.P.data(), d, b.Kqp.data(), d, 1.0f, B, w);
  const float scale = 1.0f / std::sqrt(static_cast<float>(d));
  float* H = b.H.Reserve(n * d);
  for (size_t p = 0; p < num_passes_; ++p) {
    const InteractionTape<float>& t = tapes_[p];
    PassBuffers& pb = b.pass(p);
    const int word0 = static_cast<int>(t.word0), L = static_cast<int>(t.words());
    const int U = static_cast<int>(t.units.cols());
    refer::cuda::SoftmaxOverWords(B, n, static_cast<int>(w), word0, L, b.c.data(), scale);
    UploadMat(t.ebar, &pb.ebar);
    if (U > 0) UploadMat(t.units, &pb.units);
    CARF_CUDA_CHECK(cudaMemcpy(H, G, n * d * sizeof(float), cudaMemcpyDeviceToDevice));
    b.blas.Gemm(false, false, n, d, static_cast<size_t>(L), 1.0f, B + word0, w, b.V.data() + t.word0 * static_cast<Index>(d),
                d, 1.0f, H, d);
    refer::cuda::LayerNormForward(H, n, static_cast<int>(d), static_cast<float>(l.config.layer_norm_eps),
                                  dparams_ + l.ln_gamma, dparams_ + l.ln_beta, pb.ebar.data(),
                                  U > 0 ? pb.units.data() : nullptr, U, pb.rstd.Reserve(n), pb.base.Reserve(n),
                                  U > 0 ? pb.proj.Reserve(n * static_cast<size_t>(U)) : nullptr,
                                  U > 0 ? pb.gnorm.Reserve(n) : nullptr);
  }
}

void DeviceFieldObjective::BeginBackward() {
  Buffers& b = *buf_;
  const size_t n = layout_->num_gaussians, d = static_cast<size_t>(layout_->config.dim);
  b.dG.Zero(n * d);
  b.dP.Zero(n * d);
  for (size_t p = 0; p < num_passes_; ++p) b.pass(p).dm.Zero(n);
}

double DeviceFieldObjective::ViewBce(int pass, float offset, const ViewTerm<float>& vt, double weight, bool grads,
                                     double* dlogit_sum) {
  CARF_ASSERT(vt.pixel_weight == nullptr);  // the vote terms are CPU-only (the train stage trains on the CPU then)
  Buffers& b = *buf_;
  const size_t n = layout_->num_gaussians;
  PassBuffers& pb = b.pass(static_cast<size_t>(pass));
  refer::cuda::OffsetLogits(pb.base.data(), offset, n, b.logits.Reserve(n));
  const float* image = drenderer_->Render(vt.view, b.logits.data());
  const size_t pixels = drenderer_->Pixels(vt.view);
  CARF_ASSERT(pixels > 0);
  b.mask.Upload(vt.mask, pixels);
  const float scale = static_cast<float>(weight / static_cast<double>(pixels));
  float* dimage = grads ? b.dimage.Reserve(pixels) : nullptr;
  const double bce = b.Sum(pixels, [&](double* partials) {
    refer::cuda::BinaryCrossEntropy(image, b.mask.data(), pixels, scale, dimage, partials);
  });
  if (grads) {
    const float* dlogits = drenderer_->Backward(vt.view, dimage);
    *dlogit_sum = b.Sum(n, [&](double* partials) { refer::cuda::AccumulateDlogits(dlogits, n, pb.dm.data(), partials); });
  }
  return bce / static_cast<double>(pixels);
}

Eigen::RowVectorXd DeviceFieldObjective::Pool(const float*, size_t pass, bool lerf, size_t k) {
  const FieldLayout& l = *layout_;
  Buffers& b = *buf_;
  const size_t n = l.num_gaussians, d = static_cast<size_t>(l.config.dim);
  const InteractionTape<float>& t = tapes_[pass];
  PassBuffers& pb = b.pass(pass);
  const int U = static_cast<int>(t.units.cols());
  CARF_ASSERT(U > 0 && k <= n);
  refer::cuda::PoolingKeys(pb.proj.data(), U, pb.gnorm.data(), n, lerf, b.keys.Reserve(n), b.rows.Reserve(n));
  refer::cuda::SortKeys(b.keys.data(), b.keys_sorted.Reserve(n), b.rows.data(), b.rows_sorted.Reserve(n), n);
  pb.mark.Zero(n);
  refer::cuda::MarkRows(b.rows_sorted.data(), k, pb.mark.data());
  pb.pooled = k;
  refer::cuda::PooledRows(b.rows_sorted.data(), k, b.B.data(), static_cast<int>(stack_.words()),
                          static_cast<int>(t.word0), static_cast<int>(t.words()), b.V.data() + t.word0 * Index(d),
                          b.feature_outs.back().data(), pb.rstd.data(), static_cast<int>(d), dparams_ + l.ln_gamma,
                          dparams_ + l.ln_beta, b.pooled.Reserve(k * d));
  b.blas.RowCombination(k, d, 1.0f, b.pooled.data(), d, b.blas.Ones(k), 0.0f, b.fg.Reserve(d));
  std::vector<float> fg(d);
  b.fg.Download(fg.data(), d);
  Eigen::RowVectorXd out(static_cast<Index>(d));
  for (size_t j = 0; j < d; ++j) out[static_cast<Index>(j)] = static_cast<double>(fg[j]);
  return out / static_cast<double>(k);
}

void DeviceFieldObjective::InteractionBackward(const float* params, float* grads) {
  const FieldLayout& l = *layout_;
  Buffers& b = *buf_;
  const size_t n = l.num_gaussians, d = static_cast<size_t>(l.config.dim);
  const Index dd = static_cast<Index>(d);
  const size_t w = static_cast<size_t>(stack_.words());
  const float* G = b.feature_outs.back().data();
  const float* B = b.B.data();
  const float scale = 1.0f / std::sqrt(static_cast<float>(d));
  float* H = b.H.data();
  float* dH = b.dH.Reserve(n * d);
  float* dS = b.dS.Reserve(n * w);
  float* dV = b.dV.Reserve(w * d);

  // Per pass: LayerNorm, residual, values and the softmax over its words.
  for (size_t p = 0; p < num_passes_; ++p) {
    const InteractionTape<float>& t = tapes_[p];
    PassBuffers& pb = b.pass(p);
    const size_t word0 = static_cast<size_t>(t.word0), L = static_cast<size_t>(t.words());
    const bool shared = shares_[p].size() > 0;
    if (shared) UploadMat(shares_[p], &pb.share);
    CARF_CUDA_CHECK(cudaMemcpy(H, G, n * d * sizeof(float), cudaMemcpyDeviceToDevice));
    b.blas.Gemm(false, false, n, d, L, 1.0f, B + word0, w, b.V.data() + word0 * d, d, 1.0f, H, d);
    refer::cuda::LayerNormBackward(H, n, static_cast<int>(d), pb.rstd.data(), dparams_ + l.ln_gamma, pb.ebar.data(),
                                   pb.dm.data(), shared ? pb.mark.data() : nullptr,
                                   shared ? pb.share.data() : nullptr, dH, b.dG.data());
    // Sums over Gaussians of dm xhat, mark xhat and dm (H now holds xhat).
    float* sums = pb.sums.Reserve(2 * d + 1);
    b.blas.RowCombination(n, d, 1.0f, H, d, pb.dm.data(), 0.0f, sums);
    if (shared) b.blas.RowCombination(n, d, 1.0f, H, d, pb.mark.data(), 0.0f, sums + d);
    b.blas.RowCombination(n, 1, 1.0f, pb.dm.data(), 1, b.blas.Ones(n), 0.0f, sums + 2 * d);
    b.blas.Gemm(true, false, L, d, n, 1.0f, B + word0, w, dH, d, 0.0f, dV + word0 * d, d);
    b.blas.Gemm(false, true, n, L, d, 1.0f, dH, d, b.V.data() + word0 * d, d, 0.0f, dS + word0, w);
    refer::cuda::SoftmaxOverWordsBackward(B, dS, n, static_cast<int>(w), static_cast<int>(word0),
                                          static_cast<int>(L), scale);
  }
  // The scores' products with the stack.
  b.blas.Gemm(false, false, n, d, w, 1.0f, dS, w, b.Kq.data(), d, 1.0f, b.dG.data(), d);
  b.blas.Gemm(false, false, n, d, w, 1.0f, dS, w, b.Kqp.data(), d, 1.0f, b.dP.data(), d);
  b.blas.Gemm(true, false, w, d, n, 1.0f, dS, w, G, d, 0.0f, b.dKq.Reserve(w * d), d);
  b.blas.Gemm(true, false, w, d, n, 1.0f, dS, w, b.P.data(), d, 0.0f, b.dKqp.Reserve(w * d), d);
  b.blas.RowCombination(n, w, 1.0f, dS, w, b.blas.Ones(n), 0.0f, b.dc.Reserve(w));

  // LayerNorm's parameters and debar per pass, on the host from the sums:
  // dy_i = dm_i ebar + [i pooled] share, debar = sum_i dm_i g_i.
  ConstRowVecMap<float> gamma(params + l.ln_gamma, dd), beta(params + l.ln_beta, dd);
  RowVecMap<float> dgamma(grads + l.ln_gamma, dd), dbeta(grads + l.ln_beta, dd);
  for (size_t p = 0; p < num_passes_; ++p) {
    PassBuffers& pb = b.pass(p);
    const Mat<float> sums = DownloadMat(pb.sums, 1, 2 * dd + 1);
    const auto x1 = sums.row(0).segment(0, dd), x2 = sums.row(0).segment(dd, dd);
    const float dm_sum = sums(0, 2 * dd);
    const RowVec<float>& ebar = tapes_[p].ebar;
    debar_pass_[p] = x1.cwiseProduct(gamma) + dm_sum * beta;
    dgamma += ebar.cwiseProduct(x1);
    dbeta += dm_sum * ebar;
    if (shares_[p].size() > 0) {
      dgamma += shares_[p].cwiseProduct(x2);
      dbeta += static_cast<float>(pb.pooled) * shares_[p];
    }
  }

  // Keys and values on the host, then the softmax over Gaussians behind A P.
  const Index W = static_cast<Index>(w);
  const Mat<float> dKq = DownloadMat(b.dKq, W, dd), dKqp = DownloadMat(b.dKqp, W, dd), dVh = DownloadMat(b.dV, W, dd);
  const RowVec<float> dc = DownloadMat(b.dc, 1, W);
  KeysGrad<float> kg;
  KeysBackward(l, params, stack_, dKq, dKqp, dc, dVh, grads, &kg);
  UploadMat(kg.dAP, &b.dAP);
  UploadMat(kg.dots, &b.dots);
  float* dA = b.dA.Reserve(w * n);
  b.blas.Gemm(false, true, w, n, d, 1.0f, b.dAP.data(), d, b.P.data(), d, 0.0f, dA, n);
  b.blas.Gemm(true, false, n, d, w, 1.0f, b.A.data(), n, b.dAP.data(), d, 1.0f, b.dP.data(), d);
  refer::cuda::SoftmaxOverGaussiansBackward(b.A.data(), dA, b.dots.data(), w, n);
  const float softmax_scale = static_cast<float>(l.config.gaussian_softmax_scale());  // dL/d(s E G^T) -> dG, dE
  b.blas.Gemm(true, false, n, d, w, softmax_scale, dA, n, b.E.data(), d, 1.0f, b.dG.data(), d);
  b.blas.Gemm(false, false, w, d, n, softmax_scale, dA, n, G, d, 0.0f, b.dE.Reserve(w * d), d);
  const Mat<float> dE = kg.dE + DownloadMat(b.dE, W, dd);
  for (size_t p = 0; p < num_passes_; ++p) dE_pass_[p] += dE.middleRows(tapes_[p].word0, tapes_[p].words());
}

void DeviceFieldObjective::GaussiansBackward(const float*, const Mat<float>&, float*) {
  const FieldLayout& l = *layout_;
  Buffers& b = *buf_;
  const size_t n = l.num_gaussians, d = static_cast<size_t>(l.config.dim);
  // dL/d(raw P) in dH's buffer (free after the interaction's backward): 4 N d bytes less at the peak.
  float* draw = b.dH.Reserve(n * d);
  refer::cuda::NormaliseRowsBackward(b.dP.data(), b.P.data(), b.norms.data(), n, static_cast<int>(d), draw);
  MlpBackwardOnDevice(b.blas, l.position_mlp, dparams_, b.X.data(), n, b.position_outs, draw, dgrads_, b.back,
                      nullptr);
  MlpBackwardOnDevice(b.blas, l.feature_mlp, dparams_, dparams_ + l.features, n, b.feature_outs, b.dG.data(),
                      dgrads_, b.back, dgrads_ + l.features);
}

}  // namespace carf::refer
