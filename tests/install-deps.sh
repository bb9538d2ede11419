#!/usr/bin/env bash
# Installs what `cargo test` needs beyond Rust, where it is missing (Debian/Ubuntu): Xvfb, for the
# tests that open the viewer's window, and xdotool, which presses its keys as a user would. No Vulkan driver is needed: without one the GPU tests run on
# wgpu's GL backend (llvmpipe through EGL, on every Mesa install). `--vulkan` also installs lavapipe
# (mesa-vulkan-drivers), the adapter CI and the README's measurements use.
set -euo pipefail

need=()
command -v xvfb-run >/dev/null 2>&1 || need+=(xvfb)
command -v xdotool >/dev/null 2>&1 || need+=(xdotool)
if [ "${1:-}" = "--vulkan" ]; then
  ls /usr/share/vulkan/icd.d/lvp_icd*.json >/dev/null 2>&1 || need+=(mesa-vulkan-drivers)
fi
[ ${#need[@]} -eq 0 ] && exit 0

echo "installing: ${need[*]}"
sudo=()
[ "$(id -u)" -eq 0 ] || sudo=(sudo)
"${sudo[@]}" apt-get update -qq || true
"${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}"
