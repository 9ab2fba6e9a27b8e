"""Time from launching `dspstudio tui` to its first screen being ready, and key-press latency.

Run: .venv/bin/python benchmarks/bench_tui.py [--repeat N]

A child process starts the app headless (the same code path as `dspstudio tui`: it imports the
whole CLI first) and prints the monotonic clock when Textual reports the first screen ready
(App.Ready, after the first full render); the parent takes the clock just before it spawns the
child, so the figure includes Python start-up and every import. Target: under 1.5 s. The CPU
seconds of the child are printed too: on a shared, loaded machine they are a steadier figure of
the work than the wall time. "app without CLI" starts the app module alone, to show how much of
the launch is the TUI's own.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 1.5

CHILD = """
import sys, time
if sys.argv[2] == "cli":
    import dspstudio.cli  # every command module, as the `dspstudio tui` entry point imports them
from dspstudio.tui.app import DspApp

class Timed(DspApp):
    def on_ready(self):
        sys.stdout.write(f"READY {time.monotonic()} {time.process_time()} {self.current_mode}\\n")
        sys.stdout.flush()
        self.exit()

Timed(product=sys.argv[1] or None).run(headless=True, size=(120, 40))
"""


def launch_once(product: str, env: dict, via: str = "cli") -> tuple[float, float, str]:
    """(wall seconds to ready, CPU seconds of the child until ready, first screen)."""
    start = time.monotonic()
    out = subprocess.run(
        [sys.executable, "-c", CHILD, product, via],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    for line in out.stdout.splitlines():
        if line.startswith("READY"):
            _, t, cpu, mode = line.split()
            return float(t) - start, float(cpu), mode
    raise RuntimeError(f"the app did not get ready:\n{out.stdout}\n{out.stderr}")


async def key_latency(projects: Path, product: str) -> dict[str, float]:
    """Seconds from a key press until the app is idle again, for label edits and screen keys."""
    from dspstudio.tui.app import DspApp

    app = DspApp(product=product, projects_dir=projects)
    times: dict[str, list[float]] = {}
    async with app.run_test(size=(120, 40)) as pilot:
        await app.workers.wait_for_complete()
        await pilot.pause()
        for key in ["t", "v", "down", "i", "i", "f", "f", "3", "4", "2"] * 3:
            t0 = time.perf_counter()
            await pilot.press(key)
            times.setdefault(key, []).append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    from dspstudio.core.demo import build_demo
    from dspstudio.pipeline.product import import_assembly

    with tempfile.TemporaryDirectory() as tmp:
        projects = Path(tmp) / "projects"
        import_assembly(build_demo(), projects_dir=projects)
        env = {**os.environ, "DSP_PROJECTS": str(projects)}
        print(f"launch to first screen ready, {args.repeat} runs each (target < {TARGET_S} s):")
        cases = (
            ("", "cli", "products list"),
            ("demo", "cli", "-p demo (parts table)"),
            ("demo", "app", "-p demo, app without CLI"),
        )
        for product, via, label in cases:
            runs = [launch_once(product, env, via) for _ in range(args.repeat)]
            seconds = [s for s, _, _ in runs]
            cpu = statistics.median(c for _, c, _ in runs)
            med = statistics.median(seconds)
            verdict = "ok" if med < TARGET_S else "OVER TARGET"
            print(
                f"  {label:26s} median {med:.3f} s  min {min(seconds):.3f}  "
                f"max {max(seconds):.3f}  cpu {cpu:.3f} s  ({runs[0][2]} screen; {verdict}; "
                f"{med / TARGET_S:.2f} of target)"
            )
        latency = asyncio.run(key_latency(projects, "demo"))
        print("key press to idle (median, in-process, includes the store write of label keys):")
        for key, s in latency.items():
            print(f"  {key:6s} {1000 * s:7.1f} ms")
    print(f"load average: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
