"""The README's walkthrough, run against a release binary and compared with what the
README shows (scripts/readme-test.sh runs it; CI runs that).

    python scripts/readme_test.py BINARY [FILE.md ...]      # default README.md

Which blocks run: a fenced block right after the HTML comment `<!-- readme-test -->`
(invisible on GitHub). A ```console block holds commands, each after `$ ` (a line that
ends with `|` or `\\` continues on the next), and after each command the output it
shows. A ```python block is run as a script, and the ```text block after the comment
`<!-- readme-test: output -->` that follows it is its output. Blocks run in the order of
the file, the commands in one bash session (a variable set in one block is there in the
next), from a scratch directory that holds `examples/` (files the walkthrough writes land
there); `grasp-force` is the binary under test, `cargo run --release --` runs it too.
Then docs/configuration.md is checked to describe every flag `grasp-force serve --help`
lists.

The test starts its own server (the binary's `serve` on a free loopback port, node id
`readme`) and stands it in for `localhost:8080` / `127.0.0.1:8080` in commands, code and
outputs; a command that starts a server itself (`grasp-force serve`, `cargo run
--release -- serve`) is shown, not run.

How outputs compare, line by line:
- numbers with a fraction or an exponent to a relative tolerance of 1e-6 (the README's
  figures are rounded or from a solver whose last digits may move); integers exactly;
- a job id (`{node id}.{16 hex digits}`, a node id with a letter) matches any job id;
- `…` matches any text within a line, and a line that is only `…` any number of lines
  (elapsed times, whatever is timing-dependent, is shown as `…`);
- everything else exactly, trailing spaces aside.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MARK = "<!-- readme-test -->"
OUTPUT_MARK = "<!-- readme-test: output -->"
TOLERANCE = 1e-6
COMMAND_TIMEOUT = 600
NUMBER = re.compile(r"-?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")
# A job id: a node id (here one with a letter, so that a number with 16 digits after its
# point is not taken for one), a `.` and 16 hex digits.
JOB_ID = re.compile(r"\b(?=[a-z0-9-]*[a-z-])[a-z0-9](?:[a-z0-9-]{0,61}[a-z0-9])?\.[0-9a-f]{16}\b")
SERVES = re.compile(r"^(?:grasp-force|cargo run --release --) serve\b")
ANY = "…"


@dataclass
class Step:
    kind: str  # "console" or "python"
    where: str  # file:line of its block
    code: str
    expected: list[str] = field(default_factory=list)


def steps_of(path: Path) -> list[Step]:
    lines = path.read_text().splitlines()
    steps: list[Step] = []
    i = 0
    while i < len(lines):
        if lines[i].strip() != MARK:
            i += 1
            continue
        fence = lines[i + 1]
        language = fence.strip("`").strip()
        body, i = block(lines, i + 1)
        where = f"{path.name}:{i - len(body)}"
        if language == "console":
            steps.extend(console_steps(body, where))
        elif language == "python":
            # Its output: the next marked ```text block.
            j = i
            while j < len(lines) and lines[j].strip() != OUTPUT_MARK:
                if lines[j].strip() == MARK:
                    sys.exit(f"{where}: a python block without its `{OUTPUT_MARK}` block")
                j += 1
            if j == len(lines):
                sys.exit(f"{where}: a python block without its `{OUTPUT_MARK}` block")
            expected, i = block(lines, j + 1)
            steps.append(Step("python", where, "\n".join(body) + "\n", expected))
        else:
            sys.exit(f"{where}: a marked block must be console or python, not {fence!r}")
    return steps


def block(lines: list[str], fence_at: int) -> tuple[list[str], int]:
    """The lines of the fenced block whose opening fence is at `fence_at`, and the index
    after its closing fence."""
    if not lines[fence_at].startswith("```"):
        sys.exit(f"line {fence_at + 1}: a readme-test mark must be followed by a fenced block")
    end = fence_at + 1
    while not lines[end].startswith("```"):
        end += 1
    return lines[fence_at + 1 : end], end + 1


def console_steps(body: list[str], where: str) -> list[Step]:
    steps: list[Step] = []
    i = 0
    while i < len(body):
        if not body[i].startswith("$ "):
            sys.exit(f"{where}: output before any command: {body[i]!r}")
        command = [body[i][2:]]
        while command[-1].rstrip().endswith(("|", "\\")) and i + 1 < len(body):
            i += 1
            command.append(body[i])
        i += 1
        expected = []
        while i < len(body) and not body[i].startswith("$ "):
            expected.append(body[i])
            i += 1
        steps.append(Step("console", where, "\n".join(command), expected))
    return steps


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class Shell:
    """One bash session; each command's stdout and stderr together, up to a marker."""

    def __init__(self, cwd: Path, env: dict[str, str]) -> None:
        self.process = subprocess.Popen(
            ["bash", "--noprofile", "--norc"], cwd=cwd, env=env, text=True,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        )
        self.marker = f"__readme_test_{os.getpid()}__"

    def run(self, command: str) -> tuple[list[str], int]:
        assert self.process.stdin and self.process.stdout
        # A command's own stdin is empty, not the rest of the script.
        self.process.stdin.write(f"{{\n{command}\n}} </dev/null\necho; echo {self.marker} $?\n")
        self.process.stdin.flush()
        out: list[str] = []
        deadline = time.monotonic() + COMMAND_TIMEOUT
        while True:
            line = self.process.stdout.readline()
            if not line:
                sys.exit("the shell ended")
            if line.startswith(self.marker):
                status = int(line.split()[1])
                break
            out.append(line.rstrip("\n"))
            if time.monotonic() > deadline:
                sys.exit(f"`{command}` ran longer than {COMMAND_TIMEOUT} s")
        # The `echo` before the marker ends an output that did not end its last line.
        if out and out[-1] == "":
            out.pop()
        return out, status

    def close(self) -> None:
        self.process.kill()
        self.process.wait()


def same_line(expected: str, actual: str) -> bool:
    expected, actual = JOB_ID.sub("<id>", expected.rstrip()), JOB_ID.sub("<id>", actual.rstrip())
    # The skeleton around the numbers, `…` as any text; then the numbers one by one.
    pattern = ""
    numbers_wanted: list[str] = []
    for piece in re.split(f"({re.escape(ANY)}|{NUMBER.pattern})", expected):
        if piece == ANY:
            pattern += ".*?"
        elif piece and NUMBER.fullmatch(piece):
            pattern += f"({NUMBER.pattern})"
            numbers_wanted.append(piece)
        else:
            pattern += re.escape(piece)
    match = re.fullmatch(pattern, actual)
    if not match:
        return False
    return all(same_number(want, got) for want, got in zip(numbers_wanted, match.groups()))


def same_number(want: str, got: str) -> bool:
    if re.fullmatch(r"-?\d+", want):
        return want == got
    a, b = float(want), float(got)
    return abs(a - b) <= TOLERANCE * max(abs(a), abs(b)) or a == b


def same_lines(expected: list[str], actual: list[str]) -> bool:
    """Line by line; an expected line that is only `…` takes any number of lines."""
    if not expected:
        return not actual
    if expected[0].strip() == ANY:
        return any(same_lines(expected[1:], actual[k:]) for k in range(len(actual) + 1))
    return bool(actual) and same_line(expected[0], actual[0]) and same_lines(expected[1:], actual[1:])


def main(binary: Path, files: list[Path]) -> None:
    steps = [step for path in files for step in steps_of(path)]
    if not steps:
        sys.exit("no readme-test blocks found")
    port = free_port()
    local = f"localhost:{port}"

    def here(text: str) -> str:
        return text.replace("localhost:8080", local).replace("127.0.0.1:8080", f"127.0.0.1:{port}")

    def shown(text: str) -> str:
        return text.replace(local, "localhost:8080").replace(f"127.0.0.1:{port}", "127.0.0.1:8080")

    scratch = Path(tempfile.mkdtemp(prefix="readme-test-"))
    bin_dir = scratch / "bin"
    bin_dir.mkdir()
    (bin_dir / "grasp-force").symlink_to(binary)
    (scratch / "examples").symlink_to(ROOT / "examples")
    (scratch / "clients").symlink_to(ROOT / "clients")
    env = dict(os.environ, PATH=f"{bin_dir}:{os.environ['PATH']}", LC_ALL="C.UTF-8")
    env.pop("GRASP_FORCE_TOKEN", None)
    server = subprocess.Popen(
        [str(binary), "serve", "--addr", f"127.0.0.1:{port}", "--node-id", "readme"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    shell = Shell(scratch, env)
    failures = 0
    try:
        wait_ready(port, server)
        # `cargo run --release --` is the binary under test.
        shell.run("cargo() { if [ \"$1 $2 $3\" = 'run --release --' ]; then shift 3; grasp-force \"$@\"; "
                  "else command cargo \"$@\"; fi; }")
        for number, step in enumerate(steps, 1):
            if step.kind == "console" and SERVES.match(step.code):
                print(f"[{number}/{len(steps)}] {step.where}: shown, not run: {step.code}")
                continue
            if step.kind == "console":
                out, status = shell.run(here(step.code))
            else:
                script = scratch / f"step{number}.py"
                script.write_text(here(step.code))
                done = subprocess.run([sys.executable, str(script)], cwd=scratch, env=env,
                                      capture_output=True, text=True, timeout=COMMAND_TIMEOUT)
                out, status = (done.stdout + done.stderr).splitlines(), done.returncode
            out = [shown(line) for line in out]
            ok = same_lines(step.expected, out)
            first = step.code.splitlines()[0]
            print(f"[{number}/{len(steps)}] {step.where}: {'ok' if ok else 'DIFFERS'}: {first}")
            if not ok:
                failures += 1
                print(f"  exit status {status}; the README shows:")
                print("".join(f"    | {line}\n" for line in step.expected), end="")
                print("  the binary gave:")
                print("".join(f"    | {line}\n" for line in out), end="")
    finally:
        shell.close()
        server.send_signal(signal.SIGTERM)
        try:
            server.wait(15)
        except subprocess.TimeoutExpired:
            server.kill()
        shutil.rmtree(scratch, ignore_errors=True)
    if failures:
        sys.exit(f"{failures} of {len(steps)} README steps differ from what the binary gives")
    print(f"all {len(steps)} README steps give what the README shows")
    flags_documented(binary)


def flags_documented(binary: Path) -> None:
    """docs/configuration.md names every flag `grasp-force serve --help` lists."""
    help_text = subprocess.run([str(binary), "serve", "--help"], capture_output=True,
                               text=True, check=True).stdout
    flags = sorted(set(re.findall(r"^\s+(?:-\w, )?(--[a-z][a-z-]*)", help_text, re.M)) - {"--help"})
    reference = (ROOT / "docs" / "configuration.md").read_text()
    missing = [flag for flag in flags if f"`{flag}`" not in reference]
    if missing:
        sys.exit(f"docs/configuration.md does not describe {', '.join(missing)}")
    print(f"docs/configuration.md describes all {len(flags)} flags of `grasp-force serve --help`")


def wait_ready(port: int, server: subprocess.Popen) -> None:
    for _ in range(100):
        if server.poll() is not None:
            sys.exit("the server exited")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/readyz", timeout=1):
                return
        except OSError:
            time.sleep(0.1)
    sys.exit("the server did not become ready")


if __name__ == "__main__":
    main(Path(sys.argv[1]).resolve(), [Path(p) for p in sys.argv[2:]] or [ROOT / "README.md"])
