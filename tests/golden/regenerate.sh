#!/usr/bin/env bash
# Regenerates the golden vectors from the committed models and frames with
# the host-release build. A golden file changes only in a commit that says why.
set -euo pipefail
cd "$(dirname "$0")/../.."
for m in f32 int8; do
  build/host-release/bin/rbd-predict --model tests/golden/models/test.$m.rbdm \
    --frames tests/golden/frames/frame0.rgb tests/golden/frames/frame1.rgb --steps 99 --dump \
    > tests/golden/expected/test.$m.dump
done
echo "regenerated tests/golden/expected/*.dump"
