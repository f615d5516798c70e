#!/usr/bin/env bash
# Batch rates of the grasp-quality measures beside the plain exact batch, in one run:
# 2,000 random 4-contact grasps (scripts/measure-rate-candidates.py: contacts on a
# sphere, normals tilted up to 30 degrees, friction 0.5, seed 27), scored by
# `grasp-force score --jobs 2` (the batch code a server's workers run), each
# configuration RUNS times in turn; prints candidates/s (from the closing line's
# `elapsed_ms`) and each measure's rate over the plain batch's.
#
#   scripts/bench-measure-rates.sh [BIN...]     # default: this tree's release binary
#
# Several binaries (e.g. main's and a branch's) run one after the other on the same
# candidates, so that their rates compare within one run.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
target=${CARGO_TARGET_DIR:-$repo/target}
runs=${RUNS:-3}
measures=${MEASURES:-friction_margin}
if [ $# -eq 0 ]; then
    (cd "$repo" && cargo build --release --locked --bin grasp-force >&2)
    set -- "$target/release/grasp-force"
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 "$repo/scripts/measure-rate-candidates.py" 2000 27 "$work/candidates.json"
rate() { # BIN MEASURE -> candidates/s
    local flags=()
    [ "$2" != plain ] && flags=(--measures "$2")
    "$1" score "$work/candidates.json" --jobs 2 "${flags[@]}" | tail -n 1 |
        python3 -c 'import json,sys; print(round(2000 / (json.load(sys.stdin)["elapsed_ms"] / 1000)))'
}
for bin in "$@"; do
    for measure in plain ${measures//,/ }; do
        rates=()
        for _ in $(seq "$runs"); do rates+=("$(rate "$bin" "$measure")"); done
        echo "$bin $measure ${rates[*]}"
    done
done | python3 -c '
import sys
rows = [line.split() for line in sys.stdin]
plain = {}
for bin, measure, *rates in rows:
    rates = [int(r) for r in rates]
    if measure == "plain":
        plain[bin] = rates
    low, high = min(rates), max(rates)
    ratio = ""
    if measure != "plain":
        ratio = " = %.4f-%.4f of plain" % (low / max(plain[bin]), high / min(plain[bin]))
    print("%s  %-16s %d-%d candidates/s%s" % (bin, measure, low, high, ratio))
'
