#!/usr/bin/env bash
# Fetches OpenCV's sample clip vtest.avi and the scene zoo's photographs (home.jpg,
# leuvenA.jpg, aloeL.jpg, stuff.jpg) from Debian's opencv-doc package into
# target/test-data/ (never committed). Prints the clip's path.
set -euo pipefail
cd "$(dirname "$0")/.."
dest=target/test-data
photos=(home.jpg leuvenA.jpg aloeL.jpg stuff.jpg)
mkdir -p "$dest/photos"
have=1
[ -s "$dest/vtest.avi" ] || have=0
for p in "${photos[@]}"; do [ -s "$dest/photos/$p" ] || have=0; done
if [ "$have" = 0 ]; then
  tmp=$(mktemp -d)
  (cd "$tmp" && apt-get download opencv-doc >/dev/null 2>&1 || { apt-get update -qq >/dev/null && apt-get download opencv-doc >/dev/null; })
  dpkg -x "$tmp"/opencv-doc_*.deb "$tmp/x"
  f=$(find "$tmp/x" -name vtest.avi | head -n 1)
  [ -n "$f" ] || { echo "error: vtest.avi not found in opencv-doc" >&2; exit 1; }
  cp "$f" "$dest/vtest.avi"
  for p in "${photos[@]}"; do
    f=$(find "$tmp/x" -path "*examples/data/$p" | head -n 1)
    [ -n "$f" ] || { echo "error: $p not found in opencv-doc" >&2; exit 1; }
    cp "$f" "$dest/photos/$p"
  done
  rm -rf "$tmp"
fi
echo "$PWD/$dest/vtest.avi"
