// adam.h's AdamUpdate on arrays in CUDA device memory (CUDA builds only):
// the same update in float, in the same order of operations, one thread per
// value. The moments' step count stays on the host (moments->step; m and v
// of `moments` are not touched, the device arrays m and v are).
#pragma once

#include <cstddef>

#include "carf/fitting/adam.h"

namespace carf::fitting {

// lr_dc for every value, or, when period > 0, lr_dc for value i with
// i % period < 3 and lr_rest for the others (the SH group).
void DeviceAdamStep(const AdamOptions& options, double lr_dc, double lr_rest, int period, const float* grads,
                    size_t count, float* params, float* m, float* v, AdamMoments* moments);

}  // namespace carf::fitting
