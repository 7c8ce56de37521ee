#!/usr/bin/env bash
# The GPU check, in one run on a machine with an NVIDIA GPU (under 8 minutes
# on an H100): device info, the GPU-labelled tests (CPU-vs-CUDA parity of the
# rasterizer, the pretraining and the referring field's step and training;
# they skip on machines without a device)
# and the CUDA benchmarks, then a short table last. Output is also written to
# $OUT/gpu_check.log (or docs/bench/gpu_check.log) for docs/bench/gpu.md.
#
# Executables: from gpu_bundle/ when it exists (scripts/gpu_bundle.sh built
# it elsewhere, with the libraries a bare CUDA machine lacks), else a CUDA
# build here (needs the Debian -dev packages of scripts/setup.sh).
#
#   scripts/gpu_check.sh            CARF_BUILD_DIR (default build-gpu), JOBS (default nproc)
set -uo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BUILD="${CARF_BUILD_DIR:-$ROOT/build-gpu}"
DEST="${OUT:-$ROOT/docs/bench}"
LOG="$DEST/gpu_check.log"
mkdir -p "$DEST"
exec > >(tee "$LOG") 2>&1
start=$(date +%s)
status=()

echo "== device ($(date -u +%Y-%m-%dT%H:%MZ))"
nvidia-smi --query-gpu=name,memory.total,driver_version,compute_cap --format=csv || echo "nvidia-smi unavailable"
if [[ -x "$ROOT/gpu_bundle/bin/test_cuda_parity" ]]; then
  BIN="$ROOT/gpu_bundle/bin"
  # cuBLAS is not in the bundle: the machine's CUDA toolkit (or its Python wheels) has it.
  CUBLAS_DIRS="$(ls -d /usr/local/cuda/lib64 /usr/local/cuda/targets/x86_64-linux/lib 2> /dev/null | tr '\n' ':')"
  CUBLAS_DIRS+="$(python3 -c 'import os, nvidia.cublas as m; print(os.path.join(list(m.__path__)[0], "lib"))' 2> /dev/null || true)"
  export LD_LIBRARY_PATH="$ROOT/gpu_bundle/lib:${CUBLAS_DIRS}${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  echo "== executables from gpu_bundle/ (commit $(cat "$ROOT/gpu_bundle/commit" 2> /dev/null || echo '?'))"
else
  echo "== build (CUDA on, this card's architecture)"
  GEN=()
  if command -v ninja > /dev/null; then GEN=(-G Ninja); fi
  ARCH="$(nvidia-smi --query-gpu=compute_cap --format=csv,noheader 2> /dev/null | head -n1 | tr -d '. ')"
  ARCH_FLAG=()
  if [[ -n "$ARCH" ]]; then ARCH_FLAG=(-DCMAKE_CUDA_ARCHITECTURES="$ARCH"); fi
  cmake -S "$ROOT" -B "$BUILD" "${GEN[@]}" -DCMAKE_BUILD_TYPE=Release -DCARF_WITH_CUDA=ON "${ARCH_FLAG[@]}" || exit 1
  cmake --build "$BUILD" -j "${JOBS:-$(nproc)}" \
    --target test_cuda_parity test_cuda_pretrain test_cuda_field test_cuda_trainer carf_bench_raster_cuda \
    carf_bench_train_cuda carf_bench_field_cuda carf_sample_parity_cuda || exit 1
  BIN="$BUILD/bin"
  echo "build: $(( $(date +%s) - start )) s"
fi

run() {  # name, command...
  local name="$1"
  shift
  local t0
  t0=$(date +%s)
  if "$@"; then status+=("$name|pass|$(( $(date +%s) - t0 )) s"); else status+=("$name|FAIL|$(( $(date +%s) - t0 )) s"); fi
}
echo "== GPU tests: the rasterizer against the CPU"
run "cuda_parity" "$BIN/test_cuda_parity"
echo "== GPU tests: the pretraining against the CPU"
run "cuda_pretrain" "$BIN/test_cuda_pretrain"
echo "== GPU tests: the referring field's step and training against the CPU"
run "cuda_field" "$BIN/test_cuda_field"
run "cuda_trainer" "$BIN/test_cuda_trainer"
if [[ -f "$ROOT/gpu_bundle/sample/gaussians/point_cloud.ply" ]]; then
  echo "== the rasterizer against the CPU on the sample's pretrained Gaussians"
  run "sample_parity" "$BIN/carf_sample_parity_cuda" --workspace "$ROOT/gpu_bundle/sample" --json "$DEST/sample_parity.json"
fi
echo "== benchmarks"
run "bench_raster_cuda" "$BIN/carf_bench_raster_cuda" --runs 10 --json "$DEST/raster_cuda.json"
run "bench_train_cuda" "$BIN/carf_bench_train_cuda" --steps 200 --cpu-steps 1 --json "$DEST/train_cuda.json"
run "bench_field_cuda" "$BIN/carf_bench_field_cuda" --steps 100 --compare-steps 500 --json "$DEST/field_cuda.json"

echo "== summary ($(( $(date +%s) - start )) s in all)"
printf '%-20s %-6s %s\n' "check" "result" "time"
for row in "${status[@]}"; do IFS='|' read -r a b c <<< "$row"; printf '%-20s %-6s %s\n' "$a" "$b" "$c"; done
if [[ -f "$DEST/raster_cuda.json" ]]; then
  python3 - "$DEST/raster_cuda.json" << 'PY'
import json, sys
d = json.load(open(sys.argv[1]))
print(f"rasterizer on {d['device']} (device-resident API, ms; targets: 1M RGB 1080p fwd+bwd <= 10, C=1 channel-only <= 50 %)")
for r in d["rows"]:
    print(f"  {r['case']:<16} {r['gaussians']:>8} {r['width']}x{r['height']}: fwd {r['device_forward_ms']:.2f}, "
          f"fwd+bwd {r['device_forward_backward_ms']:.2f}, {r['context_mib'] + r['inputs_mib']:.0f} MiB")
PY
fi
if [[ -f "$DEST/train_cuda.json" ]]; then
  python3 - "$DEST/train_cuda.json" << 'PY'
import json, sys
d = json.load(open(sys.argv[1]))
print(f"pretraining {d['gaussians']} Gaussians at {d['width']}x{d['height']}: "
      f"{d['gpu_steps_per_second']:.1f} steps/s on the GPU (target >= 40), {d['cpu_steps_per_second']:.3f} on the CPU")
a = d.get("agreement")
if a:
    c, g = a["cpu"], a["gpu"]
    print(f"  CPU vs GPU, {a['steps']} steps: PSNR {c['psnr']:.3f} vs {g['psnr']:.3f} dB, loss {c['tail_loss']:.5f} vs "
          f"{g['tail_loss']:.5f}, {c['gaussians']} vs {g['gaussians']} Gaussians")
PY
fi
if [[ -f "$DEST/field_cuda.json" ]]; then
  python3 - "$DEST/field_cuda.json" << 'PY'
import json, sys
d = json.load(open(sys.argv[1]))
t = d["throughput"]
print(f"field training {t['gaussians']} Gaussians at {t['width']}x{t['height']}: {t['gpu_steps_per_second']:.1f} steps/s "
      f"(target >= 40), step buffers {t['step_buffers_mb']:.0f} MB + weights {t['captured_weights_mb']:.0f} MB (target < 8 GB)")
a = d.get("agreement")
if a:
    print(f"  CPU vs GPU, {a['steps']} steps: mean loss of the last {a['tail']} {a['cpu_mean_loss']:.5f} vs {a['gpu_mean_loss']:.5f}")
PY
fi
for row in "${status[@]}"; do [[ "$row" == *"|FAIL|"* ]] && exit 1; done
exit 0
