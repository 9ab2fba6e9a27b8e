"""Start-up time of the command line: `dspstudio --help`, `products`, `parts` and `show -p demo`.

Run: .venv/bin/python benchmarks/bench_cli.py [--repeat 5] [--before /path/to/old/checkout]

Each figure is the median wall time of `--repeat` fresh processes (the real entry point,
`dspstudio.cli:main`, as the `dspstudio` script runs it), with a temporary projects folder
holding the built-in demo (made with `dspstudio demo --no-robot`, a short search). "import
dspstudio.cli" is the median of `python -X importtime`'s own figure for the package, and
"python -c pass" the interpreter's start alone. With --before, the same figures for another
checkout (e.g. a `git worktree` of an earlier commit, with this .venv: its package goes first on
PYTHONPATH), the runs of the two alternating so that a change in the machine's load falls on
both.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAIN = "import sys; sys.argv[0] = 'dspstudio'; from dspstudio.cli import main; main()"


def run(root: Path, args: list[str], cwd: Path, python: list[str] | None = None) -> float:
    """Wall seconds of one fresh process running `dspstudio ARGS` from checkout `root`."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    env.pop("DSP_PROJECTS", None)
    start = time.perf_counter()
    done = subprocess.run([sys.executable, *(python or ["-c", MAIN, *args])], cwd=cwd, env=env,
                          capture_output=True, text=True)  # fmt: skip
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{args} from {root} exited {done.returncode}:\n{done.stderr[-2000:]}")
    return seconds


def import_seconds(root: Path, cwd: Path) -> float:
    """`python -X importtime`'s cumulative seconds for `import dspstudio.cli`."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    done = subprocess.run([sys.executable, "-X", "importtime", "-c", "import dspstudio.cli"],
                          cwd=cwd, env=env, capture_output=True, text=True, check=True)
    line = [x for x in done.stderr.splitlines() if re.search(r"\|\s*dspstudio\.cli$", x)][-1]
    return int(line.split("|")[1]) / 1e6


def which_package(root: Path, cwd: Path) -> str:
    env = {**os.environ, "PYTHONPATH": str(root)}
    done = subprocess.run([sys.executable, "-c", "import dspstudio; print(dspstudio.__file__)"],
                          cwd=cwd, env=env, capture_output=True, text=True, check=True)
    return done.stdout.strip()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--before", type=Path, help="another checkout to time alongside")
    args = parser.parse_args()
    checkouts = {"now": ROOT} | ({"before": args.before.resolve()} if args.before else {})
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        folders = {}
        for label, root in checkouts.items():
            package = which_package(root, tmp)
            assert package.startswith(str(root)), f"{label}: {package} is not under {root}"
            folders[label] = tmp / label
            folders[label].mkdir()
            run(root, ["demo", "--generations", "5", "--iterations", "1", "--no-robot",
                       "--projects", str(folders[label])], tmp)  # fmt: skip
        cases = {
            "python -c pass": lambda root, f: run(root, [], tmp, ["-c", "pass"]),
            "import dspstudio.cli (importtime)": lambda root, f: import_seconds(root, tmp),
            "dspstudio --help": lambda root, f: run(root, ["--help"], tmp),
            "dspstudio products": lambda root, f: run(root, ["products", "--projects", f], tmp),
            "dspstudio parts -p demo": lambda root, f: run(
                root, ["parts", "-p", "demo", "--projects", f], tmp),
            "dspstudio show -p demo": lambda root, f: run(
                root, ["show", "-p", "demo", "--projects", f], tmp),
        }
        print(f"median of {args.repeat} fresh processes, seconds (load average "
              f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs)")
        print(f"{'':36}" + "".join(f"{label:>10}" for label in checkouts))
        for name, case in cases.items():
            times = {label: [] for label in checkouts}
            for _ in range(args.repeat):
                for label, root in checkouts.items():
                    times[label].append(case(root, str(folders[label])))
            print(f"{name:36}" + "".join(f"{statistics.median(t):10.3f}"
                                         for t in times.values()))


if __name__ == "__main__":
    main()
