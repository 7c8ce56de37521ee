// Helpers of the GPU tests (tests/splat/cuda_parity_test.cc,
// tests/gs_train/cuda_pretrain_test.cc): the skip without a device, the error
// measure they compare CUDA with the CPU by, and device copies of arrays.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#if defined(CARF_WITH_CUDA)
#include <cuda_runtime.h>
#endif

#include "carf/core/device.h"

// Skips the test with one line where the CUDA backend or a device is missing.
#define CARF_REQUIRE_CUDA()                                                                       \
  do {                                                                                            \
    if (!::carf::CudaCompiled()) GTEST_SKIP() << "no CUDA backend in this build (nvcc was not found)"; \
    if (::carf::CudaDeviceCount() == 0) GTEST_SKIP() << "no CUDA device on this machine: GPU test skipped"; \
  } while (0)

namespace carf::testing {

inline double MaxAbs(const std::vector<float>& v) {
  double m = 0;
  for (float x : v) m = std::max(m, std::abs(static_cast<double>(x)));
  return m;
}

inline double MaxAbsDiff(const std::vector<float>& a, const std::vector<float>& b) {
  EXPECT_EQ(a.size(), b.size());
  double m = 0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i)
    m = std::max(m, std::abs(static_cast<double>(a[i]) - b[i]));
  return m;
}

// Largest difference relative to the reference array's largest magnitude
// (gradients of single Gaussians can be tiny, so per-element ratios would
// measure noise).
inline double RelativeError(const std::vector<float>& value, const std::vector<float>& reference) {
  const double scale = MaxAbs(reference);
  if (scale == 0) return MaxAbs(value);
  return MaxAbsDiff(value, reference) / scale;
}

#if defined(CARF_WITH_CUDA)
// A device copy of a host array, freed with the object.
struct DeviceArray {
  float* ptr = nullptr;
  size_t n = 0;
  explicit DeviceArray(const std::vector<float>& host) : n(host.size()) {
    EXPECT_EQ(cudaMalloc(&ptr, std::max<size_t>(1, n) * sizeof(float)), cudaSuccess);
    if (n) {
      EXPECT_EQ(cudaMemcpy(ptr, host.data(), n * sizeof(float), cudaMemcpyHostToDevice), cudaSuccess);
    }
  }
  ~DeviceArray() { cudaFree(ptr); }
  DeviceArray(const DeviceArray&) = delete;
  DeviceArray& operator=(const DeviceArray&) = delete;
  std::vector<float> ToHost() const;
};

inline std::vector<float> ToHost(const float* device, size_t n) {
  std::vector<float> v(n);
  if (n) {
    EXPECT_EQ(cudaMemcpy(v.data(), device, n * sizeof(float), cudaMemcpyDeviceToHost), cudaSuccess);
  }
  return v;
}

inline std::vector<float> DeviceArray::ToHost() const { return testing::ToHost(ptr, n); }
#endif

}  // namespace carf::testing
