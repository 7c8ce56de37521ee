// CUDA runtime queries for device selection (compiled only with nvcc).
#include <cuda_runtime.h>

namespace carf::detail {

int CudaRuntimeDeviceCount() {
  int count = 0;
  // No driver or no device: report none instead of failing.
  if (cudaGetDeviceCount(&count) != cudaSuccess) {
    cudaGetLastError();  // clear the sticky error state
    return 0;
  }
  return count;
}

}  // namespace carf::detail
