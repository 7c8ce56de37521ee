#include "carf/refer/field_params.h"

#include <cmath>
#include <string>

#include "carf/fitting/random.h"

namespace carf::refer {

namespace {

LinearSlot AddLinear(ParamLayout* layout, const std::string& name, int in, int out, LrGroup group,
                     bool bias = true) {
  LinearSlot s;
  s.in = in;
  s.out = out;
  s.has_bias = bias;
  s.w = layout->Add(name + ".weight", {in, out}, group);
  if (bias) s.b = layout->Add(name + ".bias", {out}, group);
  return s;
}

MlpSlots AddMlp(ParamLayout* layout, const std::string& name, int in, const std::vector<int>& hidden, int out,
                LrGroup group) {
  MlpSlots mlp;
  int prev = in;
  for (size_t k = 0; k <= hidden.size(); ++k) {
    const int next = k < hidden.size() ? hidden[k] : out;
    mlp.push_back(AddLinear(layout, name + "." + std::to_string(k), prev, next, group));
    prev = next;
  }
  return mlp;
}

}  // namespace

FieldLayout FieldLayout::Build(const FieldConfig& config, size_t num_gaussians) {
  config.Check();
  FieldLayout l;
  l.config = config;
  l.num_gaussians = num_gaussians;
  const int d = config.dim;
  ParamLayout& p = l.params;
  l.features = p.Add("features", {static_cast<int64_t>(num_gaussians), config.feature_dim}, LrGroup::kFeatures);
  l.feature_mlp = AddMlp(&p, "feature_mlp", config.feature_dim, config.feature_mlp, d, LrGroup::kField);
  l.position_mlp = AddMlp(&p, "position_mlp", 3, config.position_mlp, d, LrGroup::kField);
  l.q = AddLinear(&p, "attn.q", d, d, LrGroup::kField);
  l.qp = AddLinear(&p, "attn.qp", d, d, LrGroup::kField, /*bias=*/false);
  l.k = AddLinear(&p, "attn.k", d, d, LrGroup::kField);
  l.kp = AddLinear(&p, "attn.kp", d, d, LrGroup::kField);
  l.v = AddLinear(&p, "attn.v", d, d, LrGroup::kField);
  l.ln_gamma = p.Add("attn.ln.gamma", {d}, LrGroup::kField);
  l.ln_beta = p.Add("attn.ln.beta", {d}, LrGroup::kField);
  if (config.logit_scale) l.logit_scale = p.Add("logit_scale", {1}, LrGroup::kField);
  l.text_mlp = AddMlp(&p, "text_mlp", config.text_hidden, config.text_mlp, d, LrGroup::kText);
  if (config.uses_camera()) {
    l.camera_mlp = AddMlp(&p, "camera_mlp", kCameraDescriptorSize, config.camera_mlp, d, LrGroup::kCamera);
    if (config.cam_fusion == CamFusion::kPost) l.post = AddLinear(&p, "camera_post", d, 1, LrGroup::kCamera);
  }
  return l;
}

template <typename T>
void InitialiseParams(const FieldLayout& layout, uint64_t seed, AlignedVector<T>* params) {
  params->assign(layout.params.total(), T(0));
  fitting::Rng rng(seed ^ 0x5eedf1e1dULL);
  // Slots in layout order: each linear layer's weight then bias uses bound 1/sqrt(in).
  for (const TensorSlot& s : layout.params.slots()) {
    const bool weight = s.name.size() > 7 && s.name.compare(s.name.size() - 7, 7, ".weight") == 0;
    const bool bias = s.name.size() > 5 && s.name.compare(s.name.size() - 5, 5, ".bias") == 0 &&
                      s.name.rfind("attn.ln.", 0) != 0;
    T* out = params->data() + s.offset;
    if (s.name == "attn.ln.gamma") {
      for (size_t i = 0; i < s.size; ++i) out[i] = T(1);
    } else if (weight || bias) {
      // The fan-in is the weight's first axis; a bias follows its weight.
      const TensorSlot* w = weight ? &s : layout.params.Find(s.name.substr(0, s.name.size() - 5) + ".weight");
      const double bound = 1.0 / std::sqrt(static_cast<double>(w->shape[0]));
      for (size_t i = 0; i < s.size; ++i) out[i] = static_cast<T>((2.0 * fitting::Uniform01(rng) - 1.0) * bound);
    }
  }
}

template void InitialiseParams<float>(const FieldLayout&, uint64_t, AlignedVector<float>*);
template void InitialiseParams<double>(const FieldLayout&, uint64_t, AlignedVector<double>*);

}  // namespace carf::refer
