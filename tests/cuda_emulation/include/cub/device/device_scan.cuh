// CUDA emulation (see cuda_runtime.h): cub::DeviceScan on the CPU, the same
// two-call protocol (a null scratch pointer asks for the scratch size).
#pragma once

#include <cstddef>

#include "cuda_runtime.h"

namespace cub {

struct DeviceScan {
  template <typename In, typename Out>
  static cudaError_t InclusiveSum(void* scratch, size_t& bytes, In in, Out out, size_t n) {
    if (scratch == nullptr) {
      bytes = 1;
      return cudaSuccess;
    }
    if (n == 0) return cudaSuccess;
    auto sum = in[0];
    out[0] = sum;
    for (size_t i = 1; i < n; ++i) out[i] = sum = sum + in[i];
    return cudaSuccess;
  }
  template <typename In, typename Out>
  static cudaError_t ExclusiveSum(void* scratch, size_t& bytes, In in, Out out, size_t n) {
    if (scratch == nullptr) {
      bytes = 1;
      return cudaSuccess;
    }
    decltype(in[0] + in[0]) sum{};
    for (size_t i = 0; i < n; ++i) {
      const auto v = in[i];
      out[i] = sum;
      sum = sum + v;
    }
    return cudaSuccess;
  }
};

}  // namespace cub
