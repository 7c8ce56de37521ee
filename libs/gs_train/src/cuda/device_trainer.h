// TrainStep on the GPU (internal; CUDA builds): trainer.cc dispatches here
// when the raster device is CUDA. See SyncTrainerState in trainer.h for what
// stays on the device between steps.
#pragma once

#include "carf/gs_train/trainer.h"

namespace carf::gs_train::detail {

StepReport TrainStepCuda(const TrainOptions& options, double scene_extent, const splat::RasterCamera& camera,
                         const fitting::ViewImage& target, TrainerState* state, TrainScratch* scratch);

// Copies the device's newer arrays into *state (when the scratch holds them).
void SyncFromDevice(TrainScratch* scratch, TrainerState* state);

}  // namespace carf::gs_train::detail
