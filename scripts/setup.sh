#!/usr/bin/env bash
# Installs what npr-ar needs on Debian 12 (only what is missing) and checks
# the Rust toolchain. Safe to run again. Needs root or sudo for apt-get.
set -euo pipefail

packages=(
  mesa-vulkan-drivers     # lavapipe: Vulkan on the CPU when there is no GPU
  libvulkan1              # the Vulkan loader (ash loads it at run time)
  vulkan-validationlayers # VK_LAYER_KHRONOS_validation, used by --validate and every test
  libshaderc-dev          # shaderc (static) for build.rs
  glslang-dev             # glslang static archives that Debian's shaderc leaves out
  spirv-tools             # SPIRV-Tools static archives, same reason
  libclang1-14            # bindgen, run by the v4l crate's build (V4L2 headers)
  libx11-xcb1 libxcursor1 libxrandr2 libxi6 libxkbcommon-x11-0  # winit's X11 (loaded at run time)
  xvfb                    # a virtual X server: the window tests run in one
  ffmpeg                  # reads our Y4M recordings in the tests (interop with the owner's tool)
  ca-certificates
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}" >&2
  sudo=""
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || { echo "setup: need root or sudo to install ${missing[*]}" >&2; exit 1; }
    sudo="sudo"
  fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

if ! command -v cargo >/dev/null; then
  for c in "$HOME/.cargo/bin/cargo" /usr/local/cargo/bin/cargo; do
    [ -x "$c" ] && export PATH="$(dirname "$c"):$PATH" && break
  done
fi
command -v cargo >/dev/null || {
  echo "setup: cargo not found; install Rust (https://rustup.rs) and run again" >&2
  exit 1
}
