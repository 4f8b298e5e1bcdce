#!/usr/bin/env bash
# CI gate: run a pipeline over a recorded flight and fail when its detections differ from the
# reviewed golden output. aerovis's output of a file run is deterministic, so a plain diff is
# the comparison; review the diff and re-bless the golden file when a change is intended.
#
#   cli/examples/gate-on-golden.sh FLIGHT GOLDEN.jsonl [PIPELINE]
#   cli/examples/gate-on-golden.sh samples/red-obstacle.mp4 samples/golden/red-obstacle.jsonl
set -euo pipefail

flight=${1:?usage: gate-on-golden.sh FLIGHT GOLDEN.jsonl [PIPELINE]}
golden=${2:?usage: gate-on-golden.sh FLIGHT GOLDEN.jsonl [PIPELINE]}
pipeline=${3:-red-obstacle}

actual=$(mktemp)
trap 'rm -f "$actual"' EXIT

# Exit codes 2 (bad pipeline) and 3 (unreadable flight) fail the gate on their own.
aerovis detect "$flight" --pipeline "$pipeline" --quiet --out "$actual"

if ! diff -q "$golden" "$actual" >/dev/null; then
    changed=$(diff "$golden" "$actual" | grep -c '^>' || true)
    echo "gate: $changed of $(wc -l <"$golden") frame records differ from $golden" >&2
    # head closes the pipe early; with pipefail that SIGPIPE would be the script's status
    diff "$golden" "$actual" | head -n 6 >&2 || true
    exit 1
fi
echo "gate: $(wc -l <"$actual") frame records match $golden"
