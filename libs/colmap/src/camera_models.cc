#include "carf/colmap/camera_models.h"

#include "carf/core/error.h"

namespace carf::colmap {

bool IsValidCameraModelId(int id) {
#define CARF_CAMERA_MODEL_CASE(M) if (id == static_cast<int>(M::kId)) return true;
  CARF_CAMERA_MODELS
#undef CARF_CAMERA_MODEL_CASE
  return false;
}

CameraModelId CameraModelIdFromName(const std::string& name) {
#define CARF_CAMERA_MODEL_CASE(M) if (name == M::kName) return M::kId;
  CARF_CAMERA_MODELS
#undef CARF_CAMERA_MODEL_CASE
  ThrowInput("unknown camera model '{}'", name);
}

std::string CameraModelName(CameraModelId id) {
#define CARF_CAMERA_MODEL_CASE(M) if (id == M::kId) return M::kName;
  CARF_CAMERA_MODELS
#undef CARF_CAMERA_MODEL_CASE
  ThrowInput("unknown camera model id {}", static_cast<int>(id));
}

int CameraModelNumParams(CameraModelId id) {
#define CARF_CAMERA_MODEL_CASE(M) if (id == M::kId) return M::kNumParams;
  CARF_CAMERA_MODELS
#undef CARF_CAMERA_MODEL_CASE
  ThrowInput("unknown camera model id {}", static_cast<int>(id));
}

std::string CameraModelParamsInfo(CameraModelId id) {
#define CARF_CAMERA_MODEL_CASE(M) if (id == M::kId) return M::kParamsInfo;
  CARF_CAMERA_MODELS
#undef CARF_CAMERA_MODEL_CASE
  ThrowInput("unknown camera model id {}", static_cast<int>(id));
}

std::vector<CameraModelId> AllCameraModelIds() {
  std::vector<CameraModelId> ids;
#define CARF_CAMERA_MODEL_CASE(M) ids.push_back(M::kId);
  CARF_CAMERA_MODELS
#undef CARF_CAMERA_MODEL_CASE
  return ids;
}

void CameraModelImgFromCam(CameraModelId id, const double* params, double u, double v, double* x,
                           double* y) {
  switch (id) {
#define CARF_CAMERA_MODEL_CASE(M) \
  case M::kId:                    \
    M::ImgFromCam(params, u, v, x, y); \
    return;
    CARF_CAMERA_MODELS
#undef CARF_CAMERA_MODEL_CASE
    default: break;
  }
  ThrowInput("unknown camera model id {}", static_cast<int>(id));
}

void CameraModelCamFromImg(CameraModelId id, const double* params, double x, double y, double* u,
                           double* v) {
  switch (id) {
#define CARF_CAMERA_MODEL_CASE(M) \
  case M::kId:                    \
    M::CamFromImg(params, x, y, u, v); \
    return;
    CARF_CAMERA_MODELS
#undef CARF_CAMERA_MODEL_CASE
    default: break;
  }
  ThrowInput("unknown camera model id {}", static_cast<int>(id));
}

}  // namespace carf::colmap
