#!/usr/bin/env bash
# Run ON THE DEVICE MACHINE (see prepare.sh): issue 6's hardware figures in one call, about
# 6-8 minutes. Everything it prints is also written to $OUT (device.log, bench.txt, tests.txt).
#   1. which Vulkan adapter wgpu sees (fails loudly when none);
#   2. the GPU agreement tests on the hardware adapter, both precisions, both f64 layouts
#      (the `hardware_*` tests, ignored by default), the 256 × 10 min agreement runs included;
#   3. bench_gpu: filter-steps/s for N ∈ {1, 64, 1024, 4096, 16384}, f64 in both layouts and
#      f32, and the CPU reference on the same machine (16 cores there) for the ratio.
# Usage elsewhere (a quick dry run on lavapipe): EGI_GPU_ADAPTER=software DEVICE_QUICK=1 bash tools/device/run.sh
set -uo pipefail
cd "$(dirname "$0")/../.."
OUT="${OUT:-/tmp/egi-device-out}"
mkdir -p "$OUT"
exec > >(tee "$OUT/device.log") 2>&1
if [ -d .device/gl ] && ! ldconfig -p | grep -q libvulkan.so.1; then
  for f in .device/gl/*.deb; do dpkg -x "$f" /; done
  ldconfig
fi
if [ -f /usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json ] && [ -z "${VK_DRIVER_FILES:-}" ]; then
  export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
fi
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp}"
export EGI_GPU_ADAPTER="${EGI_GPU_ADAPTER:-hardware}"
export EGI_REQUIRE_ADAPTER=1
date; uname -a; nvidia-smi -L 2>/dev/null || true
BIN=.device
[ -x "$BIN/bench_gpu" ] || BIN=target/release/examples   # dry run on the build machine
TESTS="${EGI_HOST_TESTS:-$BIN/egi_host_tests}"
if [ "$EGI_GPU_ADAPTER" = hardware ]; then
  filter=(hardware_ gpu_filter_agreement_full)
else
  filter=(lavapipe_f64::gpu_filter_agrees_with_cpu)
fi
if [ -x "$TESTS" ]; then
  echo "== GPU tests on the $EGI_GPU_ADAPTER adapter"
  timeout 300 "$TESTS" "${filter[@]}" --include-ignored --test-threads=1 --nocapture 2>&1 | grep -E "^test |agreement|worst|panicked|result|trajectories|layouts|default drive" | tee "$OUT/tests.txt"
else
  echo "no test binary at $TESTS (run tools/device/prepare.sh)"
fi
echo "== bench_gpu"
if [ -n "${DEVICE_QUICK:-}" ]; then ns=(1 64); secs=5; else ns=(1 64 1024 4096 16384); secs=20; fi
timeout 240 "$BIN/bench_gpu" "$secs" "${ns[@]}" 2>&1 | tee "$OUT/bench.txt"
date
