// The guard against a lost object (carf_train --lift-guard, docs/refer.md):
// after training, each object's field is compared with its lift on the
// evidence both were made from, the training views' pseudo masks. A run that
// lost an object (all its phrasings fail together: measured on the sample)
// renders that object's training views far from their masks, where the lift
// does not; such an object's trained queries are then answered by the lift's
// logits. Text never trained on is still answered by the field.
#pragma once

#include <cstddef>
#include <vector>

#include "carf/refer/lift.h"

namespace carf::refer {

// The lift must beat the field by more than this many standard errors.
inline constexpr double kGuardZ = 2.0;

struct GuardDecision {
  std::vector<char> use_lift;                           // per query
  std::vector<double> field_agreement, lift_agreement;  // per query: its object's mean over the masks
  std::vector<double> z;  // per query: its object's mean difference (lift - field) over its standard error
};

// `field_logits` per query (the field's per-Gaussian logits under the mean
// camera), `lift` per query (the votes it trained on). Per object (the
// queries of TrainQuery::object pooled; the object of each masked query):
// the mean IoU over every mask of its queries of the rendered logit > 0 with
// the mask, for the field and for the lift. The lift answers where it agrees
// more by over kGuardZ standard errors of the mean paired difference (the
// same masks; an object both answer alike differs by noise and keeps the
// field). Queries without masks, or of objects with one mask, keep the field.
// `lift_agreement`, when given, is MaskAgreements(lift, set, renderer) already
// measured (the train stage measures it once, with the votes), not rendered again.
GuardDecision GuardByObject(const TrainingSet& set, ViewRenderer& renderer, const std::vector<QueryVotes>& lift,
                            const std::vector<std::vector<float>>& field_logits,
                            const MaskWeights* lift_agreement = nullptr);

}  // namespace carf::refer
