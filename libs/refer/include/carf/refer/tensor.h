// Dense algebra of the referring field: row-major Eigen aliases, the flat
// parameter vector's layout, and the fixed partition of Gaussians into blocks.
//
// Every trainable tensor lives in one flat vector (params), in a layout of
// named slots; gradients, Adam moments and checkpoints use the same layout.
// Slots of one learning-rate group are contiguous, so an optimiser treats a
// group as one array.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/StdVector>

namespace carf::refer {

template <typename T>
using Mat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <typename T>
using RowVec = Eigen::Matrix<T, 1, Eigen::Dynamic>;
template <typename T>
using MatMap = Eigen::Map<Mat<T>>;
template <typename T>
using ConstMatMap = Eigen::Map<const Mat<T>>;
template <typename T>
using RowVecMap = Eigen::Map<RowVec<T>>;
template <typename T>
using ConstRowVecMap = Eigen::Map<const RowVec<T>>;

// Flat arrays that Eigen maps: aligned as Eigen's own allocations, because
// Eigen's vectorised reductions and matrix-vector products split a mapped
// array at its first aligned element, so their rounding (and a run's bits)
// would otherwise depend on where malloc put the array.
template <typename T>
using AlignedVector = std::vector<T, Eigen::aligned_allocator<T>>;

// A row-major matrix whose storage only grows: a shape seen before (or a
// smaller one) allocates nothing, so per-step shapes that vary with the
// query's word count keep the step allocation-free.
template <typename T>
class GrowMat {
 public:
  void Resize(Eigen::Index rows, Eigen::Index cols) {
    rows_ = rows;
    cols_ = cols;
    const size_t n = static_cast<size_t>(rows) * static_cast<size_t>(cols);
    if (buf_.size() < n) buf_.resize(n);
  }
  MatMap<T> map() { return MatMap<T>(buf_.data(), rows_, cols_); }
  ConstMatMap<T> map() const { return ConstMatMap<T>(buf_.data(), rows_, cols_); }
  Eigen::Index rows() const { return rows_; }
  Eigen::Index cols() const { return cols_; }

 private:
  AlignedVector<T> buf_;
  Eigen::Index rows_ = 0, cols_ = 0;
};

// out[0, cols) += the column sums of a row-major block, row by row
// (vectorised along the row; a colwise() reduction would stride down columns).
template <typename T, typename M>
void AddColumnSums(const M& m, T* out) {
  Eigen::Map<Eigen::Matrix<T, 1, Eigen::Dynamic>> acc(out, m.cols());
  for (Eigen::Index i = 0; i < m.rows(); ++i) acc += m.row(i);
}

// Learning-rate groups, in layout order.
// kFeatures: the per-Gaussian features; kField: the shared weights of the
// Gaussian branch and the interaction.
enum class LrGroup : int { kFeatures = 0, kField = 1, kText = 2, kCamera = 3 };
inline constexpr int kNumLrGroups = 4;
const char* LrGroupName(LrGroup group);

struct TensorSlot {
  std::string name;
  std::vector<int64_t> shape;
  size_t offset = 0;
  size_t size = 0;
  LrGroup group = LrGroup::kField;
};

class ParamLayout {
 public:
  // Appends a slot; groups must be added in non-decreasing order (InternalError otherwise).
  size_t Add(const std::string& name, std::vector<int64_t> shape, LrGroup group);
  const std::vector<TensorSlot>& slots() const { return slots_; }
  const TensorSlot* Find(const std::string& name) const;
  size_t total() const { return total_; }
  // [begin, end) of a group's values.
  size_t GroupBegin(LrGroup group) const { return group_begin_[static_cast<int>(group)]; }
  size_t GroupEnd(LrGroup group) const;
  // fn(group index, begin, end) for every non-empty group, in order: the
  // optimiser's walk over its learning-rate groups (CPU and CUDA trainers).
  template <typename Fn>
  void ForEachGroup(Fn&& fn) const {
    for (int g = 0; g < kNumLrGroups; ++g) {
      const size_t begin = GroupBegin(static_cast<LrGroup>(g)), end = GroupEnd(static_cast<LrGroup>(g));
      if (end > begin) fn(static_cast<size_t>(g), begin, end);
    }
  }

 private:
  std::vector<TensorSlot> slots_;
  size_t total_ = 0;
  size_t group_begin_[kNumLrGroups] = {0, 0, 0};
  int last_group_ = 0;
};

// Rows [begin(b), end(b)) of block b: a fixed, even split of n rows into
// `blocks` parts, independent of thread scheduling.
struct BlockPartition {
  size_t rows = 0;
  int blocks = 1;
  BlockPartition() = default;
  BlockPartition(size_t n, int num_blocks);
  size_t begin(int b) const { return rows * static_cast<size_t>(b) / static_cast<size_t>(blocks); }
  size_t end(int b) const { return rows * static_cast<size_t>(b + 1) / static_cast<size_t>(blocks); }
  size_t size(int b) const { return end(b) - begin(b); }
};

// Runs fn(block) for every block of `part` on the global pool.
void ForEachBlock(const BlockPartition& part, const std::function<void(int)>& fn);

}  // namespace carf::refer
