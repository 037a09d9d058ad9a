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
# The shipped prism models on frames 0 and 1 of trajectory 0 of the demo's
# held-out set (./rbd datagen --body prism --n 50 --seed 12345).
for m in f32 int8; do
  build/host-release/bin/rbd-predict --model models/prism.$m.rbdm \
    --frames tests/golden/frames/prism_frame0.rgb tests/golden/frames/prism_frame1.rgb --steps 99 --dump \
    > tests/golden/expected/prism.$m.dump
done
# The embedded-Linux flight loop on the shipped int8 prism model: three
# ticks of the two-frame estimator over the prism frames 0, 1, 0, 1 (as
# run_flight_test.cmake does), and its attitude filter over the 24 frames
# of tests/golden/frames/prism_sequence (run_filter_test.cmake; the frames
# come from the dataset by tests/golden/extract_sequence.py).
camera="$(mktemp -d)"
trap 'rm -rf "$camera"' EXIT
i=0
for f in prism_frame0 prism_frame1 prism_frame0 prism_frame1; do
  cp tests/golden/frames/$f.rgb "$camera/frame_0000$i.rgb"
  i=$((i + 1))
done
build/host-release/bin/rbd-linux-flight models/prism.int8.rbdm "$camera" --estimator two-frame --predict 10 --no-wait \
  > tests/golden/expected/linux_flight.jsonl
build/host-release/bin/rbd-linux-flight models/prism.int8.rbdm tests/golden/frames/prism_sequence \
  --no-wait --estimator filter --predict 10 > tests/golden/expected/linux_flight_filter.jsonl
# The firmware's check: the hash of the int8 model's 30-state dump.
build/host-release/tests/golden_predict tests/golden/models/test.int8.rbdm tests/golden/frames/frame0.rgb \
  tests/golden/frames/frame1.rgb 30 --fnv > tests/golden/expected/test.int8.30.fnv
echo "regenerated tests/golden/expected/*.dump, linux_flight.jsonl, linux_flight_filter.jsonl and test.int8.30.fnv"
