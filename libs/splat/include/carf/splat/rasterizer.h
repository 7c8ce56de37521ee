// Differentiable tile-based Gaussian rasterizer (design §5, docs/rasterizer.md).
//
// Conventions are the Inria reference's (diff-gaussian-rasterization):
// pixel (i, j) is sampled at (i, j) after mean2d = f t/z + c - 0.5 (i.e. at the
// COLMAP pixel centre i + 0.5), 0.3 px dilation, cull at z <= 0.2, radius =
// ceil(3 sqrt(lambda_max)), 16x16 tiles, per-tile depth order (ties by index),
// alpha = min(0.99, opacity exp(power)), skip alpha < 1/255, stop a pixel
// before the Gaussian that would take T below 1e-4, SH + 0.5 clamped at 0.
//
// Shapes (N Gaussians, C channels, H x W image):
//   inputs   means N x 3, log_scales N x 3, rotations N x 4 (w, x, y, z; any
//            norm), logit_opacities N; channels from SH (N x K x 3, C = 3) or
//            given per-Gaussian values (N x C, 1 <= C <= 32), composited as is
//   outputs  image C x H x W (planar), depth H x W = sum_i alpha_i T_i z_i
//            (not normalised; divide by alpha for the mean depth), alpha H x W
//            = 1 - T_final, radii N (0 = culled: behind the near plane,
//            degenerate, or off-screen)
//   grads    same shapes as the inputs, plus means2d N x 2 in pixels
//            (dL/dmean2d; the Inria reference reports it in NDC units, i.e.
//            multiplied by (W/2, H/2), which is what its densification
//            threshold 0.0002 applies to). Culled Gaussians get zero gradients.
//
// The background is added as T_final * background[c]; leave it empty (zero)
// for feature channels and referring logits. Everything is templated on the
// scalar type; float is the production path, double exists for the
// finite-difference tests.
//
// Threading: preprocessing runs over Gaussians, compositing over 16x16 tiles
// on the global thread pool; the backward accumulates per-Gaussian gradients
// in one buffer per pool slot and reduces them, so results do not depend on
// scheduling. Buffers live in RasterContext and are reused across calls.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "carf/splat/gaussians.h"
#include "carf/splat/math/projection.h"
#include "carf/splat/raster_camera.h"

namespace carf::splat {

inline constexpr int kMaxChannels = 32;

enum class RasterDevice { kCpu, kCuda };

template <typename T>
struct RasterInputs {
  size_t num_gaussians = 0;
  const T* means = nullptr;
  const T* log_scales = nullptr;
  const T* rotations = nullptr;
  const T* logit_opacities = nullptr;
  // Exactly one channel source: SH (RGB) ...
  const T* sh = nullptr;
  int sh_degree = 0;
  // ... or given per-Gaussian channel values.
  const T* features = nullptr;
  int num_features = 0;

  int channels() const { return sh ? 3 : num_features; }
  // Throws InputError for null arrays, both or neither channel source, bad C or degree.
  void Check() const;
};

// Views of a GaussianSet (pointers into it; it must outlive the views).
RasterInputs<float> ShInputs(const GaussianSet& gaussians);
RasterInputs<float> FeatureInputs(const GaussianSet& gaussians, const float* features, int num_channels);
RasterInputs<float> ExtraInputs(const GaussianSet& gaussians);  // gaussians.extra as the channels

struct RasterOptions {
  std::vector<double> background;  // empty: zero; else one value per channel
  // kCuda: the CUDA backend (float only; an InputError without the backend or
  // a device). Same outputs to float rounding; inputs and outputs are copied
  // per call (device_raster.h takes them on the GPU).
  RasterDevice device = RasterDevice::kCpu;
  // Backward: gradients of the channel values only (SH or features), for
  // frozen geometry (the referring stage). The geometry vectors of
  // RasterGradients come back empty; depth and alpha gradients are ignored
  // (they reach only the geometry). The forward is unchanged. With geometry
  // frozen for many steps, CompositingWeights (weight_cache.h) is cheaper.
  bool channel_grads_only = false;
  // Forward: whether to render the depth output. Off, RasterOutput::depth is
  // left empty and the compositing loop does a little less work (training
  // from colour alone); the backward still takes a depth gradient.
  bool render_depth = true;
};

template <typename T>
struct RasterOutput {
  int width = 0, height = 0, channels = 0;
  std::vector<T> image;  // C x H x W
  std::vector<T> depth;  // H x W (empty unless RasterOptions::render_depth)
  std::vector<T> alpha;  // H x W
  std::vector<int> radii;  // N
};

// Gradients of the loss with respect to the outputs. depth and alpha may be
// empty (no loss on them).
template <typename T>
struct RasterOutputGrads {
  const T* image = nullptr;  // C x H x W
  const T* depth = nullptr;  // H x W or null
  const T* alpha = nullptr;  // H x W or null
};

template <typename T>
struct RasterGradients {
  std::vector<T> means;            // N x 3
  std::vector<T> means2d;          // N x 2, pixels
  std::vector<T> log_scales;       // N x 3
  std::vector<T> rotations;        // N x 4 (w.r.t. the raw, unnormalised values)
  std::vector<T> logit_opacities;  // N
  std::vector<T> sh;               // N x K x 3 (SH inputs) or empty
  std::vector<T> features;         // N x C (feature inputs) or empty
};

namespace cuda {
struct RasterState;  // the CUDA backend's state of a pass (src/cuda/raster_state.h)
}  // namespace cuda

// State of one forward pass that its backward needs, plus scratch reused
// across calls. Fields are the backend's; callers only keep the object alive
// between RasterizeForward and RasterizeBackward (same inputs and camera).
template <typename T>
struct RasterContext {
  int width = 0, height = 0, tiles_x = 0, tiles_y = 0, channels = 0;
  size_t num_gaussians = 0;
  PinholeView<T> view{};
  std::vector<T> mean2d;           // N x 2
  std::vector<T> conic_opacity;    // N x 4: conic A, B, C, opacity
  std::vector<T> depths;           // N: camera z
  std::vector<T> colors;           // N x 3 (SH inputs only)
  std::vector<uint8_t> rgb_clamped;  // N x 3 (SH inputs only)
  std::vector<int> radii;          // N
  std::vector<int> rects;          // N x 4: tile x0, y0, x1, y1 ([min, max)), the reference's rectangle
  // N x 4: pixel box x0, y0, x1, y1 ([min, max), clipped to the image) outside
  // which alpha < 1/255 for certain (the ellipse d^T conic d <= 2 ln(255 opacity)
  // plus a 1 px margin); empty when the opacity is below 1/255. The backend
  // bins a Gaussian only into tiles of rects that meet this box and walks only
  // its pixels: an exact shortcut, since every pixel outside is skipped anyway.
  std::vector<int> footprints;
  std::vector<int> bin_rects;      // N x 4: tiles a Gaussian is listed in (empty when not binned)
  std::vector<int> rank_rects;     // ranks x 4: bin_rects in depth-rank order
  std::vector<uint32_t> sort_keys, sort_tmp_keys, sort_tmp_ids;  // scratch of the depth sort
  std::vector<uint32_t> sorted_ids;    // binned Gaussians in depth order (rank -> index)
  std::vector<uint32_t> rank_of;       // N: index -> rank, or UINT32_MAX when not binned
  std::vector<uint32_t> tile_ranges;   // tiles + 1 offsets into tile_lists
  std::vector<uint32_t> tile_lists;    // depth ranks, increasing per tile
  std::vector<uint32_t> tile_masks;    // per tile_lists entry: pixel segments the forward composited (backend-defined)
  uint32_t kernel_flags = 0;           // backend-defined: how the forward evaluated alpha (its backward follows)
  bool render_depth = true;            // the forward's RasterOptions::render_depth
  std::vector<T> packed;               // ranks x backend-defined record (compositing inputs)
  std::vector<T> packed_colors;        // ranks x C channel values
  std::vector<uint32_t> tile_cursor;   // scratch
  std::vector<T> final_transmittance;  // H x W
  std::vector<uint32_t> num_contrib;   // H x W: Gaussians of the tile list walked up to the last contributor
  std::vector<T> slot_grads;           // backward: slots x ranks x (7 + C)
  // The device the forward ran on (its backward must run there too) and the
  // CUDA backend's device buffers (opaque here: src/cuda/raster_state.h),
  // created on its first use.
  RasterDevice forward_device = RasterDevice::kCpu;
  std::shared_ptr<cuda::RasterState> device_state;
};

// Renders. `context` receives what the backward needs; `output` is resized.
template <typename T>
void RasterizeForward(const RasterInputs<T>& inputs, const RasterCamera& camera, const RasterOptions& options,
                      RasterContext<T>* context, RasterOutput<T>* output);

// Gradients for the forward call that filled `context` (same inputs, camera
// and options). `grads` is resized; its vectors are reused.
template <typename T>
void RasterizeBackward(const RasterInputs<T>& inputs, const RasterCamera& camera, const RasterOptions& options,
                       const RasterOutputGrads<T>& output_grads, RasterContext<T>* context,
                       RasterGradients<T>* grads);

}  // namespace carf::splat
