// The referring field's training loop on a CUDA device (docs/cuda.md): the
// CPU Trainer's sampling (StepSampler), the objective on the device
// (device_objective.h), the gradient's norm and clip, and Adam
// (fitting/device_adam.h), with the parameters, gradient and moments resident
// on the device between steps. A step reads back only the losses, the norm
// and the small arrays of the objective; TrainerState is the CPU's, so a
// checkpoint from either resumes on the other. CUDA builds only.
#pragma once

#include <memory>

#include "carf/refer/device_objective.h"
#include "carf/refer/trainer.h"

namespace carf::refer {

class DeviceTrainer {
 public:
  // InputError without a usable device or without a trainable query.
  DeviceTrainer(const FieldLayout& layout, const TrainOptions& options, const TrainingSet& data,
                DeviceLogitRenderer& renderer);
  ~DeviceTrainer();

  // One step. The first call uploads `state`; from then on its parameters
  // and moments live on the device (Sync copies them back), and later calls
  // must pass the same state. Throws Error naming the step and the loss
  // when a loss or the gradient is not finite; the state is then unchanged.
  StepReport Step(TrainerState* state);
  // Copies the device's parameters and moments into `state` (a no-op before the first step).
  void Sync(TrainerState* state) const;

  DeviceFieldObjective& objective() { return objective_; }

 private:
  struct Buffers;
  const FieldLayout* layout_;
  TrainOptions options_;
  const TrainingSet* data_;
  DeviceLogitRenderer* renderer_;
  DeviceFieldObjective objective_;
  StepSampler sampler_;
  std::unique_ptr<Buffers> buf_;
};

}  // namespace carf::refer
