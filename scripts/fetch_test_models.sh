#!/usr/bin/env bash
# Fetch the real trained networks the tests use into .cache/ (git-ignored). Idempotent.
# - microwink 0.0.4 (PyPI sdist, Apache-2.0): models/seg_model.onnx, a YOLOv8-seg network for
#   ID cards (one class; input 1x3x640x640; outputs (1, 37, 8400) and (1, 32, 160, 160)), the
#   photos assets/data/*.png and the reference renderings tests/truth/seg_model/*.png.
#   Used by tests/perception/test_real_network.py, which skips when it is missing.
# The tests never download anything; run this (or `make models`) once beforehand.
# Usage: bash scripts/fetch_test_models.sh   (env: PYTHON, ARTMAP_TEST_MODELS = target folder)
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-python3}
DEST=${ARTMAP_TEST_MODELS:-.cache}
NAME=microwink-0.0.4
SHA256=cc312da40571c61e6f70cfec2b795fca8d794f5d85c0e2b220c80dda6ba38abb

if [ -f "$DEST/$NAME/.fetched" ]; then
  echo "$DEST/$NAME: already fetched"
  exit 0
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$PY" -m pip download --quiet --disable-pip-version-check --no-deps --no-binary :all: \
  microwink==0.0.4 -d "$tmp"
"$PY" - "$tmp/$NAME.tar.gz" "$SHA256" <<'PYEOF'
import hashlib, sys
path, want = sys.argv[1], sys.argv[2]
got = hashlib.sha256(open(path, "rb").read()).hexdigest()
if got != want:
    sys.exit(f"{path}: sha256 {got}, expected {want}; not unpacking it")
PYEOF
mkdir -p "$tmp/unpacked" "$DEST"
tar -xzf "$tmp/$NAME.tar.gz" -C "$tmp/unpacked"
touch "$tmp/unpacked/$NAME/.fetched"
rm -rf "${DEST:?}/$NAME"
mv "$tmp/unpacked/$NAME" "$DEST/$NAME"
echo "$DEST/$NAME: fetched ($(du -sh "$DEST/$NAME" | cut -f1))"
