#include "carf/refer/device_trainer.h"

#include <chrono>
#include <cmath>

#include "carf/core/cuda_memory.h"
#include "carf/core/error.h"
#include "carf/fitting/device_adam.h"
#include "model/cuda/field_kernels.h"

namespace carf::refer {

using carf::cuda::DeviceBuffer;

struct DeviceTrainer::Buffers {
  bool uploaded = false;
  DeviceBuffer<float> params, grads;
  DeviceBuffer<float> m[kNumLrGroups], v[kNumLrGroups];  // per group, group-local
  DeviceBuffer<double> partials, sum;
};

DeviceTrainer::DeviceTrainer(const FieldLayout& layout, const TrainOptions& options, const TrainingSet& data,
                             DeviceLogitRenderer& renderer)
    : layout_(&layout),
      options_(options),
      data_(&data),
      renderer_(&renderer),
      objective_(layout),
      sampler_(options, data),
      buf_(std::make_unique<Buffers>()) {}

DeviceTrainer::~DeviceTrainer() = default;

void DeviceTrainer::Sync(TrainerState* state) const {
  const Buffers& b = *buf_;
  if (!b.uploaded) return;
  b.params.Download(state->params.data(), state->params.size());
  for (size_t g = 0; g < kNumLrGroups; ++g) {
    b.m[g].Download(state->adam[g].m.data(), state->adam[g].m.size());
    b.v[g].Download(state->adam[g].v.data(), state->adam[g].v.size());
  }
}

StepReport DeviceTrainer::Step(TrainerState* state) {
  Buffers& b = *buf_;
  const size_t total = layout_->params.total();
  if (!b.uploaded) {
    CARF_ASSERT(state->params.size() == total);
    b.params.Upload(state->params.data(), total);
    for (size_t g = 0; g < kNumLrGroups; ++g) {
      b.m[g].Upload(state->adam[g].m.data(), state->adam[g].m.size());
      b.v[g].Upload(state->adam[g].v.data(), state->adam[g].v.size());
    }
    b.uploaded = true;
  }
  fitting::Rng rng = state->rng;  // committed only after a good step
  StepProblem<float> pb;
  StepReport report = sampler_.Sample(state->step, rng, &pb);

  b.grads.Zero(total);
  report.losses = objective_.Evaluate(b.params.data(), pb, *renderer_, b.grads.data());
  const auto t0 = std::chrono::steady_clock::now();
  const size_t blocks = refer::cuda::SumBlocks(total);
  refer::cuda::SumSquares(b.grads.data(), total, b.partials.Reserve(blocks));
  refer::cuda::FinishSum(b.partials.data(), blocks, b.sum.Reserve(1));
  double norm2 = 0;
  b.sum.Download(&norm2, 1);
  report.grad_norm = std::sqrt(norm2);
  CheckStepFinite(report, *data_);  // before any update: a bad step changes nothing
  report.clipped = options_.clip_norm > 0 && report.grad_norm > options_.clip_norm;
  if (report.clipped) {
    refer::cuda::Scale(b.grads.data(), total, static_cast<float>(options_.clip_norm / report.grad_norm));
  }
  const fitting::AdamOptions adam = FieldAdamOptions();
  const std::array<double, kNumLrGroups> lrs = LearningRates(options_, report.step);
  layout_->params.ForEachGroup([&](size_t g, size_t begin, size_t end) {
    fitting::DeviceAdamStep(adam, lrs[g], lrs[g], 0, b.grads.data() + begin, end - begin, b.params.data() + begin,
                          b.m[g].data(), b.v[g].data(), &state->adam[g]);
  });
  CARF_CUDA_CHECK(cudaDeviceSynchronize());  // the step's time includes its kernels
  report.losses.profile.optimiser +=
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  state->rng = rng;
  state->step = report.step;
  return report;
}

}  // namespace carf::refer
