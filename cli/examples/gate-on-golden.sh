#!/usr/bin/env bash
# CI gate: run a pipeline over a recorded flight and fail when it finds too little of what the
# truth holds, or too much that it does not. The truth is a file of frame records: the
# reviewed ground truth, or a reviewed golden output of an earlier run. Scores have
# tolerances, so the gate holds across CPUs and encoders, and when the pipeline improves.
#
#   cli/examples/gate-on-golden.sh FLIGHT TRUTH.jsonl [PIPELINE]
#   cli/examples/gate-on-golden.sh samples/red-obstacle.mp4 samples/truth/red-obstacle.jsonl
#   MIN_RECALL=0.99 cli/examples/gate-on-golden.sh samples/red-obstacle.mp4 samples/golden/red-obstacle.jsonl
#
# Exit 0 passed, 5 a gate failed (the line on stderr names it), 2 a bad pipeline or a truth
# that does not describe the flight, 3 an unreadable flight or truth file.
set -euo pipefail

usage="usage: gate-on-golden.sh FLIGHT TRUTH.jsonl [PIPELINE]"
flight=${1:?$usage}
truth=${2:?$usage}
pipeline=${3:-red-obstacle}

actual=$(mktemp)
trap 'rm -f "$actual"' EXIT

aerovis detect "$flight" --pipeline "$pipeline" --quiet --out "$actual"
# Boxes match at IoU >= 0.5: a detection a pixel or two off still counts, a miss does not.
aerovis eval "$actual" "$truth" --iou "${MIN_IOU:-0.5}" \
    --min-recall "${MIN_RECALL:-0.95}" --min-precision "${MIN_PRECISION:-0.95}"
