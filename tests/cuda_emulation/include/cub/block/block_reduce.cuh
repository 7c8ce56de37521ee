// CUDA emulation (see cuda_runtime.h): cub::BlockReduce::Sum over a block,
// the aggregate valid in thread 0 as CUB's.
#pragma once

#include "cuda_runtime.h"

namespace cub {

template <typename T, int kThreads>
class BlockReduce {
 public:
  struct TempStorage {
    T values[kThreads];
  };
  explicit BlockReduce(TempStorage& storage) : storage_(storage) {}
  T Sum(T value) {
    const int rank = ::carf::emu::Rank();
    storage_.values[rank] = value;
    __syncthreads();
    T total{};
    if (rank == 0)
      for (int i = 0; i < kThreads; ++i) total += storage_.values[i];
    return total;
  }

 private:
  TempStorage& storage_;
};

}  // namespace cub
