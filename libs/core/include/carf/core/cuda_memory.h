// Device buffers and error checks of the CUDA code (CUDA builds only: it
// includes cuda_runtime.h; units of the CPU build never include it).
// Every CUDA call goes through CARF_CUDA_CHECK, which turns a failure into a
// carf::Error naming the call and the CUDA error, so a stage reports it in one
// line instead of crashing; out-of-memory says how much was asked for.
#pragma once

#include <cuda_runtime.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>

// kernel<<<grid, block>>>(args...), written so that the CUDA emulation of
// the tests (tests/cuda_emulation) can run the same source on the CPU.
#if defined(CARF_CUDA_EMULATION)
#define CARF_LAUNCH(kernel, grid, block) (::carf::emu::Launcher{dim3(grid), dim3(block)}.Bind(&kernel))
#else
#define CARF_LAUNCH(kernel, grid, block) kernel<<<grid, block>>>
#endif

namespace carf::cuda {

// carf::Error with the message (core/src/cuda_errors.cc: host-compiled, so that no
// nvcc unit includes the logging and formatting headers).
[[noreturn]] void ThrowCudaFailure(const char* what, const char* error_name, const char* error_string);
[[noreturn]] void ThrowCudaOutOfMemory(size_t bytes, const char* error_string);

[[noreturn]] inline void ThrowCuda(cudaError_t status, const char* what) {
  cudaGetLastError();  // clear a sticky error so the next call starts clean
  ThrowCudaFailure(what, cudaGetErrorName(status), cudaGetErrorString(status));
}

#define CARF_CUDA_CHECK(call)                                      \
  do {                                                             \
    const cudaError_t carf_cuda_status_ = (call);                  \
    if (carf_cuda_status_ != cudaSuccess) ::carf::cuda::ThrowCuda(carf_cuda_status_, #call); \
  } while (0)

// Launch errors (bad configuration) surface at the launch; faults in the
// kernel at the next synchronising call, also checked.
#define CARF_CUDA_CHECK_LAUNCH(name)                                                       \
  do {                                                                                     \
    const cudaError_t carf_cuda_status_ = cudaGetLastError();                              \
    if (carf_cuda_status_ != cudaSuccess) ::carf::cuda::ThrowCuda(carf_cuda_status_, "launch of " name); \
  } while (0)

// A growable device array: Reserve keeps the allocation when it is large
// enough, so buffers are allocated once per context and reused across calls.
template <typename T>
class DeviceBuffer {
 public:
  DeviceBuffer() = default;
  DeviceBuffer(const DeviceBuffer&) = delete;
  DeviceBuffer& operator=(const DeviceBuffer&) = delete;
  ~DeviceBuffer() {
    if (data_) cudaFree(data_);
  }

  // At least n elements (contents are not kept when it grows).
  T* Reserve(size_t n) {
    if (n > capacity_) {
      if (data_) CARF_CUDA_CHECK(cudaFree(data_));
      data_ = nullptr;
      capacity_ = 0;
      const size_t bytes = (n + n / 8) * sizeof(T);  // some headroom: sizes change by a few per call
      const cudaError_t status = cudaMalloc(&data_, bytes);
      if (status != cudaSuccess) {
        data_ = nullptr;
        cudaGetLastError();
        ThrowCudaOutOfMemory(bytes, cudaGetErrorString(status));
      }
      capacity_ = n + n / 8;
    }
    size_ = n;
    return data_;
  }

  void Upload(const T* host, size_t n) {
    Reserve(n);
    if (n) CARF_CUDA_CHECK(cudaMemcpy(data_, host, n * sizeof(T), cudaMemcpyHostToDevice));
  }
  void Download(T* host, size_t n) const {
    if (n) CARF_CUDA_CHECK(cudaMemcpy(host, data_, n * sizeof(T), cudaMemcpyDeviceToHost));
  }
  void Zero(size_t n) {
    Reserve(n);
    if (n) CARF_CUDA_CHECK(cudaMemset(data_, 0, n * sizeof(T)));
  }

  // Frees the allocation (a later Reserve allocates again).
  void Release() {
    if (data_) CARF_CUDA_CHECK(cudaFree(data_));
    data_ = nullptr;
    size_ = capacity_ = 0;
  }

  T* data() { return data_; }
  const T* data() const { return data_; }
  size_t size() const { return size_; }
  size_t bytes() const { return capacity_ * sizeof(T); }

 private:
  T* data_ = nullptr;
  size_t size_ = 0, capacity_ = 0;
};

// Blocks of 256 threads over n items.
inline unsigned BlocksFor(size_t n, unsigned threads = 256) {
  return static_cast<unsigned>((n + threads - 1) / threads);
}

}  // namespace carf::cuda
