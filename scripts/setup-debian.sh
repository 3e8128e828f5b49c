#!/usr/bin/env bash
# Installs what dtm-retarget needs on Debian 12 when it is missing: pkg-config, clang
# (bindgen), FFmpeg's dev libraries and the ffmpeg/ffprobe tools. Idempotent.
set -euo pipefail

# xvfb, libx11-6, libxcursor1: the preview window (minifb loads Xlib at run time) and its
# test under a virtual X server; linux-libc-dev: the V4L2 headers for the v4l crate;
# build-essential: the C/C++ compilers for the linker and the fuzzer's libFuzzer.
pkgs=(pkg-config clang libclang-dev libavcodec-dev libavformat-dev libavutil-dev libswscale-dev ffmpeg
  linux-libc-dev xvfb libx11-6 libxcursor1 build-essential)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing: ${missing[*]}" >&2
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
if ! command -v cargo >/dev/null 2>&1; then
  echo "error: cargo not found: install a current Rust toolchain (rustup; Rust 1.82 or newer)" >&2
  exit 2
fi
