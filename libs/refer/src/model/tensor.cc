#include "carf/refer/tensor.h"

#include <algorithm>

#include "carf/core/error.h"
#include "carf/core/thread_pool.h"

namespace carf::refer {

const char* LrGroupName(LrGroup group) {
  switch (group) {
    case LrGroup::kFeatures: return "features";
    case LrGroup::kField: return "field";
    case LrGroup::kText: return "text";
    case LrGroup::kCamera: return "camera";
  }
  return "?";
}

size_t ParamLayout::Add(const std::string& name, std::vector<int64_t> shape, LrGroup group) {
  const int g = static_cast<int>(group);
  CARF_ASSERT(g >= last_group_);
  CARF_ASSERT(Find(name) == nullptr);
  for (int k = last_group_ + 1; k <= g; ++k) group_begin_[k] = total_;
  last_group_ = g;
  for (int k = g + 1; k < kNumLrGroups; ++k) group_begin_[k] = total_;
  TensorSlot slot;
  slot.name = name;
  slot.size = 1;
  for (int64_t d : shape) {
    CARF_ASSERT(d >= 0);
    slot.size *= static_cast<size_t>(d);
  }
  slot.shape = std::move(shape);
  slot.offset = total_;
  slot.group = group;
  total_ += slot.size;
  for (int k = g + 1; k < kNumLrGroups; ++k) group_begin_[k] = total_;
  slots_.push_back(std::move(slot));
  return slots_.back().offset;
}

const TensorSlot* ParamLayout::Find(const std::string& name) const {
  for (const TensorSlot& s : slots_) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

size_t ParamLayout::GroupEnd(LrGroup group) const {
  const int g = static_cast<int>(group);
  return g + 1 < kNumLrGroups ? group_begin_[g + 1] : total_;
}

BlockPartition::BlockPartition(size_t n, int num_blocks) : rows(n), blocks(std::max(1, num_blocks)) {}

void ForEachBlock(const BlockPartition& part, const std::function<void(int)>& fn) {
  if (part.blocks == 1) {
    fn(0);
    return;
  }
  ThreadPool::Global().ParallelFor(0, part.blocks, [&](std::ptrdiff_t b) { fn(static_cast<int>(b)); });
}

}  // namespace carf::refer
