// Messages of CUDA failures (cuda_memory.h).
#include "carf/core/cuda_memory.h"

#include "carf/core/error.h"

namespace carf::cuda {

void ThrowCudaFailure(const char* what, const char* error_name, const char* error_string) {
  ThrowError("CUDA: {} failed: {} ({})", what, error_string, error_name);
}

void ThrowCudaOutOfMemory(size_t bytes, const char* error_string) {
  ThrowError("CUDA: out of device memory allocating {:.1f} MiB ({}); use fewer Gaussians, smaller images or --device cpu",
             static_cast<double>(bytes) / 1048576.0, error_string);
}

}  // namespace carf::cuda
