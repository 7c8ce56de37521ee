// The parameter groups of a GaussianSet and their Adam state.
//
// The trainer owns this state (the Gaussian set holds parameters only);
// densification reindexes it together with the parameters (densify.h).
#pragma once

#include <array>

#include "carf/fitting/adam.h"

namespace carf::gs_train {

// The groups of a GaussianSet, in this order.
enum class ParamGroup { kMeans = 0, kLogScales, kRotations, kLogitOpacities, kSh, kCount };
inline constexpr int kNumParamGroups = static_cast<int>(ParamGroup::kCount);

inline const char* ParamGroupName(ParamGroup group) {
  switch (group) {
    case ParamGroup::kMeans: return "means";
    case ParamGroup::kLogScales: return "log_scales";
    case ParamGroup::kRotations: return "rotations";
    case ParamGroup::kLogitOpacities: return "logit_opacities";
    case ParamGroup::kSh: return "sh";
    case ParamGroup::kCount: break;
  }
  return "?";
}

struct AdamState {
  std::array<fitting::AdamMoments, kNumParamGroups> groups;
  fitting::AdamMoments& operator[](ParamGroup g) { return groups[static_cast<int>(g)]; }
  const fitting::AdamMoments& operator[](ParamGroup g) const { return groups[static_cast<int>(g)]; }
};

}  // namespace carf::gs_train
