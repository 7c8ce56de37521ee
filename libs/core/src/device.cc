#include "carf/core/device.h"

#include "carf/core/error.h"

namespace carf {

#ifdef CARF_WITH_CUDA
namespace detail {
int CudaRuntimeDeviceCount();  // cuda_device.cu
}
bool CudaCompiled() { return true; }
int CudaDeviceCount() { return detail::CudaRuntimeDeviceCount(); }
#else
bool CudaCompiled() { return false; }
int CudaDeviceCount() { return 0; }
#endif

Device ResolveDevice(const std::string& flag) {
  if (flag == "cpu") return Device::kCpu;
  if (flag == "auto") return CudaDeviceCount() > 0 ? Device::kCuda : Device::kCpu;
  if (flag == "cuda") {
    if (!CudaCompiled()) ThrowInput("--device cuda: this build has no CUDA backend (nvcc was not found at build time)");
    if (CudaDeviceCount() == 0) ThrowInput("--device cuda: no usable CUDA device on this machine");
    return Device::kCuda;
  }
  ThrowInput("--device must be auto, cpu or cuda (got '{}')", flag);
}

std::string DeviceName(Device device) { return device == Device::kCuda ? "cuda" : "cpu"; }

}  // namespace carf
