#include "carf/refer/field_predictor.h"

#include <algorithm>

#include "carf/core/error.h"
#include "carf/core/log.h"
#include "carf/core/workspace_layout.h"
#include "carf/masks/queries.h"
#include "carf/refer/training_data.h"
#include "carf/splat/ply_io.h"
#include "carf/text/model_location.h"

namespace carf::refer {

masks::MaskImage LogitImage::Mask() const {
  masks::MaskImage m(width, height);
  for (size_t p = 0; p < m.pixels.size(); ++p) m.pixels[p] = alpha[p] > 0 && logit[p] >= 0 ? 255 : 0;
  return m;
}

std::unique_ptr<FieldPredictor> FieldPredictor::Load(const Workspace& ws, const fs::path& text_model_dir) {
  std::unique_ptr<FieldPredictor> p(new FieldPredictor());
  p->field_ = ReadField(ws.Path(layout::kFieldDir));
  p->encoder_ = text::TextEncoder::Load(text::ResolveTextModelDir(text_model_dir.string()));
  const auto& info = p->field_.info;
  const std::string trained_with = info.value("text_model", nlohmann::json::object()).value("fingerprint", "");
  if (p->encoder_->Fingerprint() != trained_with) {
    ThrowInput("the field was trained with the text model {} ({}) but {} ({}) is loaded; pass --text-model",
               info.value("text_model", nlohmann::json::object()).value("dir", "?"), trained_with,
               p->encoder_->model_dir().string(), p->encoder_->Fingerprint());
  }
  if (!p->field_.lift && p->encoder_->hidden_size() != p->field_.config.text_hidden) {
    ThrowInput("text model width differs from the field's");
  }
  p->gaussians_ = splat::ReadGaussiansPly(ws.Path(layout::kGaussiansPly));
  if (p->gaussians_.size() != p->field_.num_gaussians) {
    ThrowInput("gaussians/point_cloud.ply holds {} Gaussians but the field was trained on {}; run carf_train again",
               p->gaussians_.size(), p->field_.num_gaussians);
  }
  if (p->field_.lift) {
    const size_t n = p->field_.num_gaussians;
    p->lift_.resize(p->field_.lift_vote.size() / std::max<size_t>(n, 1));
    for (size_t q = 0; q < p->lift_.size(); ++q) {
      const auto from = static_cast<std::ptrdiff_t>(q * n), to = static_cast<std::ptrdiff_t>((q + 1) * n);
      p->lift_[q].vote.assign(p->field_.lift_vote.begin() + from, p->field_.lift_vote.begin() + to);
      p->lift_[q].support.assign(p->field_.lift_support.begin() + from, p->field_.lift_support.begin() + to);
      if (!p->field_.lift_logit.empty()) {
        p->lift_[q].logit.assign(p->field_.lift_logit.begin() + from, p->field_.lift_logit.begin() + to);
      }
    }
    // Held once, per query (Q x N floats two or three times: 36 MB on the sample without a fit).
    std::vector<float>().swap(p->field_.lift_vote);
    std::vector<float>().swap(p->field_.lift_support);
    std::vector<float>().swap(p->field_.lift_logit);
    return p;
  }
  p->layout_ = std::make_unique<FieldLayout>(FieldLayout::Build(p->field_.config, p->field_.num_gaussians));
  p->model_ = std::make_unique<FieldObjective<float>>(*p->layout_);
  p->positions_ = NormalisedPositions(p->gaussians_, p->field_.positions);
  return p;
}

std::optional<size_t> FieldPredictor::TrainedIndex(const std::string& text) const {
  const std::string want = masks::FoldQueryText(text);
  const auto& queries = field_.info.value("queries", nlohmann::json::array());
  for (size_t q = 0; q < queries.size(); ++q) {
    if (masks::FoldQueryText(queries[q].value("text", "")) == want) return q;
  }
  return std::nullopt;
}

std::string FieldPredictor::TrainedId(const std::string& text) const {
  const std::optional<size_t> q = TrainedIndex(text);
  return q ? field_.info["queries"][*q].value("id", "") : "";
}

UnseenText ParseUnseenText(const std::string& name) {
  if (name == "object") return UnseenText::kClosestObject;
  if (name == "field") return UnseenText::kField;
  ThrowInput("unseen text is answered by 'object' (the closest trained object's phrasing) or 'field', not '{}'", name);
}

const char* UnseenTextName(UnseenText rule) { return rule == UnseenText::kField ? "field" : "object"; }

void FieldPredictor::SetUnseenText(UnseenText rule) {
  if (rule == UnseenText::kField && field_.lift) {
    ThrowInput("this field is a lift (carf_train --method lift): it has no text branch to answer unseen text with");
  }
  unseen_ = rule;
}

const text::PhraseMatcher& FieldPredictor::Matcher() {
  if (!matcher_) {
    std::vector<text::Phrase> phrases;
    std::vector<std::string> objects;
    for (const auto& q : field_.info.value("queries", nlohmann::json::array())) {
      phrases.push_back(text::PhraseOf(encoder_->Encode(q.value("text", ""))));
      // A query without an object is its own (as in training).
      objects.push_back(q.contains("object") && q["object"].is_string() ? q["object"].get<std::string>()
                                                                         : "query:" + q.value("id", ""));
    }
    CARF_ASSERT(!phrases.empty());
    matcher_.emplace(std::move(phrases), std::move(objects));
  }
  return *matcher_;
}

size_t FieldPredictor::AnsweringQuery(const std::string& text, double* score) {
  if (const std::optional<size_t> q = TrainedIndex(text)) {
    if (score) *score = 1.0;
    return *q;
  }
  const std::string want = masks::FoldQueryText(text);
  if (last_unseen_text_.empty() || want != last_unseen_text_) {
    const text::TextEmbedding e = encoder_->Encode(text);
    if (e.num_tokens() <= 2) ThrowInput("query '{}' has no word the text model knows", text);
    const text::PhraseMatcher::Match m = Matcher().Closest(text::PhraseOf(e));
    const auto& queries = field_.info["queries"];
    log::Info("\"{}\" is not a trained query; answering as the closest phrasing of the closest object: {} (\"{}\", "
              "object {}, score {:.3f})",
              text, queries[m.reference].value("id", ""), queries[m.reference].value("text", ""), m.group, m.score);
    last_unseen_text_ = want;  // one log line per text, however many calls ask
    last_unseen_query_ = m.reference;
    last_unseen_score_ = m.score;
  }
  if (score) *score = last_unseen_score_;
  return last_unseen_query_;
}

std::vector<std::vector<float>> FieldPredictor::LogitsFor(const std::string& text,
                                                          const std::vector<RowVec<float>>& cameras) {
  if (field_.lift) {
    const std::vector<float> logits = LiftLogits(lift_[AnsweringQuery(text)]);
    return std::vector<std::vector<float>>(std::max<size_t>(cameras.size(), 1), logits);
  }
  if (!field_.guarded.empty()) {
    // A trained query of an object the guard gave to the lift (lift_guard.h).
    if (const std::optional<size_t> q = TrainedIndex(text)) {
      const auto it = std::find(field_.guarded.begin(), field_.guarded.end(), *q);
      if (it != field_.guarded.end()) {
        const float* row = field_.guard_logit.data() + static_cast<size_t>(it - field_.guarded.begin()) * field_.num_gaussians;
        return std::vector<std::vector<float>>(std::max<size_t>(cameras.size(), 1),
                                               std::vector<float>(row, row + field_.num_gaussians));
      }
    }
  }
  if (unseen_ == UnseenText::kClosestObject && !TrainedIndex(text)) {
    const std::string answer = field_.info["queries"][AnsweringQuery(text)].value("text", "");
    return LogitsFor(answer, cameras);  // a trained text: the guard applies to it as to any
  }
  Mat<float> words = WordStates(*encoder_, {}, text);
  StandardiseWords(field_.text_stats, &words);
  return model_->Logits(field_.params.data(), positions_, words, cameras);
}

std::vector<std::vector<float>> FieldPredictor::Logits(const std::string& text,
                                                       const std::vector<splat::RasterCamera>& cameras) {
  std::vector<RowVec<float>> descriptors;
  for (const splat::RasterCamera& c : cameras) descriptors.push_back(StandardisedCamera(field_.camera_stats, c));
  return LogitsFor(text, descriptors);
}

std::vector<std::vector<float>> FieldPredictor::LogitsAndMeanCamera(const std::string& text,
                                                                   const std::vector<splat::RasterCamera>& cameras) {
  std::vector<RowVec<float>> descriptors;
  for (const splat::RasterCamera& c : cameras) descriptors.push_back(StandardisedCamera(field_.camera_stats, c));
  descriptors.push_back(RowVec<float>::Zero(kCameraDescriptorSize));
  return LogitsFor(text, descriptors);
}

std::vector<float> FieldPredictor::MeanCameraLogits(const std::string& text) {
  return LogitsFor(text, {RowVec<float>::Zero(kCameraDescriptorSize)}).front();
}

std::vector<uint32_t> FieldPredictor::Selection(const std::string& text) { return SelectionOf(MeanCameraLogits(text)); }

std::vector<uint32_t> FieldPredictor::SelectionOf(const std::vector<float>& logits) {
  std::vector<uint32_t> keep;
  for (size_t i = 0; i < logits.size(); ++i) {
    if (logits[i] >= 0) keep.push_back(static_cast<uint32_t>(i));
  }
  return keep;
}

LogitImage FieldPredictor::Render(const std::vector<float>& logits, const splat::RasterCamera& camera) {
  splat::RasterOptions raster;
  raster.render_depth = false;
  splat::RasterizeForward(splat::FeatureInputs(gaussians_, logits.data(), 1), camera, raster, &context_, &output_);
  LogitImage out;
  out.width = output_.width;
  out.height = output_.height;
  out.logit = output_.image;
  out.alpha = output_.alpha;
  out.radii = output_.radii;
  return out;
}

FieldPredictor::Responses FieldPredictor::RenderedResponses(const std::vector<float>& logits,
                                                             const splat::RasterCamera& camera) {
  // Two channels (the logit and a constant 1): the backward of sum_p [M(p), 1] . image(p)
  // with respect to the channel values is exactly [sum_p w_i M(p), sum_p w_i].
  const size_t n = gaussians_.size();
  std::vector<float> channels(2 * n);
  for (size_t i = 0; i < n; ++i) {
    channels[2 * i] = logits[i];
    channels[2 * i + 1] = 1.0f;
  }
  splat::RasterOptions raster;
  raster.render_depth = false;
  raster.channel_grads_only = true;
  const splat::RasterInputs<float> inputs = splat::FeatureInputs(gaussians_, channels.data(), 2);
  splat::RasterizeForward(inputs, camera, raster, &context_, &output_);
  const size_t plane = static_cast<size_t>(output_.width) * static_cast<size_t>(output_.height);
  std::vector<float> image_grad(2 * plane, 1.0f);
  std::copy_n(output_.image.begin(), plane, image_grad.begin());  // channel 0: M(p)
  splat::RasterOutputGrads<float> og;
  og.image = image_grad.data();
  splat::RasterizeBackward(inputs, camera, raster, og, &context_, &grads_);
  Responses r;
  r.response.assign(n, 0.0f);
  r.weight.assign(n, 0.0f);
  for (size_t i = 0; i < n; ++i) {
    r.weight[i] = grads_.features[2 * i + 1];
    if (r.weight[i] > 0) r.response[i] = grads_.features[2 * i] / r.weight[i];
  }
  return r;
}

}  // namespace carf::refer
