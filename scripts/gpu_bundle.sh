#!/usr/bin/env bash
# Builds the GPU check's executables here (nvcc compiles without a GPU) for
# the lent card's architecture, and packs them, with the shared libraries
# they need that a bare CUDA machine lacks (OpenCV, fmt, spdlog, ...: our
# Debian dependencies), into gpu_bundle/ (git-ignored). scripts/gpu_check.sh
# runs that bundle when it finds one, instead of building on the GPU machine
# (whose image has nvcc and CMake but none of our -dev packages).
#
#   scripts/gpu_bundle.sh [ARCH]       ARCH: CUDA architecture, default 90 (H100, H200)
#
# CARF_GPU_SAMPLE_WS=WS adds WS's pretrained Gaussians and undistorted
# cameras (e.g. the sample's, after scripts/run_sample.sh) as
# gpu_bundle/sample/, on which gpu_check.sh compares the devices too.
#
# Then, on the GPU machine: bash scripts/gpu_check.sh (the device tool's
# `run` with carry ["gpu_bundle"]).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BUILD="${CARF_GPU_BUNDLE_BUILD:-$ROOT/build-gpu-bundle}"
BUNDLE="$ROOT/gpu_bundle"
ARCH="${1:-90}"
GEN=()
if command -v ninja > /dev/null; then GEN=(-G Ninja); fi
# Static CUDA runtime (the machine's driver is all it needs); --as-needed
# drops libraries the executables do not use (most of OpenCV's).
cmake -S "$ROOT" -B "$BUILD" "${GEN[@]}" -DCMAKE_BUILD_TYPE=Release -DCARF_WITH_CUDA=ON \
  -DCMAKE_CUDA_ARCHITECTURES="$ARCH" -DCARF_CUDA_STATIC_RUNTIME=ON -DCMAKE_EXE_LINKER_FLAGS=-Wl,--as-needed
targets=(test_cuda_parity test_cuda_pretrain test_cuda_field test_cuda_trainer carf_bench_raster_cuda carf_bench_train_cuda
         carf_bench_field_cuda carf_sample_parity_cuda)
cmake --build "$BUILD" -j "$(nproc)" --target "${targets[@]}"
rm -rf "$BUNDLE"
mkdir -p "$BUNDLE/bin" "$BUNDLE/lib"
for t in "${targets[@]}"; do cp "$BUILD/bin/$t" "$BUNDLE/bin/"; done
# Every shared library ldd resolves, but the C library's own, the loader,
# the driver (the machine's: it must match its kernel module) and cuBLAS
# (600 MB with cublasLt: the GPU machine's CUDA toolkit has it, and
# gpu_check.sh puts its folder on the library path).
for t in "${targets[@]}"; do
  ldd "$BUILD/bin/$t" | awk '/=> \// {print $3}'
done | sort -u | while read -r lib; do
  case "$(basename "$lib")" in
    libc.so*|libm.so*|libpthread.so*|libdl.so*|librt.so*|ld-linux*|libcuda.so*|libnvidia*|libcublas*) ;;
    *) cp -L "$lib" "$BUNDLE/lib/" ;;
  esac
done
if [[ -n "${CARF_GPU_SAMPLE_WS:-}" ]]; then
  mkdir -p "$BUNDLE/sample/gaussians" "$BUNDLE/sample/colmap/undistorted"
  cp "$CARF_GPU_SAMPLE_WS/gaussians/point_cloud.ply" "$BUNDLE/sample/gaussians/"
  cp -r "$CARF_GPU_SAMPLE_WS/colmap/undistorted/sparse" "$BUNDLE/sample/colmap/undistorted/"
fi
git -C "$ROOT" rev-parse HEAD > "$BUNDLE/commit"
echo "gpu_bundle: $(du -sh "$BUNDLE" | cut -f1) in $BUNDLE (sm_$ARCH, commit $(cut -c1-12 "$BUNDLE/commit"))"
