"""The verifier of exported MCAP: each trajectory re-checked densely against the product's parts
(from its store), the workcell and the arm's limits (the call `dspstudio verify` makes)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from dspstudio.advice import Action, say
from dspstudio.core.export.mcap import joint_state_faults, read_segments
from dspstudio.core.robot.settings import RobotSettings
from dspstudio.core.robot.verify import Segment, verify
from dspstudio.core.robot.workcell import load_workcell
from dspstudio.errors import DspError
from dspstudio.pipeline.readers import load_relations
from dspstudio.store import Store


@dataclass
class Verification:
    """What one verification found: one line per violation, none when every trajectory is
    clear."""

    product: str
    trajectories: int
    workcell: str
    violations: list[str] = field(default_factory=list)

    @property
    def clear(self) -> bool:
        return not self.violations

    def lines(self) -> list[str]:
        if self.clear:
            return [f"all {self.trajectories} trajectories clear"]
        return list(self.violations)


def workcell_of(recorded: str | None, given: str | Path | None) -> str | None:
    """The workcell file to verify with: the one given, else the one the motions were made in
    (recorded in the file; None: the default)."""
    if given is not None:
        return str(given)
    if not recorded:
        return None
    if not Path(recorded).is_file():
        raise DspError(
            say(f"the workcell file {recorded} the motions were made in is not found; put it "
                "back or give one ", Action("verify", options=("--workcell", "FILE"),
                                            verb="with"))
        )
    return recorded


def analysed_parts(store: Store) -> list:
    """The parts the stored analysis covers, in its matrix order: the parts `simulate` placed
    in its collision worlds (and the MCAP's viewer topics show)."""
    ids = [int(i) for i in load_relations(store, allow_stale=True).parts]
    by_id = {p.id: p for p in store.load_assembly().parts}
    return [by_id[i] for i in ids]


def verify_segments(
    store: Store,
    segments: list[Segment],
    workcell: str | Path | None = None,
    settings: RobotSettings | None = None,
) -> list[str]:
    """Violations of segments whose part and removed parts are part ids (as `read_segments`
    gives them), against the store's parts in matrix order placed as `simulate` placed them."""
    parts = analysed_parts(store)
    index = {p.id: k for k, p in enumerate(parts)}
    unknown = sorted({s.part for s in segments if s.part is not None} - set(index))
    if unknown:
        raise DspError(f"the MCAP moves part id {unknown[0]}, which is not among the analysed "
                       f"parts of {store.name}; verify it against the product it was exported "
                       "from (-p PRODUCT)")  # fmt: skip
    scene = [replace(seg, part=None if seg.part is None else index[seg.part],
                     removed={index[i] for i in seg.removed if i in index})
             for seg in segments]  # fmt: skip
    return verify(scene, load_workcell(workcell), parts, settings or RobotSettings())


def verify_file(
    path: str | Path,
    projects: Path | None = None,
    product: str | None = None,
    workcell: str | Path | None = None,
    settings: RobotSettings | None = None,
) -> Verification:
    """Read an exported MCAP back and verify every trajectory in it.

    product  : the store to take the parts from (default: the product named in the file)
    workcell : the workcell file (default: the one the motions were made in, as the file
               records it, else the one shipped with dspstudio)
    """
    segments, named, head = read_segments(path)
    name = product or named
    if not name:
        raise DspError(f"{path} names no product; give it with -p PRODUCT")
    cell = workcell_of(head.get("workcell"), workcell)
    with Store.open(name, projects) as store:
        found = verify_segments(store, segments, cell, settings) + joint_state_faults(path)
        return Verification(store.name, len(segments), cell or "default", found)
