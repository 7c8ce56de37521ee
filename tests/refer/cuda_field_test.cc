// The referring field's step on the GPU against the CPU objective
// (objective_test.cc checks that one against the naive reference and finite
// differences): losses, per-view BCE and every parameter's gradient, for
// every camera fusion, both selections, one to three GCLA views and several
// query terms per step. Skips without a device (scripts/gpu_check.sh runs
// label gpu; scripts/cuda_emulation.sh runs it on the CPU).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "gpu_test_support.h"
#include "refer_test_util.h"

#if defined(CARF_WITH_CUDA)
#include "carf/core/cuda_memory.h"
#include "carf/refer/device_objective.h"
#endif

namespace carf::refer {
namespace {

#if defined(CARF_WITH_CUDA)
using carf::cuda::DeviceBuffer;

// The dense float renderer of the CPU test behind the device interface (the
// test is of the objective; the device renderers have their own).
class HostBackedRenderer : public DeviceLogitRenderer {
 public:
  explicit HostBackedRenderer(testing::DenseRendererF* r) : r_(r) {}
  size_t Pixels(int view) const override { return r_->Pixels(view); }
  const float* Render(int view, const float* logits) override {
    std::vector<float> host(static_cast<size_t>(r_->weights[static_cast<size_t>(view)].cols()));
    CARF_CUDA_CHECK(cudaMemcpy(host.data(), logits, host.size() * sizeof(float), cudaMemcpyDeviceToHost));
    std::vector<float> image;
    r_->Render(view, host.data(), &image);
    image_.Upload(image.data(), image.size());
    return image_.data();
  }
  const float* Backward(int view, const float* dimage) override {
    std::vector<float> host(r_->Pixels(view));
    CARF_CUDA_CHECK(cudaMemcpy(host.data(), dimage, host.size() * sizeof(float), cudaMemcpyDeviceToHost));
    std::vector<float> dl;
    r_->Backward(view, host.data(), &dl);
    dlogits_.Upload(dl.data(), dl.size());
    return dlogits_.data();
  }

 private:
  testing::DenseRendererF* r_;
  DeviceBuffer<float> image_, dlogits_;
};

struct Case {
  CamFusion fusion;
  Selection selection;
  int views, terms, dim;
};

std::string Name(const Case& c) {
  return std::string(CamFusionName(c.fusion)) + "/" + SelectionName(c.selection) + "/views " +
         std::to_string(c.views) + "/terms " + std::to_string(c.terms) + "/d " + std::to_string(c.dim);
}

void ExpectDeviceMatchesCpu(const Case& c) {
  FieldConfig config = testing::TinyConfig(c.fusion, c.selection);
  config.dim = c.dim;
  auto t = testing::MakeTinyProblem(config, c.views, 700, 5, c.terms);
  auto f = testing::ToFloat(*t);
  FieldObjective<float> cpu(*t->layout, 2);
  std::vector<float> cpu_grads(f->params.size(), 0.0f);
  const StepLosses lc = cpu.Evaluate(f->params.data(), f->problem, f->renderer, cpu_grads.data());

  DeviceFieldObjective gpu(*t->layout);
  HostBackedRenderer renderer(&f->renderer);
  const std::vector<float> params(f->params.begin(), f->params.end());
  carf::testing::DeviceArray dparams(params);
  carf::testing::DeviceArray dgrads(std::vector<float>(params.size(), 0.0f));
  const StepLosses lg = gpu.Evaluate(dparams.ptr, f->problem, renderer, dgrads.ptr);
  const std::vector<float> gpu_grads = dgrads.ToHost();

  EXPECT_NEAR(lg.total, lc.total, 1e-4 * std::abs(lc.total)) << Name(c);
  EXPECT_NEAR(lg.contrastive, lc.contrastive, 1e-4 * std::abs(lc.contrastive) + 1e-7) << Name(c);
  ASSERT_EQ(lg.bce.size(), lc.bce.size());
  for (size_t v = 0; v < lc.bce.size(); ++v) EXPECT_NEAR(lg.bce[v], lc.bce[v], 1e-4 * lc.bce[v]) << Name(c);
  EXPECT_EQ(lg.pooled, lc.pooled);
  // Each slot's error relative to its largest entry, with a floor of 1e-6 of
  // the largest gradient overall: the keys' biases (and A P's weight, A P
  // being nearly the same row for every word) have gradients that are zero
  // but for rounding (a shift of a pass's keys leaves its softmax unchanged),
  // about 1e-10 of the rest, where both devices report rounding noise.
  const double global = carf::testing::MaxAbs(cpu_grads);
  for (const TensorSlot& slot : t->layout->params.slots()) {
    const std::vector<float> a(gpu_grads.begin() + static_cast<std::ptrdiff_t>(slot.offset),
                               gpu_grads.begin() + static_cast<std::ptrdiff_t>(slot.offset + slot.size));
    const std::vector<float> b(cpu_grads.begin() + static_cast<std::ptrdiff_t>(slot.offset),
                               cpu_grads.begin() + static_cast<std::ptrdiff_t>(slot.offset + slot.size));
    const double scale = std::max(carf::testing::MaxAbs(b), 1e-6 * global);
    EXPECT_LE(carf::testing::MaxAbsDiff(a, b), 1e-3 * scale) << Name(c) << " " << slot.name << ": largest "
                                                            << carf::testing::MaxAbs(b);
  }
  // The forward alone gives the same losses.
  const StepLosses lf = gpu.Evaluate(dparams.ptr, f->problem, renderer, nullptr);
  EXPECT_DOUBLE_EQ(lf.total, lg.total) << Name(c);
}
#endif

TEST(CudaFieldTest, StepMatchesCpuForEveryFusionAndSelection) {
  CARF_REQUIRE_CUDA();
#if defined(CARF_WITH_CUDA)
  for (CamFusion fusion : {CamFusion::kNone, CamFusion::kMlp, CamFusion::kPost, CamFusion::kLang}) {
    for (Selection selection : {Selection::kCosine, Selection::kLerf}) {
      ExpectDeviceMatchesCpu({fusion, selection, 2, 2, 8});
    }
  }
#endif
}

TEST(CudaFieldTest, StepMatchesCpuForViewCountsAndWidths) {
  CARF_REQUIRE_CUDA();
#if defined(CARF_WITH_CUDA)
  // One view; three views with the per-view passes of lang; a width over one warp.
  ExpectDeviceMatchesCpu({CamFusion::kMlp, Selection::kCosine, 1, 1, 8});
  ExpectDeviceMatchesCpu({CamFusion::kLang, Selection::kLerf, 3, 1, 8});
  ExpectDeviceMatchesCpu({CamFusion::kMlp, Selection::kLerf, 2, 3, 40});
#endif
}

}  // namespace
}  // namespace carf::refer
