#include "carf/synthscene/pseudo_masks.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "carf/core/error.h"
#include "carf/synthscene/random.h"
#include "carf/synthscene/texture.h"

namespace carf::synth {

void PseudoMaskOptions::Check() const {
  for (double p : {empty_probability, distractor_probability, hole_probability, missed_part_probability}) {
    if (!(p >= 0.0 && p <= 1.0)) ThrowInput("pseudo-mask probabilities must be in [0, 1], got {}", p);
  }
  if (!(boundary_noise_px >= 0.0 && boundary_noise_px <= 20.0)) ThrowInput("--mask-noise must be in [0, 20] px");
  if (min_visible_pixels < 1) ThrowInput("min_visible_pixels must be >= 1");
}

const char* PseudoMaskKindName(PseudoMaskKind k) {
  switch (k) {
    case PseudoMaskKind::kNotVisible: return "not_visible";
    case PseudoMaskKind::kEmpty: return "empty";
    case PseudoMaskKind::kTarget: return "target";
    case PseudoMaskKind::kDistractor: return "distractor";
  }
  return "?";
}

cv::Mat LabelMask(const cv::Mat& instance, int label) {
  CARF_ASSERT(instance.type() == CV_8UC1);
  cv::Mat m;
  cv::compare(instance, cv::Scalar(label), m, cv::CMP_EQ);  // 255 where equal
  return m;
}

namespace {

// A ragged boundary: the signed distance to the true boundary is compared
// with a smooth noise field, so the edge wanders by up to `amplitude` pixels
// with a correlation length of a few pixels, and a random bias grows or
// shrinks the whole mask a little.
cv::Mat RaggedBoundary(const cv::Mat& mask, double amplitude, Rng& rng) {
  if (amplitude <= 0.0) return mask.clone();
  cv::Mat inside, outside;
  cv::distanceTransform(mask, inside, cv::DIST_L2, 3);
  cv::Mat inv;
  cv::bitwise_not(mask, inv);
  cv::distanceTransform(inv, outside, cv::DIST_L2, 3);
  const uint64_t noise_seed = rng.Bits();
  const double bias = rng.Uniform(-0.6, 0.6) * amplitude;
  const double cell = rng.Uniform(3.0, 6.0);
  cv::Mat out(mask.size(), CV_8UC1);
  for (int y = 0; y < mask.rows; ++y) {
    const float* in_row = inside.ptr<float>(y);
    const float* out_row = outside.ptr<float>(y);
    uint8_t* o = out.ptr<uint8_t>(y);
    for (int x = 0; x < mask.cols; ++x) {
      // signed distance: > 0 inside the true mask, < 0 outside.
      const double sd = in_row[x] > 0.0f ? in_row[x] - 0.5 : -(out_row[x] - 0.5);
      if (std::abs(sd) > 3.0 * amplitude + 2.0) {
        o[x] = sd > 0 ? 255 : 0;
        continue;
      }
      const double n = 2.0 * ValueNoise(noise_seed, Eigen::Vector3d(x / cell, y / cell, 0.0)) - 1.0;
      o[x] = sd + bias + amplitude * n > 0.0 ? 255 : 0;
    }
  }
  return out;
}

cv::Rect MaskBounds(const cv::Mat& mask) { return cv::boundingRect(mask); }

void CarveHoles(cv::Mat* mask, Rng& rng) {
  const cv::Rect box = MaskBounds(*mask);
  if (box.width < 8 || box.height < 8) return;
  const int holes = rng.UniformInt(1, 3);
  for (int h = 0; h < holes; ++h) {
    const cv::Point centre(box.x + static_cast<int>(rng.Uniform(0.25, 0.75) * box.width),
                           box.y + static_cast<int>(rng.Uniform(0.25, 0.75) * box.height));
    const cv::Size axes(std::max(1, static_cast<int>(rng.Uniform(0.05, 0.14) * box.width)),
                        std::max(1, static_cast<int>(rng.Uniform(0.05, 0.14) * box.height)));
    cv::ellipse(*mask, centre, axes, rng.Uniform(0.0, 180.0), 0.0, 360.0, cv::Scalar(0), cv::FILLED);
  }
}

// Removes the pixels beyond a random line so that a fraction in [0.15, 0.35]
// of the mask is lost (a part the segmenter missed).
void CutMissedPart(cv::Mat* mask, Rng& rng) {
  std::vector<cv::Point> pts;
  cv::findNonZero(*mask, pts);
  if (pts.size() < 20) return;
  const double angle = rng.Uniform(0.0, 2.0 * M_PI);
  const double cx = std::cos(angle), cy = std::sin(angle);
  std::vector<double> proj(pts.size());
  for (size_t i = 0; i < pts.size(); ++i) proj[i] = cx * pts[i].x + cy * pts[i].y;
  std::vector<double> sorted = proj;
  const size_t cut = static_cast<size_t>((1.0 - rng.Uniform(0.15, 0.35)) * (sorted.size() - 1));
  std::nth_element(sorted.begin(), sorted.begin() + cut, sorted.end());
  const double threshold = sorted[cut];
  for (size_t i = 0; i < pts.size(); ++i) {
    if (proj[i] > threshold) mask->at<uint8_t>(pts[i]) = 0;
  }
}

// Labels among `labels` with at least `min_pixels` pixels in the view.
std::vector<int> VisibleLabels(const cv::Mat& instance, const std::vector<int>& labels, int min_pixels) {
  std::vector<int> out;
  for (int l : labels) {
    if (cv::countNonZero(LabelMask(instance, l)) >= min_pixels) out.push_back(l);
  }
  return out;
}

cv::Mat NoisyCopy(const cv::Mat& truth, const PseudoMaskOptions& options, Rng& rng) {
  cv::Mat m = RaggedBoundary(truth, options.boundary_noise_px, rng);
  if (rng.Bernoulli(options.hole_probability)) CarveHoles(&m, rng);
  if (rng.Bernoulli(options.missed_part_probability)) CutMissedPart(&m, rng);
  return m;
}

}  // namespace

PseudoMask MakePseudoMask(const cv::Mat& instance, int target_label, const std::vector<int>& distractor_labels,
                          uint64_t key, const PseudoMaskOptions& options) {
  Rng rng(key);
  PseudoMask out;
  const cv::Mat truth = LabelMask(instance, target_label);
  if (cv::countNonZero(truth) < options.min_visible_pixels) return out;  // kNotVisible
  // Draw every decision up front so the stream does not depend on the branch.
  const bool empty = rng.Bernoulli(options.empty_probability);
  const bool distract = rng.Bernoulli(options.distractor_probability);
  const std::vector<int> visible = VisibleLabels(instance, distractor_labels, options.min_visible_pixels);
  const int pick = visible.empty() ? -1 : rng.UniformInt(0, static_cast<int>(visible.size()) - 1);
  if (empty) {
    out.kind = PseudoMaskKind::kEmpty;
    return out;
  }
  cv::Mat source = truth;
  out.kind = PseudoMaskKind::kTarget;
  if (distract && pick >= 0) {
    source = LabelMask(instance, visible[pick]);
    out.kind = PseudoMaskKind::kDistractor;
  }
  out.mask = NoisyCopy(source, options, rng);
  if (cv::countNonZero(out.mask) == 0) {
    out.kind = PseudoMaskKind::kEmpty;
    out.mask.release();
  }
  return out;
}

std::vector<CandidateMask> MakeCandidateMasks(const cv::Mat& instance, int target_label,
                                              const std::vector<int>& distractor_labels, int count,
                                              uint64_t key, const PseudoMaskOptions& options) {
  Rng rng(key);
  std::vector<CandidateMask> out;
  const cv::Mat truth = LabelMask(instance, target_label);
  if (count <= 0 || cv::countNonZero(truth) < options.min_visible_pixels) return out;
  const std::vector<int> visible = VisibleLabels(instance, distractor_labels, options.min_visible_pixels);

  out.push_back({NoisyCopy(truth, options, rng), rng.Uniform(0.7, 0.95), "target"});
  std::vector<CandidateMask> extras;
  if (!visible.empty()) {
    const int l = visible[rng.UniformInt(0, static_cast<int>(visible.size()) - 1)];
    extras.push_back({NoisyCopy(LabelMask(instance, l), options, rng), rng.Uniform(0.3, 0.75), "distractor"});
  }
  {
    // A large region: most of the background (what a segmenter returns for
    // "the table"). Its area exceeds the importer's default 15% cap.
    cv::Mat background;
    cv::compare(instance, cv::Scalar(0), background, cv::CMP_EQ);
    extras.push_back({RaggedBoundary(background, options.boundary_noise_px, rng), rng.Uniform(0.5, 0.9), "background"});
  }
  {
    // The target merged with whatever lies around it (an over-segmentation).
    cv::Mat grown;
    const int r = rng.UniformInt(3, 8);
    cv::dilate(truth, grown, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * r + 1, 2 * r + 1)));
    extras.push_back({RaggedBoundary(grown, options.boundary_noise_px, rng), rng.Uniform(0.35, 0.65), "merged"});
  }
  // At least two versions of the target whenever count >= 2, so the vote
  // has something to agree on; the rest are the wrong candidates above.
  const size_t extra_slots = count >= 3 ? static_cast<size_t>(count - 2) : 0;
  for (size_t e = 0; e < extra_slots && e < extras.size(); ++e) out.push_back(std::move(extras[e]));
  // Fill up with further noisy versions of the target, which agree with the
  // first one and so win the IoU vote.
  while (static_cast<int>(out.size()) < count) {
    out.push_back({NoisyCopy(truth, options, rng), rng.Uniform(0.55, 0.9), "target_variant"});
  }
  // Shuffle so the true mask is not always first.
  std::vector<CandidateMask> shuffled;
  for (int k : rng.Permutation(static_cast<int>(out.size()))) shuffled.push_back(std::move(out[k]));
  return shuffled;
}

}  // namespace carf::synth
