// A trained field ready for inference: the field, its Gaussians and its text
// model, loaded and checked against each other once (carf_query, carf_eval).
// For a text and a set of cameras it gives the per-Gaussian logits under each
// camera (they differ with CAM) and renders them as a logit image.
//
// A field's trained query that the guard gave to the lift (lift_guard.h)
// is answered by the stored lift logits under every camera.
//
// A lift (carf_train --method lift, lift.h) answers the same calls from its
// votes: the same logits (+1 object, -1 not) under every camera.
//
// Unseen text (no trained query's): by default (UnseenText::kClosestObject)
// it is answered as the trained phrasing it means - the closest phrasing of
// the object it refers to, read against the trained phrasings and against
// what each object is, its colour, height, size and place
// (text/grounded_match.h; the objects' traits measured once, on first use,
// from one 3D selection per object: object_traits.h) - and a log line says
// which and why. UnseenText::kClosestWords reads the words alone (the
// object whose phrasings it is closest to: text/phrase_match.h). A field can
// instead answer it through its own text branch (UnseenText::kField); a lift
// has no other way.
#pragma once

#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "carf/core/workspace.h"
#include "carf/masks/mask_image.h"
#include "carf/refer/field_io.h"
#include "carf/refer/lift.h"
#include "carf/refer/objective.h"
#include "carf/splat/gaussians.h"
#include "carf/splat/rasterizer.h"
#include "carf/text/grounded_match.h"
#include "carf/text/text_encoder.h"

namespace carf::refer {

// One rendered logit image: logit[p] is the composited per-Gaussian logit,
// covered[p] whether any Gaussian reached the pixel (alpha > 0); radii[i] > 0
// for the Gaussians the camera sees.
struct LogitImage {
  int width = 0, height = 0;
  std::vector<float> logit, alpha;
  std::vector<int> radii;
  // 255 where logit >= 0 on a covered pixel (the mask at the fixed threshold).
  masks::MaskImage Mask() const;
};

enum class UnseenText { kClosestObject, kClosestWords, kField };
UnseenText ParseUnseenText(const std::string& name);  // "object" | "words" | "field"; InputError otherwise
const char* UnseenTextName(UnseenText rule);

class FieldPredictor {
 public:
  // Reads WS/field and WS/gaussians/point_cloud.ply and loads the text model
  // (empty dir: the default). InputError when the field is missing or was
  // trained on other Gaussians or with another text model (naming both).
  static std::unique_ptr<FieldPredictor> Load(const Workspace& ws, const fs::path& text_model_dir);

  // (For a lift, lift_vote and lift_support are moved into the predictor: empty here.)
  const FieldFiles& field() const { return field_; }
  const splat::GaussianSet& gaussians() const { return gaussians_; }
  const text::TextEncoder& encoder() const { return *encoder_; }
  // The trained query whose text equals `text` (ASCII case-folded): its id, else "".
  std::string TrainedId(const std::string& text) const;
  // Its index in the field's queries.
  std::optional<size_t> TrainedIndex(const std::string& text) const;
  // The index (into the field's queries) of the trained phrasing that answers
  // `text` under the closest-object rule, and its match's score (1 for a
  // trained query's own text; phrase_match.h's F1 otherwise).
  size_t AnsweringQuery(const std::string& text, double* score = nullptr);
  // Readies the answer to unseen text now (the trained phrasings encoded and,
  // for kClosestObject, the objects measured: one batch of 3D selections)
  // rather than on the first unseen text; a server calls it at start.
  void PrepareUnseenText() {
    if (unseen_ != UnseenText::kField) Matcher();
  }
  // How unseen text is answered (default kClosestObject). InputError: kField for a lift.
  void SetUnseenText(UnseenText rule);
  UnseenText unseen_text() const { return unseen_; }

  // Per-Gaussian logits of `text` under each camera (a camera's standardised
  // descriptor comes from the field's training statistics).
  std::vector<std::vector<float>> Logits(const std::string& text, const std::vector<splat::RasterCamera>& cameras);
  // Under the training cameras' mean camera (standardised descriptor 0).
  std::vector<float> MeanCameraLogits(const std::string& text);
  LogitImage Render(const std::vector<float>& logits, const splat::RasterCamera& camera);
  // The query's 3D selection (--export-ply, carf_eval's 3D scores, carf_serve's
  // download; docs/refer.md, "The 3D selection"): the indices, ascending, of
  // the Gaussians that the field's own answers on its training views select.
  // Each training view's mask (logit >= 0 on covered pixels, the logits under
  // that view's camera) is taken back onto the Gaussians as the lift takes the
  // pseudo masks (lift.h): t_i = sum_v sum_p w_i(p) M_v(p) / sum_v sum_p w_i(p),
  // kept where t_i > 0.5; a Gaussian no training view sees is not kept. An
  // answer that does not depend on the camera (a lift's votes, a query the
  // guard gave to the lift) keeps its own label: SelectionOf its logits.
  std::vector<uint32_t> Selection(const std::string& text);
  // Selection of each text; the texts share each view's renders (up to
  // kSelectionChannels at a time), so many cost little more than one. A
  // selection is kept by the trained text that answers it (an unseen text
  // answered as a trained phrasing shares its entry), so that no text's is
  // rendered twice (carf_eval scores every query after the unseen-text rule
  // measured one per object).
  std::vector<std::vector<uint32_t>> Selections(const std::vector<std::string>& texts);
  static constexpr size_t kSelectionChannels = 8;
  // The Gaussians whose logits are >= 0 (a camera-free answer's own label).
  static std::vector<uint32_t> SelectionOf(const std::vector<float>& logits);
  // The cameras of the field's training views at its training resolution (loaded on first use).
  const std::vector<splat::RasterCamera>& TrainingCameras();

  // The rendered mask logit of `camera` taken back onto the Gaussians: for each
  // Gaussian i, weight[i] = sum over pixels of its compositing weight w_i(p),
  // response[i] = sum_p w_i(p) M(p) / weight[i] (0 where weight is 0), with M
  // the rendered logit image. Unlike the raw logits (which under the paper's
  // additive CAM differ across views by one offset only), this is what the
  // view's segmentation says about each Gaussian, occlusion and blending
  // included: the per-Gaussian response of the cross-view analysis.
  struct Responses {
    std::vector<float> response, weight;
  };
  Responses RenderedResponses(const std::vector<float>& logits, const splat::RasterCamera& camera);

 private:
  FieldPredictor() = default;
  std::vector<std::vector<float>> LogitsFor(const std::string& text, const std::vector<RowVec<float>>& cameras);
  // The logits of an answer that does not depend on the camera (a lift's, a
  // guarded query's; unseen text through the query that answers it), else none.
  std::optional<std::vector<float>> CameraFreeLogits(const std::string& text);
  // The lifted rule of Selection for texts' logits under the training cameras
  // (logits[t][v]: N floats), one render and one backward per view.
  std::vector<std::vector<uint32_t>> LiftedSelections(const std::vector<std::vector<std::vector<float>>>& logits);
  // The trained queries as phrases, grouped by object (encoded on first use),
  // with the objects' traits for kClosestObject (measured on first use).
  const text::GroundedMatcher& Matcher();
  // Each object's traits, from the 3D selection of its first trained phrasing.
  std::vector<text::ObjectTraits> MeasureObjects(const std::vector<std::string>& objects,
                                                 const std::vector<std::string>& reference_objects);

  FieldFiles field_;
  fs::path images_dir_, model_dir_;  // the workspace's undistorted views (TrainingCameras)
  std::optional<std::vector<splat::RasterCamera>> training_cameras_;
  std::map<std::string, std::vector<uint32_t>> selections_;  // by the folded trained text that answers
  splat::GaussianSet gaussians_;
  std::unique_ptr<text::TextEncoder> encoder_;
  std::unique_ptr<FieldLayout> layout_;
  std::unique_ptr<FieldObjective<float>> model_;
  Mat<float> positions_;
  std::vector<QueryVotes> lift_;  // a lift's votes, per query of the field
  UnseenText unseen_ = UnseenText::kClosestObject;
  std::optional<text::GroundedMatcher> matcher_;
  UnseenText matcher_rule_ = UnseenText::kClosestObject;  // the rule matcher_ was built for
  std::string last_unseen_text_;  // the last match, so repeated calls log once
  size_t last_unseen_query_ = 0;
  double last_unseen_score_ = 0;
  splat::RasterContext<float> context_;
  splat::RasterOutput<float> output_;
  splat::RasterGradients<float> grads_;
};

}  // namespace carf::refer
