// Pseudo masks that behave like a 2D segmenter's output rather than ground
// truth: ragged boundaries, holes, missed parts, masks that land on a
// similar distractor object, and views with no mask at all. Optionally K
// candidate masks with confidences per (query, view), the input of the
// importer's confidence-weighted IoU voting.
//
// Every mask is a pure function of (instance map, labels, key): the caller
// derives the key from (seed, query, view), so masks do not depend on the
// order in which they are made.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace carf::synth {

struct PseudoMaskOptions {
  double empty_probability = 0.06;       // the segmenter returns nothing
  double distractor_probability = 0.08;  // the mask lands on a similar object (when one is visible)
  double hole_probability = 0.25;        // 1-3 elliptic holes inside the mask
  double missed_part_probability = 0.2;  // a slice of 15-35% of the object is cut away
  double boundary_noise_px = 1.5;        // amplitude of the ragged boundary (pixels)
  int min_visible_pixels = 25;           // fewer target pixels: treated as not visible, no mask

  void Check() const;  // throws InputError
};

enum class PseudoMaskKind { kNotVisible, kEmpty, kTarget, kDistractor };
const char* PseudoMaskKindName(PseudoMaskKind k);  // "not_visible", "empty", "target", "distractor"

struct PseudoMask {
  PseudoMaskKind kind = PseudoMaskKind::kNotVisible;
  cv::Mat mask;  // CV_8UC1 0/255; empty unless kind is kTarget or kDistractor
  bool HasMask() const { return !mask.empty(); }
};

// instance: CV_8UC1 label map (0 background, k + 1 object k). distractors:
// labels of objects similar to the target (same shape or colour).
PseudoMask MakePseudoMask(const cv::Mat& instance, int target_label, const std::vector<int>& distractor_labels,
                          uint64_t key, const PseudoMaskOptions& options);

struct CandidateMask {
  cv::Mat mask;        // CV_8UC1 0/255
  double confidence;   // in (0, 1)
  std::string origin;  // "target", "target_variant", "distractor", "merged", "background"
};

// `count` candidates for a view in which the target is visible: two or more
// noisy versions of the target, plus (when available) a distractor's mask,
// the target merged with a neighbour, and a large background region (which
// the importer's maximum-area rule should drop). Order is shuffled.
std::vector<CandidateMask> MakeCandidateMasks(const cv::Mat& instance, int target_label,
                                              const std::vector<int>& distractor_labels, int count,
                                              uint64_t key, const PseudoMaskOptions& options);

// The binary mask of one label (0/255).
cv::Mat LabelMask(const cv::Mat& instance, int label);

}  // namespace carf::synth
