// The referring field's step on a CUDA device (docs/cuda.md): the same
// objective as FieldObjective<float> (objective.h), whose orchestration
// (FieldStep) it shares, with the work over the N Gaussians - the Gaussian MLPs, the
// cross-attention's products and row-wise steps, renders, BCE, the
// contrastive pooling and every backward over N - on the device through
// cuBLAS and the kernels of src/cuda/. The host keeps what is word- or
// view-sized: the text and camera MLPs, the keys' W x d algebra
// (attention_keys.h), the camera offsets and the contrastive loss over the
// pooled feature. Per step the host reads the parameters after the
// per-Gaussian features (a few MB) and small W x d results; N-sized arrays
// never leave the device.
//
// In a build without the CUDA backend, or on a machine without a device,
// construction is an InputError.
#pragma once

#include <cstddef>
#include <memory>

#include "carf/refer/objective.h"
#include "carf/splat/device_raster.h"

namespace carf::refer {

// Renders per-Gaussian logits of a view on the device and back. Pointers
// are device pointers; a returned one is valid until the next call.
class DeviceLogitRenderer {
 public:
  virtual ~DeviceLogitRenderer() = default;
  virtual size_t Pixels(int view) const = 0;
  // The image (Pixels(view)) of logits (N).
  virtual const float* Render(int view, const float* logits) = 0;
  // dL/dlogits (N) of dL/dimage, for the view of the last Render.
  virtual const float* Backward(int view, const float* dimage) = 0;
};

// Whether this build has the CUDA backend and a device is usable.
inline bool DeviceFieldAvailable() { return splat::DeviceRasterAvailable(); }

class DeviceFieldObjective : public FieldStep<float> {
 public:
  explicit DeviceFieldObjective(const FieldLayout& layout);
  ~DeviceFieldObjective() override;

  // params: the full parameter vector on the device. grads: a zeroed
  // full-size device vector to add the gradient into, or nullptr (forward
  // only). pb.positions are uploaded when they change.
  StepLosses Evaluate(const float* params, const StepProblem<float>& pb, DeviceLogitRenderer& renderer,
                      float* grads);

  // Device bytes held by the step's buffers.
  size_t DeviceBytes() const;

  // Inference stays on the CPU: FieldObjective<float>::Logits on host parameters.

 protected:
  void GaussiansForward(const float* params, const Mat<float>& positions) override;
  void InteractionForward(const float* params) override;
  void BeginBackward() override;
  double ViewBce(int pass, float offset, const ViewTerm<float>& view, double weight, bool grads,
                 double* dlogit_sum) override;
  Eigen::RowVectorXd Pool(const float* params, size_t pass, bool lerf, size_t k) override;
  void InteractionBackward(const float* params, float* grads) override;
  void GaussiansBackward(const float* params, const Mat<float>& positions, float* grads) override;

 private:
  struct Buffers;  // device_objective.cc
  std::unique_ptr<Buffers> buf_;
  const float* dparams_ = nullptr;  // the step's device parameters and gradient
  float* dgrads_ = nullptr;
  DeviceLogitRenderer* drenderer_ = nullptr;
  AlignedVector<float> host_params_, host_grads_;  // full size; only [shared_begin, total) is used
};

}  // namespace carf::refer
