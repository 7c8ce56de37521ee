// CUDA emulation for tests on machines without a GPU (CARF_WITH_CUDA=EMULATE,
// scripts/cuda_emulation.sh): the CUDA sources of the toolkit compiled as
// C++ against this header instead of the CUDA toolkit's, so that their
// kernels -- thread mapping, shared memory, barriers, warp shuffles, atomics,
// the CUB calls -- run on the CPU and the GPU tests compare them with the CPU
// backend. Not a simulator of a GPU's timing or memory model: one block at a
// time, its threads as cooperative fibers (ucontext) switched at every
// barrier and warp operation, device memory as host memory.
#pragma once

#include <setjmp.h>
#include <ucontext.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <vector>

// ---- keywords ---------------------------------------------------------------
#define __global__
#define __device__
#define __host__
#define __forceinline__ inline
#define __launch_bounds__(...)
#define __restrict__ __restrict
// Blocks run one at a time: a function-local static is one block's shared memory.
#define __shared__ static
#define CARF_CUDA_EMULATION 1

// ---- vector types ---------------------------------------------------------------
struct dim3 {
  unsigned x = 1, y = 1, z = 1;
  dim3(unsigned vx = 1, unsigned vy = 1, unsigned vz = 1) : x(vx), y(vy), z(vz) {}
};
struct float2 {
  float x, y;
};
struct float4 {
  float x, y, z, w;
};
struct uint2 {
  unsigned x, y;
};

// ---- runtime API (device memory is host memory) ---------------------------------
enum cudaError_t { cudaSuccess = 0, cudaErrorMemoryAllocation = 2, cudaErrorInvalidValue = 1 };
enum cudaMemcpyKind { cudaMemcpyHostToHost, cudaMemcpyHostToDevice, cudaMemcpyDeviceToHost, cudaMemcpyDeviceToDevice };
struct cudaDeviceProp {
  char name[256] = "CUDA emulation on the CPU";
};
inline const char* cudaGetErrorString(cudaError_t e) { return e == cudaSuccess ? "no error" : "emulated error"; }
inline const char* cudaGetErrorName(cudaError_t e) { return e == cudaSuccess ? "cudaSuccess" : "cudaErrorEmulated"; }
inline cudaError_t cudaGetLastError() { return cudaSuccess; }
inline cudaError_t cudaDeviceSynchronize() { return cudaSuccess; }
inline cudaError_t cudaGetDeviceCount(int* n) {
  *n = 1;
  return cudaSuccess;
}
inline cudaError_t cudaGetDeviceProperties(cudaDeviceProp* p, int) {
  *p = cudaDeviceProp{};
  return cudaSuccess;
}
template <typename T>
cudaError_t cudaMalloc(T** p, size_t bytes) {
  *p = static_cast<T*>(std::malloc(bytes ? bytes : 1));
  return *p ? cudaSuccess : cudaErrorMemoryAllocation;
}
// The emulated device has the host's memory: 8 GiB are reported.
inline cudaError_t cudaMemGetInfo(size_t* free, size_t* total) {
  *free = *total = size_t{8} << 30;
  return cudaSuccess;
}
inline cudaError_t cudaFree(void* p) {
  std::free(p);
  return cudaSuccess;
}
inline cudaError_t cudaMemcpy(void* dst, const void* src, size_t bytes, cudaMemcpyKind) {
  if (bytes) std::memcpy(dst, src, bytes);
  return cudaSuccess;
}
inline cudaError_t cudaMemset(void* dst, int value, size_t bytes) {
  if (bytes) std::memset(dst, value, bytes);
  return cudaSuccess;
}

// ---- the block scheduler ------------------------------------------------------------
namespace carf::emu {

// A fiber starts on its own stack through makecontext / swapcontext; after
// that, switches are _setjmp / _longjmp pairs, which keep the signal mask as
// it is (swapcontext's system call per switch made the emulated backward
// several times slower).
struct Fiber {
  enum State { kReady, kBlockWait, kWarpWait, kDone };
  ucontext_t context;
  jmp_buf jump;
  bool started = false;
  std::vector<char> stack;
  State state = kReady;
  dim3 thread_idx;
  uint64_t warp_ops = 0;  // warp operations done (picks the double-buffered slot)
};

struct Block {
  dim3 block_idx, block_dim, grid_dim;
  std::vector<Fiber> fibers;
  int current = 0;
  ucontext_t scheduler;
  jmp_buf scheduler_jump;
  const std::function<void()>* body = nullptr;
  int count_sum = 0, count_result = 0;           // __syncthreads_count
  std::vector<uint64_t> slots[2];                // warp operations: per thread, double-buffered
};

inline Block*& CurrentBlock() {
  static thread_local Block* block = nullptr;
  return block;
}
inline Fiber& Self() { return CurrentBlock()->fibers[CurrentBlock()->current]; }
inline int Rank() {
  const Block& b = *CurrentBlock();
  const dim3& t = b.fibers[b.current].thread_idx;
  return static_cast<int>(t.x + b.block_dim.x * (t.y + b.block_dim.y * t.z));
}
inline void Yield(Fiber::State state) {
  Block& b = *CurrentBlock();
  Fiber& f = b.fibers[b.current];
  f.state = state;
  if (_setjmp(f.jump) == 0) _longjmp(b.scheduler_jump, 1);
}

inline void FiberEntry() {
  Block& b = *CurrentBlock();
  (*b.body)();
  b.fibers[b.current].state = Fiber::kDone;
  _longjmp(b.scheduler_jump, 1);
}

// Runs fiber i of the block until it yields or finishes. Its own frame, so
// that nothing of the caller's lives across the _setjmp.
__attribute__((noinline)) inline void Resume(Block& b, int i) {
  b.current = i;
  if (_setjmp(b.scheduler_jump) != 0) return;  // the fiber jumped back
  Fiber& f = b.fibers[i];
  if (!f.started) {
    f.started = true;
    swapcontext(&b.scheduler, &f.context);  // the fiber returns by _longjmp, not here
  } else {
    _longjmp(f.jump, 1);
  }
}

// Runs every thread of one block to completion, switching at barriers.
inline void RunBlock(Block& b) {
  const int n = static_cast<int>(b.block_dim.x * b.block_dim.y * b.block_dim.z);
  constexpr size_t kStack = 256 * 1024;
  b.fibers.resize(n);
  b.slots[0].assign(n, 0);
  b.slots[1].assign(n, 0);
  for (int i = 0; i < n; ++i) {
    Fiber& f = b.fibers[i];
    f.state = Fiber::kReady;
    f.started = false;
    f.warp_ops = 0;
    f.thread_idx = dim3(i % b.block_dim.x, (i / b.block_dim.x) % b.block_dim.y, i / (b.block_dim.x * b.block_dim.y));
    if (f.stack.size() != kStack) f.stack.resize(kStack);
    getcontext(&f.context);
    f.context.uc_stack.ss_sp = f.stack.data();
    f.context.uc_stack.ss_size = kStack;
    f.context.uc_link = nullptr;
    makecontext(&f.context, FiberEntry, 0);
  }
  for (;;) {
    bool ran = false;
    for (int i = 0; i < n; ++i) {
      if (b.fibers[i].state != Fiber::kReady) continue;
      ran = true;
      Resume(b, i);
    }
    int done = 0, block_wait = 0;
    for (const Fiber& f : b.fibers) {
      done += f.state == Fiber::kDone;
      block_wait += f.state == Fiber::kBlockWait;
    }
    if (done == n) return;
    bool released = false;
    // A warp whose live threads all wait at a warp operation goes on.
    for (int w = 0; w * 32 < n; ++w) {
      int live = 0, waiting = 0;
      for (int i = w * 32; i < std::min(n, w * 32 + 32); ++i) {
        live += b.fibers[i].state != Fiber::kDone;
        waiting += b.fibers[i].state == Fiber::kWarpWait;
      }
      if (live > 0 && waiting == live) {
        for (int i = w * 32; i < std::min(n, w * 32 + 32); ++i)
          if (b.fibers[i].state == Fiber::kWarpWait) b.fibers[i].state = Fiber::kReady;
        released = true;
      }
    }
    // The block barrier: every live thread has arrived.
    if (!released && block_wait == n - done) {
      b.count_result = b.count_sum;
      b.count_sum = 0;
      for (Fiber& f : b.fibers)
        if (f.state == Fiber::kBlockWait) f.state = Fiber::kReady;
      released = true;
    }
    if (!released && !ran) std::abort();  // a barrier some threads never reach: a bug of the kernel
  }
}

inline void RunGrid(dim3 grid, dim3 block, const std::function<void()>& body) {
  // One Block per host thread, reused by every launch: its fibers' stacks are
  // allocated (and faulted in) once.
  static thread_local Block b;
  b.block_dim = block;
  b.grid_dim = grid;
  b.body = &body;
  Block* outer = CurrentBlock();
  CurrentBlock() = &b;
  for (unsigned z = 0; z < grid.z; ++z)
    for (unsigned y = 0; y < grid.y; ++y)
      for (unsigned x = 0; x < grid.x; ++x) {
        b.block_idx = dim3(x, y, z);
        RunBlock(b);
      }
  CurrentBlock() = outer;
}

// kernel<<<grid, block>>>(args...) is written CARF_LAUNCH(kernel, grid, block)(args...).
template <typename F>
struct Bound {
  dim3 grid, block;
  F* kernel;
  template <typename... A>
  void operator()(A&&... args) const {
    RunGrid(grid, block, [&] { kernel(args...); });
  }
};
struct Launcher {
  dim3 grid, block;
  template <typename F>
  Bound<F> Bind(F* kernel) const {
    return {grid, block, kernel};
  }
};

template <typename T>
inline uint64_t ToSlot(T v) {
  static_assert(sizeof(T) <= 8, "slot");
  uint64_t s = 0;
  std::memcpy(&s, &v, sizeof(T));
  return s;
}
template <typename T>
inline T FromSlot(uint64_t s) {
  T v;
  std::memcpy(&v, &s, sizeof(T));
  return v;
}

}  // namespace carf::emu

#define threadIdx (::carf::emu::Self().thread_idx)
#define blockIdx (::carf::emu::CurrentBlock()->block_idx)
#define blockDim (::carf::emu::CurrentBlock()->block_dim)
#define gridDim (::carf::emu::CurrentBlock()->grid_dim)

// ---- device functions ----------------------------------------------------------------
inline void __syncthreads() { ::carf::emu::Yield(::carf::emu::Fiber::kBlockWait); }
inline int __syncthreads_count(int predicate) {
  ::carf::emu::CurrentBlock()->count_sum += predicate != 0;
  ::carf::emu::Yield(::carf::emu::Fiber::kBlockWait);
  return ::carf::emu::CurrentBlock()->count_result;
}

// Warp operations: each thread publishes its value in a slot of the current
// buffer, the warp meets, each reads. Two buffers alternate, so a thread
// already at its next operation never overwrites what a slower one reads.
template <typename T>
inline T __shfl_down_sync(unsigned, T value, int delta) {
  using namespace ::carf::emu;
  Block& b = *CurrentBlock();
  const int rank = Rank(), lane = rank % 32;
  std::vector<uint64_t>& slots = b.slots[Self().warp_ops++ % 2];
  slots[rank] = ToSlot(value);
  Yield(Fiber::kWarpWait);
  return lane + delta < 32 ? FromSlot<T>(slots[rank + delta]) : value;
}
template <typename T>
inline T __shfl_xor_sync(unsigned, T value, int mask) {
  using namespace ::carf::emu;
  Block& b = *CurrentBlock();
  const int rank = Rank(), lane = rank % 32, first = rank - lane;
  std::vector<uint64_t>& slots = b.slots[Self().warp_ops++ % 2];
  slots[rank] = ToSlot(value);
  Yield(Fiber::kWarpWait);
  const int other = first + (lane ^ mask);
  return other < static_cast<int>(slots.size()) ? FromSlot<T>(slots[other]) : value;
}
inline int __any_sync(unsigned, int predicate) {
  using namespace ::carf::emu;
  Block& b = *CurrentBlock();
  const int rank = Rank(), first = rank - rank % 32;
  std::vector<uint64_t>& slots = b.slots[Self().warp_ops++ % 2];
  slots[rank] = predicate != 0;
  Yield(Fiber::kWarpWait);
  for (int i = first; i < first + 32 && i < static_cast<int>(slots.size()); ++i)
    if (slots[i] != 0) return 1;
  return 0;
}

namespace carf::emu {
// v[0 .. n) of every lane summed into lane 0's v as one warp operation (the
// kernels' WarpSums; lane 0 runs first after the meeting, while the others'
// arrays are still as they left them).
inline void WarpSumToLaneZero(float* v, int n) {
  Block& b = *CurrentBlock();
  const int rank = Rank(), lane = rank % 32, first = rank - lane;
  std::vector<uint64_t>& slots = b.slots[Self().warp_ops++ % 2];
  slots[rank] = reinterpret_cast<uintptr_t>(v);
  Yield(Fiber::kWarpWait);
  if (lane != 0) return;
  for (int i = first + 1; i < first + 32 && i < static_cast<int>(slots.size()); ++i) {
    const float* other = reinterpret_cast<const float*>(static_cast<uintptr_t>(slots[i]));
    for (int q = 0; q < n; ++q) v[q] += other[q];
  }
}
}  // namespace carf::emu

// One OS thread runs every fiber: atomics are plain updates.
inline float atomicAdd(float* p, float v) {
  const float old = *p;
  *p = old + v;
  return old;
}
inline double atomicAdd(double* p, double v) {
  const double old = *p;
  *p = old + v;
  return old;
}

inline unsigned __float_as_uint(float f) {
  unsigned u;
  std::memcpy(&u, &f, 4);
  return u;
}
inline float __fmul_rn(float a, float b) { return a * b; }
inline float __fadd_rn(float a, float b) { return a + b; }
inline float __fsub_rn(float a, float b) { return a - b; }
inline float __fdiv_rn(float a, float b) { return a / b; }
inline int min(int a, int b) { return a < b ? a : b; }
inline unsigned min(unsigned a, unsigned b) { return a < b ? a : b; }
inline int max(int a, int b) { return a > b ? a : b; }
inline unsigned max(unsigned a, unsigned b) { return a > b ? a : b; }
