// The per-Gaussian gradient record of the compositing stage: what a tile
// backward accumulates for each Gaussian (dL/dmean2d, dL/dconic, dL/dopacity,
// dL/ddepth, then dL/dcolour per channel) before the preprocessing backward
// turns it into gradients of the Gaussians' parameters. One layout for both
// backends: the CPU's records are indexed by depth rank
// (RasterContext::slot_grads), the CUDA backend's by Gaussian index
// (N x (kGColor + C)).
#pragma once

namespace carf::splat {

enum GradRecordSlot { kGMeanX = 0, kGMeanY, kGConicA, kGConicB, kGConicC, kGOpacity, kGDepth, kGColor };

}  // namespace carf::splat
