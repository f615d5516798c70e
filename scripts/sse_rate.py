#!/usr/bin/env python3
"""The event rate one SSE stream sustains: starts an online job, lets curl (fast, in C)
read its stream into a file for a few seconds, then counts. Prints generations produced,
progress events received and events skipped (lagged) per second.
Usage: sse_rate.py BASE_URL PROBLEM.json SECONDS"""
import json
import subprocess
import sys
import tempfile
import urllib.request

base, problem_path, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])


def call(method, path, body=None):
    data = json.dumps(body).encode() if body is not None else None
    request = urllib.request.Request(base + path, data=data, method=method,
                                     headers={"content-type": "application/json"})
    with urllib.request.urlopen(request) as response:
        return json.load(response)


problem = json.load(open(problem_path))
job = call("POST", "/v1/jobs", {"problem": problem, "solver": {"method": "ep"}, "online": True})
with tempfile.TemporaryFile() as out:
    subprocess.run(["curl", "-sN", "--max-time", str(seconds), f"{base}/v1/jobs/{job['id']}/events"],
                   stdout=out, check=False)
    call("DELETE", f"/v1/jobs/{job['id']}")
    out.seek(0)
    lines = out.read().decode(errors="replace").splitlines()

progress, skipped, generations, event, ended = 0, 0, [], None, None
for line in lines:
    if line.startswith("event: "):
        event = line[7:]
    elif line.startswith("data: ") and event:
        try:
            data = json.loads(line[6:])
        except json.JSONDecodeError:
            continue  # the last event, cut by --max-time
        if event == "progress":
            progress += 1
            generations.append(data["generation"])
        elif event == "lagged":
            skipped += data["skipped"]
        elif event in ("done", "converged"):
            ended = event
if ended:
    print(f"note: the job stopped evolving ({ended}) within the window; rates are over {seconds}s")
produced = (generations[-1] - generations[0]) if len(generations) > 1 else 0
print("| generations/s produced | progress events/s received | events/s skipped (lagged) | share received |")
print("| ---: | ---: | ---: | ---: |")
share = progress / max(progress + skipped, 1)
print(f"| {produced / seconds:,.0f} | {progress / seconds:,.0f} | {skipped / seconds:,.0f} | {share:.1%} |")
