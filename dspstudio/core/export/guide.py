"""The human-worker guide: one illustrated section per removal step, as HTML or Markdown."""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from functools import cache
from pathlib import Path
from string import Template

import numpy as np

from dspstudio.core.assembly import Assembly, Labels
from dspstudio.core.export.render import (
    RenderSettings,
    build_scene,
    png_bytes,
    render_step,
    render_view,
)
from dspstudio.core.plan import Plan, PlanStep, plan_time_text, tool_change_text
from dspstudio.progress import Progress, null_progress

OBJECTIVE_LABELS = {
    "difficulty": "Difficulty",
    "efficiency": "Efficiency",
    "prioritization": "Prioritisation",
    "allocability": "Allocability",
}
DIRECTION_WORDS = {
    "+z": "straight up (+z)",
    "-z": "straight down (-z)",
    "+x": "sideways along +x",
    "-x": "sideways along -x",
    "+y": "sideways along +y",
    "-y": "sideways along -y",
}


@dataclass(frozen=True)
class GuideSettings:
    """Defaults of the guide: its pictures, title and page layout."""

    render: RenderSettings = field(default_factory=RenderSettings)
    title: str = "Disassembly guide"
    page_margin_mm: int = 14
    # printed width of a step picture on A4; the text goes beside it, so 2 to 4 steps fit a page
    image_width_mm: int = 82
    step_text_mm: int = 30  # printed height of a step's heading and caption, picture aside
    touch_gap: float = 5e-4  # metres: an ignored part within this of a part sits on it


@dataclass
class GuideStep:
    """Everything one section of the guide shows (plain data, no pictures).

    remaining : ids of the parts still in the product after this step
    context   : ids of ignored parts still shown (they sit on a part that is still there)
    from_below, ringed : how its picture was taken (set by `step_pictures`)
    """

    number: int
    part: int
    name: str
    agent: str
    tool: str
    tool_text: str
    direction: str | None
    labels: Labels
    remaining: list[int]
    context: list[int]
    notes: list[str]
    robot: dict
    from_below: bool = False
    ringed: bool = False
    tool_change: dict | None = None  # the change at the rack before this step (`show`'s)


def tool_text(tool: str | None) -> str:
    """Words for a tool id: "E4: M3 hex wrench (2.5 mm key)", "by hand"."""
    from dspstudio.core.robot.tools import DEFAULT_TOOLS, HUMAN

    if tool is None or tool == HUMAN:
        return "by hand"
    known = DEFAULT_TOOLS.get(tool)
    return f"{tool}: {known.description}" if known else str(tool)


def step_notes(step: PlanStep, labels: Labels, last: bool) -> list[str]:
    """Instructions for one step, from who does it and what the part's labels say."""
    name = step.name
    direction = step.direction
    notes = []
    if last:
        notes.append(
            f"Base part: {name} stayed clamped in the jig; unclamp it by hand and lift it out. "
            "The product is now apart."
        )
    elif step.agent == "human":
        how = DIRECTION_WORDS.get(direction, f"along {direction}") if direction else None
        if labels.task in ("screw", "bolt"):
            notes.append(f"Manual step: unscrew {name} and lift it out {how or 'by hand'}.")
        elif labels.task == "nut":
            notes.append(f"Manual step: unscrew the nut {name} and take it off {how or 'by hand'}.")
        elif how:
            notes.append(f"Manual step: take {name} out by hand, pulling it {how}.")
        else:
            notes.append(f"Manual step: take {name} out by hand.")
        if step.why_human:
            notes.append(f"Why by hand: {step.why_human}.")
    else:
        notes.append(
            f"Robot step: the robot removes {name} with {tool_text(step.tool)}; "
            "keep hands out of the workcell until it has finished."
        )
    if labels.flexible:
        notes.append(
            "Flexible part: it needs no straight path out; ease it off (bend it or slip it over "
            "its neighbours) without forcing the parts around it."
        )
    if labels.value:
        notes.append(
            "Value part: it is kept for reuse; handle it with care and put it in the value bin, "
            "not with the scrap."
        )
    if step.agent == "human" and not direction and not labels.flexible and not last:
        notes.append("No straight withdrawal was found for this part; check before pulling.")
    if not step.ok:
        reasons = "; ".join(step.reasons) or "it fails a feasibility check"
        notes.append(f"Warning: this step is not feasible as planned: {reasons}.")
    return notes


def ignored_hosts(assembly: Assembly, gap: float) -> dict[int, list[int]]:
    """Ignored or permanent part id -> ids of the active parts whose bounding boxes it touches
    (within gap).

    An ignored part comes off with the others, a permanent one stays set in its host: the guide
    shows it while a part it touches is still in the product.
    """
    active = assembly.active()
    if not active:
        return {}
    boxes = np.stack([p.bbox for p in active])  # (n, 2, 3)
    out = {}
    for p in assembly.parts:
        if not (p.labels.ignore or p.labels.permanent):
            continue
        box = p.bbox
        touch = np.all((boxes[:, 0] <= box[1] + gap) & (boxes[:, 1] >= box[0] - gap), axis=1)
        out[p.id] = [active[k].id for k in np.flatnonzero(touch)]
    return out


def permanent_notes(assembly: Assembly, hosts: dict[int, list[int]],
                    set_in: dict[str, str] | None = None) -> dict[int, str]:
    """Host part id -> a note naming the permanent parts set in it.

    The host of a permanent part (an insert, a rivet, a glued magnet) is the part `analyze`
    merged it into (`set_in`, by name, followed to a part that is no permanent one itself: a
    sleeve set in a collet set in a frame stays in the frame); without that record, the largest
    active part it touches. It stays set in that part and leaves with it.
    """
    by_id = {p.id: p for p in assembly.parts}
    by_name = {p.name: p for p in assembly.parts}
    set_in = set_in or {}
    held: dict[int, list[str]] = {}
    for pid, touching in hosts.items():
        part = by_id[pid]
        if not part.labels.permanent:
            continue
        name, seen = part.name, set()
        while name in set_in and name not in seen:  # the chain of hosts to a body of its own
            seen.add(name)
            name = set_in[name]
        host_part = by_name.get(name) if name != part.name else None
        if host_part is not None and not host_part.labels.ignore:
            host = host_part.id
        elif touching:
            host = max(touching, key=lambda i: abs(by_id[i].mesh.volume))
        else:
            continue
        held.setdefault(host, []).append(part.name)
    return {
        host: f"Permanent: {', '.join(names)} set in {by_id[host].name} for good; leave in "
        "place, it comes off with its host."
        for host, names in held.items()
    }


def guide_steps(
    assembly: Assembly, plan: Plan, settings: GuideSettings | None = None,
    set_in: dict[str, str] | None = None,
) -> list[GuideStep]:
    """The sections of the guide from a plan (as `show` gives it); `set_in`, each permanent
    part's host by name as `analyze` recorded it (the relations' meta)."""
    settings = settings or GuideSettings()
    labels = {p.id: p.labels for p in assembly.parts}
    hosts = ignored_hosts(assembly, settings.touch_gap)
    held = permanent_notes(assembly, hosts, set_in)
    sequence = plan.sequence
    # a selective plan stops once its targets are free: the parts left stay assembled
    left = plan.left
    out = []
    for t, step in enumerate(plan.steps):
        part = step.part
        present = set(sequence[t:]) | set(left)
        context = [i for i, h in hosts.items() if present.intersection(h)]
        lab = labels.get(part, Labels())
        last = t == len(plan.steps) - 1 and not left
        robot = {k: v for k, v in step.to_json().items() if k in ("contact", "slot", "trajectory")}
        if last:  # the base is not taken out with a tool: the worker unclamps the jig
            step = replace(step, agent="human", tool=None)
            robot = {}
        out.append(
            GuideStep(
                number=t + 1,
                part=part,
                name=step.name,
                agent=step.agent,
                tool=step.tool or "human",
                tool_text=tool_text(step.tool),
                direction=step.direction,
                labels=lab,
                remaining=sequence[t + 1 :] + left,
                context=context,
                notes=step_notes(step, lab, last) + ([held[part]] if part in held else []),
                robot=robot,
                tool_change=None if last else step.tool_change,
            )
        )
    return out


def step_pictures(
    assembly: Assembly,
    steps: list[GuideStep],
    settings: GuideSettings | None = None,
    progress: Progress = null_progress,
) -> list[bytes]:
    """One PNG (file bytes) per step: the remaining parts grey, the part to remove highlighted.

    Each step's `from_below` and `ringed` are set from how its picture was taken.
    """
    settings = settings or GuideSettings()
    scene = build_scene(assembly.parts, settings.render)
    pictures = []
    for k, step in enumerate(steps):
        progress(k, len(steps), f"picture of step {step.number}")
        shown = step.remaining + step.context
        image, view = render_view(scene, shown, step.part, step.direction, settings.render)
        step.from_below, step.ringed = view.from_below, view.ringed
        pictures.append(png_bytes(image))
    progress(len(steps), len(steps), "pictures done")
    return pictures


def overview_picture(assembly: Assembly, settings: GuideSettings | None = None) -> bytes:
    """One PNG of the whole product as it arrives (every part grey, no highlight)."""
    settings = settings or GuideSettings()
    scene = build_scene(assembly.parts, settings.render)
    return png_bytes(render_step(scene, [p.id for p in assembly.parts], None, None,
                                 settings.render))  # fmt: skip


def _robot_lines(robot: dict) -> list[str]:
    """What a worker needs of a robot step's motion: which jig the product is in (numbered from
    1, as the TUI and the workcell's slots S1, S2, ... count them) and how long the robot takes.

    robot: "slot" int (the stored index, from 0), "trajectory" {"times", ...}, as `dspstudio show
    --json` gives them; the contact pose and the waypoints are for the cell (the MCAP, the JSON).
    """
    lines = []
    if robot.get("slot") is not None:
        lines.append(f"Jig {int(robot['slot']) + 1}")
    traj = robot.get("trajectory")
    times = traj.get("times") if isinstance(traj, dict) else None
    if times:
        lines.append(f"Robot motion: {float(times[-1]) - float(times[0]):.1f} s")
    return lines


def caption(step: GuideStep, previous: GuideStep | None) -> str:
    """What the picture of a step shows, and where the camera moved since the previous one."""
    ring = " (small: ringed and magnified in a corner)" if step.ringed else ""
    text = f"Grey: parts that stay. Orange: {step.name}{ring}."
    if step.direction:
        text += " Blue arrow: direction to take it out."
    was_below = previous is not None and previous.from_below
    if step.from_below:
        turn = "" if was_below else "The view switches: "
        text += f" {turn}Seen from below (the camera looks up at the underside)."
    elif was_below:
        text += " The view is from above again."
    return text


def change_line(step: GuideStep) -> str:
    """The line before a step whose tool the robot changes first, e.g. "Tool change E4 -> E2
    at the rack, 9.1 s, before step 3 (the robot leaves E4 in its dock and takes E2).", or "".
    """
    tc = step.tool_change
    if not tc:
        return ""
    text = tool_change_text(tc)
    return (f"{text[0].upper()}{text[1:]}, before step {step.number} (the robot leaves "
            f"{tc['from']} in its dock and takes {tc['to']}).")


def robot_time(plan: Plan) -> str:
    """ "Robot time 20.0 s (tool changes 10.5 s), human time 36.0 s, total 56.0 s" when `show`
    timed the plan (the robot's time only when its steps are simulated)."""
    text = plan_time_text(plan.extra)
    if not text:
        return ""
    text = text.split("; ", 1)[-1]
    return text[0].upper() + text[1:]


def partial_text(plan: Plan) -> str:
    """The line a selective plan's guide opens with: what it frees, what stays assembled."""
    if not plan.partial:
        return ""
    left = plan.left_names
    return (f"Selective plan: it frees {', '.join(plan.target_names)}; "
            f"the other {len(left)} parts stay assembled ({', '.join(left)}).")


def _run_text(plan: Plan) -> str:
    return "-" if plan.run is None else str(plan.run)


def _base_text(plan: Plan, steps: list[GuideStep]) -> str:
    """", then the base unclamped" when the last step is the base's (a full plan)."""
    return ", then the base unclamped" if steps and not plan.partial else ""


def _summary(plan: Plan, steps: list[GuideStep]) -> tuple[int, int, list[tuple[str, str]]]:
    # the base's step (the worker unclamps it) is no removal of either
    steps = steps[:-1] if steps and not plan.partial else steps
    humans = sum(s.agent == "human" for s in steps)
    objectives = [
        (OBJECTIVE_LABELS.get(k, k), f"{float(v):.3f}")
        for k, v in plan.objectives.items()
    ]
    return humans, len(steps) - humans, objectives


GUIDE_TEMPLATE = Path(__file__).parent / "templates" / "guide.html"


@cache
def _page_template() -> Template:
    """The page of the HTML guide: `string.Template` placeholders for the fragments below."""
    return Template(GUIDE_TEMPLATE.read_text(encoding="utf-8"))


def _png_src(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _step_row(s: GuideStep) -> str:
    """The row of a step in the table of steps."""
    esc = html.escape
    return (
        f"<tr><td>{s.number}</td><td>{esc(s.name)}</td>"
        f'<td class="agent {esc(s.agent)}">{esc(s.agent)}</td>'
        f"<td>{esc(s.tool_text)}</td><td>{esc(s.direction or '-')}</td></tr>"
    )


def _step_section(
    s: GuideStep, png: bytes, previous: GuideStep | None, settings: GuideSettings
) -> str:
    """The section of a step: heading with badges, picture with caption, facts and notes."""
    esc = html.escape
    below = '<span class="badge below">view from below</span>' if s.from_below else ""
    flags = [f for f in ("value", "flexible") if getattr(s.labels, f)]
    badges = "".join(f'<span class="badge {f}">{f} part</span>' for f in flags)
    notes = "".join(f"<li>{esc(n)}</li>" for n in s.notes + _robot_lines(s.robot))
    change = f'<p class="change">{esc(change_line(s))}</p>\n' if s.tool_change else ""
    return (
        f'{change}<section class="step {esc(s.agent)}" id="step-{s.number:02d}">\n'
        f'<h2><span class="num">Step {s.number}</span> {esc(s.name)} {badges}{below}</h2>\n'
        f'<figure><img src="{_png_src(png)}" '
        f'alt="Step {s.number}: remove {esc(s.name)}" width="{settings.render.width}" '
        f'height="{settings.render.height}"><figcaption>'
        f"{esc(caption(s, previous))}</figcaption></figure>\n"
        f'<dl><dt>Who</dt><dd class="agent {esc(s.agent)}">{esc(s.agent)}</dd>'
        f"<dt>Tool</dt><dd>{esc(s.tool_text)}</dd>"
        f"<dt>Direction</dt><dd>{esc(DIRECTION_WORDS.get(s.direction, s.direction or '-'))}"
        f"</dd><dt>Task label</dt><dd>{esc(s.labels.task)}</dd></dl>\n"
        f'<ul class="notes">{notes}</ul>\n</section>'
    )


def _warnings(plan: Plan, stale: bool) -> str:
    """The header's paragraphs on a selective, unavailable or stale plan ("" for none)."""
    warning = partial_text(plan)
    if warning:
        warning = f'<p class="meta">{html.escape(warning)}</p>'
    if not plan.available:
        warning = (
            '<p class="warning">This plan is not available (it breaks a feasibility or stability '
            "condition); check each step before following it.</p>"
        )
    if stale:
        warning += (
            '<p class="warning">This plan is stale: the product\'s geometry or labels changed '
            "since it was made.</p>"
        )
    return warning


def _product_figure(
    product: str, overview: bytes | None, count: int, settings: GuideSettings
) -> str:
    """The header's picture of the whole product ("" without an overview)."""
    if overview is None:
        return ""
    esc = html.escape
    return (
        f'<figure class="overview"><img src="{_png_src(overview)}" '
        f'alt="{esc(product)} as it arrives" width="{settings.render.width}" '
        f'height="{settings.render.height}"><figcaption>{esc(product)} as it arrives, '
        f"{count} parts to remove.</figcaption></figure>"
    )


def guide_html(
    product: str,
    plan: Plan,
    steps: list[GuideStep],
    pictures: list[bytes],
    settings: GuideSettings | None = None,
    stale: bool = False,
    overview: bytes | None = None,
) -> str:
    """A self-contained HTML page (pictures embedded as base64 PNG) with an A4 print stylesheet.

    `overview`, when given, is a PNG of the whole product shown above the table of steps.
    The page is templates/guide.html filled with the fragments above.
    """
    settings = settings or GuideSettings()
    esc = html.escape
    humans, robots, objectives = _summary(plan, steps)
    sections = [
        _step_section(s, png, steps[k - 1] if k else None, settings)
        for k, (s, png) in enumerate(zip(steps, pictures))
    ]
    return _page_template().substitute(
        title=esc(f"{settings.title}: {product}"),
        page_margin_mm=settings.page_margin_mm,
        image_width_mm=settings.image_width_mm,
        run=esc(_run_text(plan)),
        count=len(steps),
        humans=humans,
        robots=robots,
        base=esc(_base_text(plan, steps)),
        when=datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        objectives=" &middot; ".join([f"{esc(k)} {v}" for k, v in objectives]
                                     + ([esc(robot_time(plan))] if robot_time(plan) else [])),
        warning=_warnings(plan, stale),
        product_figure=_product_figure(product, overview, len(steps), settings),
        rows="\n".join(_step_row(s) for s in steps),
        sections="\n".join(sections),
    )


def guide_markdown(
    product: str,
    plan: Plan,
    steps: list[GuideStep],
    images: list[str],
    stale: bool = False,
    settings: GuideSettings | None = None,
) -> str:
    """Markdown of the guide; `images` are the picture paths relative to the Markdown file."""
    settings = settings or GuideSettings()
    humans, robots, objectives = _summary(plan, steps)
    lines = [
        f"# {settings.title}: {product}",
        "",
        f"Plan run {_run_text(plan)}, {len(steps)} steps ({humans} by a human, "
        f"{robots} by the robot{_base_text(plan, steps)})."
        + (f" {robot_time(plan)}." if robot_time(plan) else ""),
        "",
    ]
    if objectives:
        lines += [", ".join(f"{k} {v}" for k, v in objectives) + ".", ""]
    if partial_text(plan):
        lines += [_md(partial_text(plan)), ""]
    if not plan.available:
        lines += ["**This plan is not available; check each step before following it.**", ""]
    if stale:
        lines += ["**This plan is stale: the geometry or labels changed since it was made.**", ""]
    lines += ["| Step | Part | Who | Tool | Direction |", "|---|---|---|---|---|"]
    lines += [
        f"| {s.number} | {_md(s.name)} | {s.agent} | {_md(s.tool_text)} | {s.direction or '-'} |"
        for s in steps
    ]
    for k, (s, image) in enumerate(zip(steps, images)):
        flags = [f"{f} part" for f in ("value", "flexible") if getattr(s.labels, f)]
        if s.tool_change:
            lines += ["", f"*{_md(change_line(s))}*"]
        lines += [
            "",
            f"## Step {s.number}: {_md(s.name)}" + (f" ({', '.join(flags)})" if flags else ""),
            "",
            f"![Step {s.number}: remove {_md(s.name)}]({image})",
            "",
            f"*{_md(caption(s, steps[k - 1] if k else None))}*",
            "",
            f"- **Who:** {s.agent}",
            f"- **Tool:** {_md(s.tool_text)}",
            f"- **Direction:** {DIRECTION_WORDS.get(s.direction, s.direction or '-')}",
        ]
        lines += [f"- {_md(n)}" for n in s.notes + _robot_lines(s.robot)]
    return "\n".join(lines) + "\n"


def _md(text: str) -> str:
    """Escape the characters that would break a Markdown table cell or emphasis."""
    return str(text).replace("|", "\\|").replace("_", "\\_").replace("*", "\\*")
