#!/usr/bin/env bash
# Output-pinning harness for behaviour-preserving refactors: runs the release CLI on a
# fixed set of inputs and writes every output (stdout, stderr, exit code) to OUTDIR,
# with the timing fields masked, so that two trees' outputs compare byte for byte:
#
#   scripts/pin-outputs.sh /tmp/pins-before            # on the base commit
#   scripts/pin-outputs.sh /tmp/pins-after             # on the change
#   diff -r /tmp/pins-before/out /tmp/pins-after/out   # must print nothing
#
# The inputs: examples/*.json; tests/repros/*.json; the single-solve repro bodies of
# $REPROS_DIR (default ../shared/repros/round3, skipped when absent); seeded generated
# grasps and the validation cases that `cargo run --example pin_inputs` writes. Each
# solvable input runs with method exact (cone, pyramid:4, objective normal) and with the
# EP seeded under three encodings; validation cases run as they are. Quality measures
# run through `grasp-force score` on the generated grasps and the repros' batches.
# Time limits in the inputs are removed (they make a run depend on the machine's speed);
# only `elapsed_us` / `elapsed_ms` are masked.
set -euo pipefail

out_root=${1:?usage: scripts/pin-outputs.sh OUTDIR}
repo=$(cd "$(dirname "$0")/.." && pwd)
repros_dir=${REPROS_DIR:-$repo/../../shared/repros/round3}
target=${CARGO_TARGET_DIR:-$repo/target}

cd "$repo"
nice -n 5 cargo build --release --locked --bin grasp-force --example pin_inputs >&2
# GRASP_FORCE_BIN runs another build's binary on this tree's inputs (another checkout's
# target/release/grasp-force: its "before" without building it here).
bin=${GRASP_FORCE_BIN:-$target/release/grasp-force}

rm -rf "$out_root"
inputs=$out_root/inputs
out=$out_root/out
mkdir -p "$inputs" "$out"
"$target/release/examples/pin_inputs" "$inputs" >&2

# Copies the single-solve inputs, without time limits; splits pyramid-rotation.json.
python3 - "$inputs" "$repros_dir" <<'PY'
import json, os, sys, glob
inputs, repros = sys.argv[1], sys.argv[2]
def untimed(value):
    if isinstance(value, dict) and isinstance(value.get("solver"), dict):
        value["solver"].pop("time_limit_ms", None)
    return value
def put(name, value):
    with open(os.path.join(inputs, name), "w") as f:
        json.dump(untimed(value), f, indent=1)
for path in sorted(glob.glob("examples/*.json")):
    put("example-" + os.path.basename(path), json.load(open(path)))
for path in sorted(glob.glob("tests/repros/*.json")):
    put("repro-" + os.path.basename(path), json.load(open(path)))
if os.path.isdir(repros):
    for path in sorted(glob.glob(os.path.join(repros, "*.json"))):
        name = os.path.basename(path)
        body = json.load(open(path))
        if "candidates" in body:
            # A batch: scored by `score` below (the heavy run-bytes body is left out).
            if "run-bytes" not in name:
                put("batch-round3-" + name, body)
        elif "original" in body:
            for part in ("original", "rotated"):
                put(f"round3-{part}-{name}", body[part])
        elif "population" in name or "run-bytes" in name:
            continue  # the intake's repros: their limits are the server's
        else:
            put("round3-" + name, body)
PY

mask() { sed -E 's/"elapsed_(us|ms)": ?[0-9.eE+-]+/"elapsed_\1": 0/g'; }

# run NAME ARGS...: one CLI run, its stdout, stderr and exit code in $out/NAME.
run() {
    local name=$1
    shift
    local code=0
    "$bin" "$@" >"$out/$name.stdout" 2>"$out/$name.stderr" || code=$?
    # (An error names its input file: the directory is written as INPUTS.)
    for stream in stdout stderr; do
        mask <"$out/$name.$stream" | sed "s#$inputs/#INPUTS/#g" >"$out/$name.$stream.m"
        mv "$out/$name.$stream.m" "$out/$name.$stream"
    done
    echo "$code" >"$out/$name.code"
}

for file in "$inputs"/valid-*.json "$inputs"/invalid-*.json; do
    run "$(basename "$file" .json)" solve "$file"
done

solvable=("$inputs"/example-*.json "$inputs"/repro-*.json "$inputs"/gen-*.json)
if compgen -G "$inputs/round3-*.json" >/dev/null; then
    solvable+=("$inputs"/round3-*.json)
fi
for file in "${solvable[@]}"; do
    name=$(basename "$file" .json)
    run "$name.exact" solve "$file" --method exact
    run "$name.exact-pyramid4" solve "$file" --method exact --friction-model pyramid:4
    run "$name.exact-normal" solve "$file" --method exact --objective normal
    # PIN_QUICK=1 leaves out the EP on the heavy-dual repro (32-joint fingers: five of
    # the harness's eleven minutes on two cores), for a quick comparison.
    if [ -n "${PIN_QUICK:-}" ] && [ "$name" = repro-heavy-dual ]; then
        continue
    fi
    for encoding in dual null_space normal; do
        run "$name.ep-$encoding" solve "$file" --method ep --encoding "$encoding" \
            --seed 11 --max-generations 150
    done
done

# Quality measures through `score`: the generated grasps as one array, each measure.
python3 - "$inputs" <<'PY'
import json, glob, os, sys
inputs = sys.argv[1]
problems = [json.load(open(p)) for p in sorted(glob.glob(os.path.join(inputs, "gen-*.json")))]
json.dump(problems, open(os.path.join(inputs, "score-generated.candidates"), "w"))
json.dump([{"force": [0, 0, -1]}, {"force": [0.5, 0, -1], "torque": [0, 0.1, 0]},
           {"force": [0, 0, 2], "point": [0.1, 0, 0]}],
          open(os.path.join(inputs, "score-loads.loads"), "w"))
PY
measures=force_closure,load_margin,friction_margin,worst_case
sorted_run() { # NAME ARGS...: like run, the result lines sorted (they come as each finishes)
    local name=$1
    run "$@"
    sort "$out/$name.stdout" -o "$out/$name.stdout"
}
sorted_run score-generated score "$inputs/score-generated.candidates" --jobs 1 \
    --measures "$measures" --loads "$inputs/score-loads.loads" --forces
sorted_run score-generated-pyramid score "$inputs/score-generated.candidates" --jobs 1 \
    --measures "$measures" --loads "$inputs/score-loads.loads" --friction-model pyramid:5
# (One job: with two, which candidates share a worker's family of warm solvers depends
# on timing, and a warm start moves a search's figures within its tolerance.)
sorted_run score-generated-normal score "$inputs/score-generated.candidates" --jobs 1 \
    --measures "$measures" --loads "$inputs/score-loads.loads" --objective normal
for file in "$inputs"/batch-*.json; do
    [ -e "$file" ] || continue
    sorted_run "$(basename "$file" .json)" score "$file" --jobs 1 --forces
done

echo "$(ls "$out" | wc -l) output files in $out" >&2
