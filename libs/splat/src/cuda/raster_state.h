// Device state of one RasterContext (internal; nvcc only): the uploaded
// inputs, the per-Gaussian projection, the (tile, depth) lists, the per-pixel
// state the backward needs, and the gradient records. Buffers grow and are
// reused across calls (DeviceBuffer::Reserve).
#pragma once

#include <cstdint>

#include "carf/splat/math/projection.h"
#include "carf/core/cuda_memory.h"
#include "carf/splat/math/grad_record.h"

namespace carf::splat::cuda {

using carf::cuda::BlocksFor;
using carf::cuda::DeviceBuffer;

// The compositing stage's gradient records: math/grad_record.h, N x (kGColor + C) by Gaussian index.

struct RasterState {
  // Shapes of the last forward.
  int width = 0, height = 0, tiles_x = 0, tiles_y = 0, channels = 0, sh_degree = 0;
  size_t n = 0;
  bool sh_mode = false, render_depth = true;
  PinholeView<float> view{};

  // This call's inputs on the device: the upload buffers below, or the
  // caller's own device arrays (device_raster.h).
  struct Inputs {
    const float* means = nullptr;
    const float* log_scales = nullptr;
    const float* rotations = nullptr;
    const float* logit_opacities = nullptr;
    const float* channel_values = nullptr;  // SH (N x K x 3) or features (N x C)
  } in;
  DeviceBuffer<float> up_means, up_log_scales, up_rotations, up_logit_opacities, up_channel_values;
  DeviceBuffer<float> background;  // C

  // Preprocessing (preprocess.cu).
  DeviceBuffer<float> mean2d;         // N x 2
  DeviceBuffer<float> conic_opacity;  // N x 4
  DeviceBuffer<float> depths;         // N
  DeviceBuffer<float> colors;         // N x 3 (SH inputs; features are read in place)
  DeviceBuffer<uint8_t> rgb_clamped;  // N x 3
  DeviceBuffer<int> radii;            // N
  DeviceBuffer<int> bins;             // N x 4: tiles listed in
  DeviceBuffer<uint32_t> touched;     // N: tiles listed in (0: not binned)

  // Binning (binning.cu).
  DeviceBuffer<uint32_t> offsets;  // N: inclusive sum of touched
  DeviceBuffer<uint64_t> keys, keys_sorted;
  DeviceBuffer<uint32_t> ids, ids_sorted;
  DeviceBuffer<uint8_t> cub_scratch;
  DeviceBuffer<uint32_t> tile_ranges;  // tiles x 2: [begin, end) into ids_sorted
  size_t num_entries = 0;

  // Forward outputs and per-pixel state (forward.cu).
  DeviceBuffer<float> image, depth, alpha;  // C x H x W, H x W, H x W
  DeviceBuffer<float> final_transmittance;  // H x W
  DeviceBuffer<uint32_t> last_contributor;  // H x W: tile-list positions walked up to the last contributor

  // Backward (backward.cu, preprocess_backward.cu): this call's output
  // gradients on the device (the upload buffers below or the caller's; depth
  // and alpha may be null).
  const float* dimage = nullptr;
  const float* ddepth = nullptr;
  const float* dalpha = nullptr;
  DeviceBuffer<float> up_dimage, up_ddepth, up_dalpha;
  DeviceBuffer<float> records;  // N x (kGColor + C), or N x C for the channel-only backward
  DeviceBuffer<float> g_means, g_means2d, g_log_scales, g_rotations, g_logit_opacities, g_channels;

  const float* channel_colors() const { return sh_mode ? colors.data() : in.channel_values; }
  size_t pixels() const { return static_cast<size_t>(width) * height; }

  // Device memory held by the buffers.
  size_t Bytes() const {
    size_t b = 0;
    auto add = [&b](const auto&... buffers) { ((b += buffers.bytes()), ...); };
    add(up_means, up_log_scales, up_rotations, up_logit_opacities, up_channel_values, background, mean2d,
        conic_opacity, depths, colors, rgb_clamped, radii, bins, touched, offsets, keys, keys_sorted, ids, ids_sorted,
        cub_scratch, tile_ranges, image, depth, alpha, final_transmittance, last_contributor, up_dimage, up_ddepth,
        up_dalpha, records, g_means, g_means2d, g_log_scales, g_rotations, g_logit_opacities, g_channels);
    return b;
  }
};

// The stages, in call order (each launches on the default stream).
void Preprocess(RasterState& s);
void BinGaussians(RasterState& s);
void RenderForward(RasterState& s);
void RenderBackward(RasterState& s);
void RenderBackwardChannels(RasterState& s);
void PreprocessBackward(RasterState& s);
void PreprocessBackwardChannels(RasterState& s);

}  // namespace carf::splat::cuda
