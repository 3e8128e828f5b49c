#!/usr/bin/env bash
# Installs what dtm-retarget needs on Debian 12 when it is missing: pkg-config, clang
# (bindgen), FFmpeg's dev libraries and the ffmpeg/ffprobe tools, and a current Rust
# toolchain through rustup (into ~/.cargo; Debian 12's own cargo is too old) when there
# is no cargo. Idempotent. Callers put ~/.cargo/bin on PATH afterwards.
set -euo pipefail

# xvfb, libx11-6, libxcursor1: the preview window (minifb loads Xlib at run time) and its
# test under a virtual X server; linux-libc-dev: the V4L2 headers for the v4l crate;
# build-essential: the C/C++ compilers for the linker and the fuzzer's libFuzzer.
# curl, ca-certificates: rustup's installer. parallel: scripts/batch.sh.
pkgs=(pkg-config clang libclang-dev libavcodec-dev libavformat-dev libavutil-dev libswresample-dev libswscale-dev ffmpeg
  linux-libc-dev xvfb libx11-6 libxcursor1 build-essential curl ca-certificates parallel)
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
export PATH="$HOME/.cargo/bin:$PATH"
if ! command -v cargo >/dev/null 2>&1; then
  echo "installing the Rust toolchain with rustup (into ~/.cargo)" >&2
  curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh -s -- -y -q --profile minimal || {
    echo "error: could not install Rust with rustup (is https://sh.rustup.rs reachable?): install Rust 1.82 or newer, then run this again" >&2
    exit 2
  }
fi
# Rust 1.82 or newer.
ver=$(rustc --version | awk '{print $2}')
if [ "$(printf '%s\n1.82.0\n' "$ver" | sort -V | head -n1)" != "1.82.0" ]; then
  if command -v rustup >/dev/null 2>&1; then
    rustup update stable -q
  else
    echo "error: rustc $ver is too old: Rust 1.82 or newer is needed (install it with rustup)" >&2
    exit 2
  fi
fi
