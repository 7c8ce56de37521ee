// CUDA emulation (see cuda_runtime.h): cub::DeviceRadixSort::SortPairs on
// the CPU: a stable sort by the key bits [begin_bit, end_bit), as CUB's.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <numeric>
#include <vector>

#include "cuda_runtime.h"

namespace cub {

struct DeviceRadixSort {
  template <typename K, typename V>
  static cudaError_t SortPairs(void* scratch, size_t& bytes, const K* keys_in, K* keys_out, const V* values_in,
                               V* values_out, size_t n, int begin_bit = 0, int end_bit = sizeof(K) * 8) {
    if (scratch == nullptr) {
      bytes = 1;
      return cudaSuccess;
    }
    const int width = end_bit - begin_bit;
    const uint64_t mask = width >= 64 ? ~uint64_t(0) : ((uint64_t(1) << width) - 1);
    auto bits = [&](K k) { return (static_cast<uint64_t>(k) >> begin_bit) & mask; };
    std::vector<size_t> order(n);
    std::iota(order.begin(), order.end(), size_t(0));
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return bits(keys_in[a]) < bits(keys_in[b]); });
    std::vector<K> k(n);
    std::vector<V> v(n);
    for (size_t i = 0; i < n; ++i) {
      k[i] = keys_in[order[i]];
      v[i] = values_in[order[i]];
    }
    std::copy(k.begin(), k.end(), keys_out);
    std::copy(v.begin(), v.end(), values_out);
    return cudaSuccess;
  }
};

}  // namespace cub
