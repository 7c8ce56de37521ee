// Compute device selection (`--device auto|cpu|cuda`). The CUDA backend is
// compiled whenever nvcc is present at build time and used only when a device
// exists at run time, so one binary serves laptops and GPU machines.
#pragma once

#include <string>

namespace carf {

enum class Device { kCpu, kCuda };

// True when this build contains the CUDA backend.
bool CudaCompiled();

// Number of usable CUDA devices (0 without the backend, a driver or a GPU).
int CudaDeviceCount();

// "auto" -> CUDA when a device exists, else CPU; "cpu"; "cuda" (InputError
// when no device is usable). Other strings are InputError.
Device ResolveDevice(const std::string& flag);

std::string DeviceName(Device device);

}  // namespace carf
