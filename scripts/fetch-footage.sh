#!/usr/bin/env bash
# Fetches OpenCV's sample clip vtest.avi from Debian's opencv-doc package into
# target/test-data/ (never committed). Prints its path.
set -euo pipefail
cd "$(dirname "$0")/.."
dest=target/test-data
mkdir -p "$dest"
if [ ! -s "$dest/vtest.avi" ]; then
  tmp=$(mktemp -d)
  (cd "$tmp" && apt-get download opencv-doc >/dev/null 2>&1 || { apt-get update -qq >/dev/null && apt-get download opencv-doc >/dev/null; })
  dpkg -x "$tmp"/opencv-doc_*.deb "$tmp/x"
  f=$(find "$tmp/x" -name vtest.avi | head -n 1)
  [ -n "$f" ] || { echo "error: vtest.avi not found in opencv-doc" >&2; exit 1; }
  cp "$f" "$dest/vtest.avi"
  rm -rf "$tmp"
fi
echo "$PWD/$dest/vtest.avi"
