#include "carf/core/device.h"

#include <gtest/gtest.h>

#include "carf/core/error.h"

namespace carf {
namespace {

TEST(Device, CpuAlwaysResolves) { EXPECT_EQ(ResolveDevice("cpu"), Device::kCpu); }

TEST(Device, AutoFollowsDeviceCount) {
  EXPECT_EQ(ResolveDevice("auto"), CudaDeviceCount() > 0 ? Device::kCuda : Device::kCpu);
}

TEST(Device, CudaWithoutDeviceIsInputError) {
  if (CudaDeviceCount() > 0) {
    EXPECT_EQ(ResolveDevice("cuda"), Device::kCuda);
  } else {
    EXPECT_THROW(ResolveDevice("cuda"), InputError);
  }
}

TEST(Device, UnknownFlagIsInputError) { EXPECT_THROW(ResolveDevice("tpu"), InputError); }

TEST(Device, BuildReportsBackend) {
#ifdef CARF_WITH_CUDA
  EXPECT_TRUE(CudaCompiled());
#else
  EXPECT_FALSE(CudaCompiled());
  EXPECT_EQ(CudaDeviceCount(), 0);
#endif
}

}  // namespace
}  // namespace carf
