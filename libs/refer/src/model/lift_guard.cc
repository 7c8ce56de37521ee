#include "carf/refer/lift_guard.h"

#include <algorithm>
#include <cmath>

#include "carf/core/error.h"

namespace carf::refer {

GuardDecision GuardByObject(const TrainingSet& set, ViewRenderer& renderer, const std::vector<QueryVotes>& lift,
                            const std::vector<std::vector<float>>& field_logits, const MaskWeights* lift_agreement) {
  const size_t nq = set.queries.size();
  CARF_ASSERT(lift.size() == nq && field_logits.size() == nq);
  // The field's logits in the lift's clothes: MaskAgreements renders LiftLogits, the fitted logits when given.
  std::vector<QueryVotes> field(nq);
  for (size_t q = 0; q < nq; ++q) field[q].logit = field_logits[q];
  const MaskWeights a_field = MaskAgreements(field, set, renderer);
  const MaskWeights a_lift = lift_agreement ? *lift_agreement : MaskAgreements(lift, set, renderer);
  CARF_ASSERT(a_lift.size() == nq);
  for (size_t q = 0; q < nq; ++q) CARF_ASSERT(a_lift[q].size() == a_field[q].size());
  // Per object, over every mask of its queries: the mean and spread of the
  // lift's agreement minus the field's (a paired difference: the same mask).
  const size_t nobj = std::max<size_t>(set.objects.size(), 1);
  std::vector<double> sum_field(nobj, 0.0), sum_lift(nobj, 0.0), sum_d2(nobj, 0.0), masks(nobj, 0.0);
  for (size_t q = 0; q < nq; ++q) {
    const size_t o = static_cast<size_t>(set.queries[q].object);
    CARF_ASSERT(o < nobj);
    for (size_t k = 0; k < a_field[q].size(); ++k) {
      sum_field[o] += a_field[q][k];
      sum_lift[o] += a_lift[q][k];
      sum_d2[o] += (a_lift[q][k] - a_field[q][k]) * (a_lift[q][k] - a_field[q][k]);
      masks[o] += 1;
    }
  }
  GuardDecision d;
  d.use_lift.assign(nq, 0);
  d.field_agreement.assign(nq, 0.0);
  d.lift_agreement.assign(nq, 0.0);
  d.z.assign(nq, 0.0);
  for (size_t q = 0; q < nq; ++q) {
    const size_t o = static_cast<size_t>(set.queries[q].object);
    if (set.queries[q].mask_views.empty() || masks[o] < 2) continue;
    const double n = masks[o], mean = (sum_lift[o] - sum_field[o]) / n;
    const double var = std::max(sum_d2[o] / n - mean * mean, 0.0) * n / (n - 1);
    d.field_agreement[q] = sum_field[o] / n;
    d.lift_agreement[q] = sum_lift[o] / n;
    // The lift must be better beyond twice the standard error of the mean
    // difference: objects where both agree alike keep the field.
    d.z[q] = var > 0 ? mean / std::sqrt(var / n) : (mean > 0 ? kGuardZ + 1 : 0.0);
    d.use_lift[q] = d.z[q] > kGuardZ;
  }
  return d;
}

}  // namespace carf::refer
