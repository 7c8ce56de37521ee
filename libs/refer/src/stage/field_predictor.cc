#include "carf/refer/field_predictor.h"

#include <algorithm>
#include <chrono>

#include "carf/core/error.h"
#include "carf/core/log.h"
#include "carf/core/workspace_layout.h"
#include "carf/fitting/training_views.h"
#include "carf/masks/queries.h"
#include "carf/refer/object_traits.h"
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
  p->images_dir_ = ws.Path(layout::kUndistortedImages);
  p->model_dir_ = ws.Path(layout::kUndistortedModel);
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
  if (name == "words") return UnseenText::kClosestWords;
  if (name == "field") return UnseenText::kField;
  ThrowInput("unseen text is answered by 'object' (the trained object it refers to), 'words' (the object whose "
             "phrasings it is closest to) or 'field', not '{}'", name);
}

const char* UnseenTextName(UnseenText rule) {
  return rule == UnseenText::kField ? "field" : rule == UnseenText::kClosestWords ? "words" : "object";
}

void FieldPredictor::SetUnseenText(UnseenText rule) {
  if (rule == UnseenText::kField && field_.lift) {
    ThrowInput("this field is a lift (carf_train --method lift): it has no text branch to answer unseen text with");
  }
  if (rule != unseen_) last_unseen_text_.clear();  // the answer may change with the rule
  unseen_ = rule;
}

const text::GroundedMatcher& FieldPredictor::Matcher() {
  if (!matcher_ || matcher_rule_ != unseen_) {
    std::vector<text::Phrase> phrases;
    std::vector<std::string> references_objects, objects;
    for (const auto& q : field_.info.value("queries", nlohmann::json::array())) {
      phrases.push_back(text::PhraseOf(encoder_->Encode(q.value("text", ""))));
      // A query without an object is its own (as in training).
      references_objects.push_back(q.contains("object") && q["object"].is_string() ? q["object"].get<std::string>()
                                                                                   : "query:" + q.value("id", ""));
      if (std::find(objects.begin(), objects.end(), references_objects.back()) == objects.end()) {
        objects.push_back(references_objects.back());
      }
    }
    CARF_ASSERT(!phrases.empty());
    std::vector<text::ObjectTraits> traits;
    if (unseen_ == UnseenText::kClosestObject) traits = MeasureObjects(objects, references_objects);
    matcher_.emplace(std::move(phrases), std::move(references_objects), std::move(objects), std::move(traits));
    matcher_rule_ = unseen_;
  }
  return *matcher_;
}

std::vector<text::ObjectTraits> FieldPredictor::MeasureObjects(const std::vector<std::string>& objects,
                                                               const std::vector<std::string>& reference_objects) {
  const auto& queries = field_.info["queries"];
  std::vector<std::string> texts;
  for (const std::string& o : objects) {
    const size_t q = static_cast<size_t>(std::find(reference_objects.begin(), reference_objects.end(), o) -
                                         reference_objects.begin());
    texts.push_back(queries[q].value("text", ""));
  }
  const auto start = std::chrono::steady_clock::now();
  const std::vector<std::vector<uint32_t>> selections = Selections(texts);
  const SceneFrame frame = SceneFrameOf(TrainingCameras());
  std::vector<text::ObjectTraits> traits;
  for (size_t k = 0; k < objects.size(); ++k) {
    traits.push_back(ObjectTraitsOf(gaussians_, selections[k], frame));
    const text::ObjectTraits& t = traits.back();
    log::Debug("object {}: {} Gaussians, height {:.3g}, volume {:.3g}, colour {} ({:.2f})", objects[k],
               selections[k].size(), t.height, t.volume, t.colours.empty() ? "?" : t.colours.front().first,
               t.colours.empty() ? 0.0 : t.colours.front().second);
  }
  log::Info("measured {} objects for unseen text in {:.1f} s", objects.size(),
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  return traits;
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
    const text::Phrase phrase = text::PhraseOf(e);
    const text::GroundedMatcher::Match m = Matcher().Closest(phrase);
    const auto& queries = field_.info["queries"];
    log::Info("\"{}\" is not a trained query; answering as the closest phrasing of object {} ({}): {} (\"{}\", "
              "score {:.3f})",
              text, m.group, m.reason, queries[m.reference].value("id", ""), queries[m.reference].value("text", ""),
              m.score);
    last_unseen_text_ = want;  // one log line per text, however many calls ask
    last_unseen_query_ = m.reference;
    last_unseen_score_ = m.score;
  }
  if (score) *score = last_unseen_score_;
  return last_unseen_query_;
}

std::optional<std::vector<float>> FieldPredictor::CameraFreeLogits(const std::string& text) {
  if (field_.lift) return LiftLogits(lift_[AnsweringQuery(text)]);
  if (field_.guarded.empty()) return std::nullopt;
  std::optional<size_t> q = TrainedIndex(text);
  if (!q && unseen_ != UnseenText::kField) q = AnsweringQuery(text);  // the guard applies to its answer
  if (!q) return std::nullopt;
  // A trained query of an object the guard gave to the lift (lift_guard.h).
  const auto it = std::find(field_.guarded.begin(), field_.guarded.end(), *q);
  if (it == field_.guarded.end()) return std::nullopt;
  const float* row = field_.guard_logit.data() + static_cast<size_t>(it - field_.guarded.begin()) * field_.num_gaussians;
  return std::vector<float>(row, row + field_.num_gaussians);
}

std::vector<std::vector<float>> FieldPredictor::LogitsFor(const std::string& text,
                                                          const std::vector<RowVec<float>>& cameras) {
  if (std::optional<std::vector<float>> fixed = CameraFreeLogits(text)) {
    return std::vector<std::vector<float>>(std::max<size_t>(cameras.size(), 1), *fixed);
  }
  if (unseen_ != UnseenText::kField && !TrainedIndex(text)) {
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

std::vector<float> FieldPredictor::MeanCameraLogits(const std::string& text) {
  return LogitsFor(text, {RowVec<float>::Zero(kCameraDescriptorSize)}).front();
}

std::vector<uint32_t> FieldPredictor::Selection(const std::string& text) { return Selections({text}).front(); }

std::vector<std::vector<uint32_t>> FieldPredictor::Selections(const std::vector<std::string>& texts) {
  std::vector<std::vector<uint32_t>> out(texts.size());
  std::vector<std::string> keys(texts.size());  // the folded trained text that answers ("" for the field's own branch)
  std::vector<size_t> lifted;                   // one text per key still to compute
  for (size_t t = 0; t < texts.size(); ++t) {
    if (std::optional<std::vector<float>> fixed = CameraFreeLogits(texts[t])) {
      out[t] = SelectionOf(*fixed);
      continue;
    }
    std::optional<size_t> q = TrainedIndex(texts[t]);
    if (!q && unseen_ != UnseenText::kField) q = AnsweringQuery(texts[t]);
    if (q) keys[t] = masks::FoldQueryText(field_.info["queries"][*q].value("text", ""));
    const bool queued = !keys[t].empty() && std::any_of(lifted.begin(), lifted.end(), [&](size_t k) { return keys[k] == keys[t]; });
    if (!queued && (keys[t].empty() || !selections_.count(keys[t]))) lifted.push_back(t);
  }
  for (size_t begin = 0; begin < lifted.size(); begin += kSelectionChannels) {
    const size_t end = std::min(lifted.size(), begin + kSelectionChannels);
    std::vector<std::vector<std::vector<float>>> logits;  // [text][view]: N
    for (size_t k = begin; k < end; ++k) logits.push_back(Logits(texts[lifted[k]], TrainingCameras()));
    std::vector<std::vector<uint32_t>> chunk = LiftedSelections(logits);
    for (size_t k = begin; k < end; ++k) {
      const size_t t = lifted[k];
      if (keys[t].empty()) {
        out[t] = std::move(chunk[k - begin]);
      } else {
        selections_[keys[t]] = std::move(chunk[k - begin]);
      }
    }
  }
  for (size_t t = 0; t < texts.size(); ++t) {
    if (!keys[t].empty()) out[t] = selections_.at(keys[t]);
  }
  return out;
}

const std::vector<splat::RasterCamera>& FieldPredictor::TrainingCameras() {
  if (training_cameras_) return *training_cameras_;
  // The field's split and resolution (config.json), so that the selection
  // weighs the views as training saw them.
  fitting::ViewLoadOptions vo;
  vo.use_test_views = true;
  for (const auto& v : field_.info.value("split", nlohmann::json::object()).value("test_views", nlohmann::json::array())) {
    vo.test_views.push_back(v.get<std::string>());
  }
  vo.max_side = field_.info.value("training", nlohmann::json::object()).value("max_side", 0);
  const fitting::ViewSet set = fitting::ViewSet::Load(images_dir_, model_dir_, vo);
  std::vector<splat::RasterCamera> cameras;
  for (size_t i : set.TrainIndices()) cameras.push_back(set.views()[i].camera);
  if (cameras.empty()) ThrowInput("the workspace has none of the field's training views left");
  training_cameras_ = std::move(cameras);
  return *training_cameras_;
}

std::vector<std::vector<uint32_t>> FieldPredictor::LiftedSelections(
    const std::vector<std::vector<std::vector<float>>>& logits) {
  const std::vector<splat::RasterCamera>& cameras = TrainingCameras();
  const size_t n = gaussians_.size(), texts = logits.size(), c = texts + 1;
  CARF_ASSERT(c <= static_cast<size_t>(splat::kMaxChannels));
  // Channels: each text's logit, then a constant 1. The forward gives each
  // text's mask M_t (logit >= 0; an uncovered pixel has no weight, so its
  // value does not matter); the backward of sum_p [M_1(p) .. M_T(p), 1] .
  // image(p) gives sum_p w_i(p) M_t(p) and sum_p w_i(p) per Gaussian.
  std::vector<float> channels(c * n, 1.0f), image_grad;
  std::vector<double> inside(texts * n, 0.0), weight(n, 0.0);
  splat::RasterOptions raster;
  raster.render_depth = false;
  raster.channel_grads_only = true;
  for (size_t v = 0; v < cameras.size(); ++v) {
    for (size_t t = 0; t < texts; ++t) {
      const float* l = logits[t][v].data();
      for (size_t i = 0; i < n; ++i) channels[i * c + t] = l[i];
    }
    const splat::RasterInputs<float> inputs = splat::FeatureInputs(gaussians_, channels.data(), static_cast<int>(c));
    splat::RasterizeForward(inputs, cameras[v], raster, &context_, &output_);
    const size_t plane = static_cast<size_t>(output_.width) * static_cast<size_t>(output_.height);
    image_grad.assign(c * plane, 1.0f);
    for (size_t p = 0; p < texts * plane; ++p) image_grad[p] = output_.image[p] >= 0 ? 1.0f : 0.0f;
    splat::RasterOutputGrads<float> og;
    og.image = image_grad.data();
    splat::RasterizeBackward(inputs, cameras[v], raster, og, &context_, &grads_);
    for (size_t i = 0; i < n; ++i) {
      for (size_t t = 0; t < texts; ++t) inside[t * n + i] += grads_.features[i * c + t];
      weight[i] += grads_.features[i * c + texts];
    }
  }
  std::vector<std::vector<uint32_t>> keep(texts);
  for (size_t t = 0; t < texts; ++t) {
    for (size_t i = 0; i < n; ++i) {
      if (weight[i] > 0 && inside[t * n + i] > kLiftThreshold * weight[i]) keep[t].push_back(static_cast<uint32_t>(i));
    }
  }
  return keep;
}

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
