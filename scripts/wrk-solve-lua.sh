#!/usr/bin/env bash
# Writes DIR/body.json (`paper-ex1-iso`, exact: the request the HTTP benches measure)
# and DIR/post.lua (a wrk script that POSTs it), for scripts/bench-*.sh.
#   scripts/wrk-solve-lua.sh DIR
set -euo pipefail
[ $# = 1 ] || { echo "usage: $0 DIR" >&2; exit 2; }
dir=$1
examples="$(dirname "$0")/../examples"
python3 -c 'import json,sys; print(json.dumps({"problem": json.load(open(sys.argv[1])), "solver": {"method": "exact"}}))' \
  "$examples/paper-ex1-iso.json" > "$dir/body.json"
cat > "$dir/post.lua" <<LUA
wrk.method = "POST"
wrk.headers["Content-Type"] = "application/json"
local file = io.open("$dir/body.json", "r")
wrk.body = file:read("*a")
file:close()
LUA
