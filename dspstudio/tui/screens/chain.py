"""Analyze, simulate and plan in a row: what each stage took before, and the time left."""

from __future__ import annotations

from dspstudio.errors import DspError
from dspstudio.store import Store

CHAIN = ("analyze", "simulate", "plan")


def stage_seconds(store: Store | None, kind: str) -> float | None:
    """How long `kind` took last time on this product (stored with its result), or None."""
    if store is None:
        return None
    try:
        if kind == "plan":
            from dspstudio.pipeline.results import plan_runs

            runs = plan_runs(store)
            return runs[-1].seconds if runs else None
        from dspstudio.pipeline.results import MOTION_KIND, RELATIONS_KIND, motion_of, relations_of

        stored = store.load_result(RELATIONS_KIND if kind == "analyze" else MOTION_KIND)
        result = (relations_of if kind == "analyze" else motion_of)(stored)
    except (DspError, KeyError, TypeError, ValueError):
        return None
    if result is None:
        return None
    seconds = result.seconds
    return float(seconds) if seconds is not None else None


def time_left(elapsed: float, fraction: float | None, queued: dict[str, float | None],
              before: float | None = None,
              floor: float = 0.05) -> tuple[float | None, list[str]]:  # fmt: skip
    """Seconds left and the queued stages never timed on this product (left out of the sum).

    The running stage's share still to go comes from its progress fraction once it is past
    `floor`, else from what it took `before` (None: unknown yet); each queued stage adds what
    it took last time.
    """
    if fraction is not None and fraction >= floor:
        running = elapsed * (1 - fraction) / fraction
    elif before is not None:
        running = max(before - elapsed, 0.0)
    else:
        return None, []
    known = [v for v in queued.values() if v is not None]
    return running + sum(known), [k for k, v in queued.items() if v is None]


def chain_line(kind: str, step: int, left: tuple[float | None, list[str]],
               names: dict[str, str]) -> str:  # fmt: skip
    """'all stages 2/3: robot simulation running, about 40 s left ... press c to cancel'."""
    seconds, untimed = left
    eta = f"about {seconds:.0f} s left" if seconds is not None else "time left: estimating"
    if seconds is not None and untimed:
        eta += " + " + ", ".join(names[k] for k in untimed) + " (not timed before)"
    return (f"[b]all stages {step}/{len(CHAIN)}[/]: [b]{names[kind]}[/] running, {eta} ... "
            "press c to cancel")  # fmt: skip
