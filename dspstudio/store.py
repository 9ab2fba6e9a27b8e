"""The product store: one SQLite file per product, through SQLAlchemy 2.

A store holds one product: its parts (mesh, pose, mass properties, labels and where each label came
from), the results of the analyses (each with the hash of the geometry and labels it was computed
from, so a stale result is detected) and the planning runs. Every write is one transaction: an
operation that fails half way leaves the file as it was. The file is opened in WAL mode with a busy
timeout, so the TUI and a long CLI job can work on it side by side.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from sqlalchemy import (
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Integer,
    LargeBinary,
    String,
    Text,
    create_engine,
    event,
    func,
    select,
)
from sqlalchemy.exc import DatabaseError, OperationalError
from sqlalchemy.orm import DeclarativeBase, Mapped, Session, mapped_column, relationship

from dspstudio.core.assembly import FLAGS, TASKS, Assembly, Labels, Part
from dspstudio.errors import DspError

SCHEMA_VERSION = 1
APPLICATION_ID = 0x44535031  # "DSP1", written in the SQLite header
SUFFIX = ".dsp"
BUSY_TIMEOUT_MS = 30_000
LABEL_KINDS = ("task", *FLAGS, "tool")


def default_projects_dir() -> Path:
    """`$DSP_PROJECTS`, else `projects/` under the working directory."""
    return Path(os.environ.get("DSP_PROJECTS") or "projects")


def _now() -> datetime:
    return datetime.now(UTC)


def pack_arrays(arrays: dict[str, np.ndarray]) -> bytes:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **{k: np.asarray(v) for k, v in arrays.items()})
    return buffer.getvalue()


def unpack_arrays(blob: bytes | None) -> dict[str, np.ndarray]:
    if not blob:
        return {}
    with np.load(io.BytesIO(blob), allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


class Base(DeclarativeBase):
    pass


class SchemaRow(Base):
    __tablename__ = "schema_version"
    version: Mapped[int] = mapped_column(Integer, primary_key=True)
    created: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=_now)


class ProductRow(Base):
    __tablename__ = "product"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    source: Mapped[str] = mapped_column(Text, default="")
    imported: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=_now)
    updated: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=_now)


class PartRow(Base):
    __tablename__ = "parts"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    product_id: Mapped[int] = mapped_column(ForeignKey("product.id"))
    name: Mapped[str] = mapped_column(String(300))
    path: Mapped[str] = mapped_column(Text)
    vertices: Mapped[bytes] = mapped_column(LargeBinary)  # (n, 3) float64, metres
    faces: Mapped[bytes] = mapped_column(LargeBinary)  # (m, 3) int64
    pose: Mapped[str] = mapped_column(Text)  # 4x4 as JSON
    volume: Mapped[float] = mapped_column(Float)
    com: Mapped[str] = mapped_column(Text)  # [x, y, z]
    bbox: Mapped[str] = mapped_column(Text)  # [[min], [max]]
    watertight: Mapped[bool] = mapped_column(Boolean)
    task: Mapped[str] = mapped_column(String(20))
    value: Mapped[bool] = mapped_column(Boolean, default=False)
    base: Mapped[bool] = mapped_column(Boolean, default=False)
    ignore: Mapped[bool] = mapped_column(Boolean, default=False)
    flexible: Mapped[bool] = mapped_column(Boolean, default=False)
    tool: Mapped[str | None] = mapped_column(String(20), nullable=True)
    label_source: Mapped[str] = mapped_column(Text)  # JSON: label kind -> source
    product: Mapped[ProductRow] = relationship()


class ResultRow(Base):
    __tablename__ = "results"
    kind: Mapped[str] = mapped_column(String(50), primary_key=True)
    created: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=_now)
    input_hash: Mapped[str] = mapped_column(String(64))
    meta: Mapped[str] = mapped_column(Text)
    arrays: Mapped[bytes] = mapped_column(LargeBinary)


class RunRow(Base):
    __tablename__ = "runs"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    kind: Mapped[str] = mapped_column(String(50))
    created: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=_now)
    input_hash: Mapped[str] = mapped_column(String(64))
    settings: Mapped[str] = mapped_column(Text)
    summary: Mapped[str] = mapped_column(Text)
    arrays: Mapped[bytes] = mapped_column(LargeBinary)


@dataclass
class Result:
    """A stored analysis result (one per kind, the latest)."""

    kind: str
    arrays: dict[str, np.ndarray]
    meta: dict
    input_hash: str
    created: datetime


@dataclass
class Run:
    """A stored run (many per kind), e.g. one `plan`."""

    id: int
    kind: str
    settings: dict
    summary: dict
    arrays: dict[str, np.ndarray]
    input_hash: str
    created: datetime


def _array_bytes(a: np.ndarray, dtype) -> bytes:
    return np.ascontiguousarray(a, dtype=dtype).tobytes()


def _part_from_row(row: PartRow) -> Part:
    labels = Labels(
        task=row.task,
        value=row.value,
        base=row.base,
        ignore=row.ignore,
        flexible=row.flexible,
        tool=row.tool,
        source=json.loads(row.label_source),
    )
    return Part(
        name=row.name,
        path=row.path,
        vertices=np.frombuffer(row.vertices, dtype=np.float64).reshape(-1, 3).copy(),
        faces=np.frombuffer(row.faces, dtype=np.int64).reshape(-1, 3).copy(),
        pose=np.array(json.loads(row.pose), dtype=np.float64),
        labels=labels,
        id=row.id,
    )


def _row_from_part(part: Part, product_id: int) -> PartRow:
    mesh = part.mesh
    watertight = bool(mesh.is_watertight)
    volume = float(abs(mesh.volume)) if watertight else float(mesh.convex_hull.volume)
    com = mesh.center_mass if watertight else mesh.bounds.mean(axis=0)
    labels = part.labels
    return PartRow(
        product_id=product_id,
        name=part.name,
        path=part.path,
        vertices=_array_bytes(part.vertices, np.float64),
        faces=_array_bytes(part.faces, np.int64),
        pose=json.dumps(np.asarray(part.pose, dtype=float).tolist()),
        volume=volume,
        com=json.dumps([float(x) for x in com]),
        bbox=json.dumps(part.bbox.tolist()),
        watertight=watertight,
        task=labels.task,
        value=labels.value,
        base=labels.base,
        ignore=labels.ignore,
        flexible=labels.flexible,
        tool=labels.tool,
        label_source=json.dumps(labels.source),
    )


def _set_pragmas(dbapi_connection, _record) -> None:
    cursor = dbapi_connection.cursor()
    cursor.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
    cursor.execute("PRAGMA journal_mode = WAL")
    cursor.execute("PRAGMA synchronous = NORMAL")
    cursor.execute("PRAGMA foreign_keys = ON")
    cursor.close()


def _check_is_store(path: Path) -> None:
    """Raise DspError unless `path` is a dspstudio store (never modifies the file)."""
    problem = f"{path} is not a dspstudio store"
    fix = "pass a .dsp file made by `dspstudio import`, or import the product again"
    try:
        with open(path, "rb") as f:
            header = f.read(16)
    except OSError as exc:
        raise DspError(f"cannot read {path}: {exc.strerror}") from None
    if header != b"SQLite format 3\x00":
        raise DspError(f"{problem} (not an SQLite file); {fix}")
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=BUSY_TIMEOUT_MS / 1000)
        try:
            app_id = con.execute("PRAGMA application_id").fetchone()[0]
            tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master")}
        finally:
            con.close()
    except sqlite3.DatabaseError as exc:
        raise DspError(f"{problem} ({exc}); {fix}") from None
    if app_id != APPLICATION_ID or "schema_version" not in tables:
        raise DspError(f"{problem} (an SQLite file of another program); {fix}")


class Store:
    """One product's SQLite file. Open with `Store.open` or create with `Store.create`."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.engine = create_engine(f"sqlite:///{self.path}", future=True)
        event.listen(self.engine, "connect", _set_pragmas)

    # -- opening -------------------------------------------------------------------------------

    @staticmethod
    def path_for(name_or_path: str | Path, projects_dir: Path | str | None = None) -> Path:
        """The file of a product: a path as given if it looks like one, else `<dir>/<name>.dsp`."""
        text = str(name_or_path)
        if text.endswith(SUFFIX) or os.sep in text or "/" in text:
            return Path(text)
        if not text or text.startswith("."):
            raise DspError(f"invalid product name {text!r}; use letters, digits, - and _")
        directory = Path(projects_dir) if projects_dir else default_projects_dir()
        return directory / f"{text}{SUFFIX}"

    @classmethod
    def open(cls, name_or_path: str | Path, projects_dir: Path | str | None = None) -> Store:
        """Open an existing product store; DspError if it is missing or not a store."""
        path = cls.path_for(name_or_path, projects_dir)
        if not path.exists():
            where = path.parent
            known = ", ".join(list_products(where)) or "none"
            raise DspError(
                f"unknown product {str(name_or_path)!r}: no {path} "
                f"(products in {where}: {known}); import it with `dspstudio import FILE`"
            )
        _check_is_store(path)
        store = cls(path)
        store._check_version()
        return store

    @classmethod
    def create(cls, path: Path) -> Store:
        """Create an empty store at `path` (which must not exist)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        store = cls(path)
        with store.engine.begin() as con:
            con.exec_driver_sql(f"PRAGMA application_id = {APPLICATION_ID}")
        Base.metadata.create_all(store.engine)
        with store.session() as s:
            s.add(SchemaRow(version=SCHEMA_VERSION))
        return store

    def _check_version(self) -> None:
        with Session(self.engine) as s:
            version = s.scalar(select(func.max(SchemaRow.version)))
        if version != SCHEMA_VERSION:
            raise DspError(
                f"{self.path} has store schema version {version}, this dspstudio reads "
                f"{SCHEMA_VERSION}; re-import the product with `dspstudio import --force`"
            )

    def close(self) -> None:
        self.engine.dispose()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @contextmanager
    def session(self) -> Iterator[Session]:
        """One transaction: committed on success, rolled back on any exception."""
        try:
            with Session(self.engine) as s, s.begin():
                yield s
        except OperationalError as exc:
            raise DspError(f"cannot write {self.path}: {exc.orig}; is the disk full or the "
                           "file locked by a crashed process?") from None
        except DatabaseError as exc:
            raise DspError(f"{self.path} is damaged ({exc.orig}); re-import the product") from None

    # -- product and parts ----------------------------------------------------------------------

    @property
    def name(self) -> str:
        with Session(self.engine) as s:
            row = s.scalar(select(ProductRow))
            return row.name if row else self.path.stem

    def info(self) -> dict:
        """Name, source, dates and counts, for listings."""
        with Session(self.engine) as s:
            row = s.scalar(select(ProductRow))
            n_parts = s.scalar(select(func.count(PartRow.id))) or 0
            kinds = list(s.scalars(select(ResultRow.kind)))
            n_runs = s.scalar(select(func.count(RunRow.id))) or 0
        return {
            "name": row.name if row else self.path.stem,
            "path": str(self.path),
            "source": row.source if row else "",
            "imported": row.imported.isoformat() if row else None,
            "updated": row.updated.isoformat() if row else None,
            "parts": n_parts,
            "results": sorted(kinds),
            "runs": n_runs,
        }

    def replace_assembly(self, assembly: Assembly, keep_operator_labels: bool = True) -> int:
        """Write `assembly` as this store's product, replacing any earlier one, in one transaction.

        With `keep_operator_labels`, labels the operator set on a part of the same name are kept.
        Old results and runs are dropped (they describe the old geometry). Returns kept edits.
        """
        kept = 0
        with self.session() as s:
            old = {r.name: r for r in s.scalars(select(PartRow))}
            product = s.scalar(select(ProductRow))
            if product is None:
                product = ProductRow(name=assembly.name, source=assembly.source)
                s.add(product)
                s.flush()
            product.name = assembly.name
            product.source = assembly.source
            product.imported = product.updated = _now()
            for r in s.scalars(select(ResultRow)):
                s.delete(r)
            for r in s.scalars(select(RunRow)):
                s.delete(r)
            new_rows = []
            for part in assembly.parts:
                row = _row_from_part(part, product.id)
                previous = old.get(part.name)
                if keep_operator_labels and previous is not None:
                    kept += _copy_operator_labels(previous, row)
                new_rows.append(row)
            for r in old.values():
                s.delete(r)
            s.flush()
            _resolve_bases(new_rows)
            s.add_all(new_rows)
        return kept

    def load_assembly(self) -> Assembly:
        """The product with all its parts (ids set), in store order."""
        with Session(self.engine) as s:
            product = s.scalar(select(ProductRow))
            rows = list(s.scalars(select(PartRow).order_by(PartRow.id)))
            parts = [_part_from_row(r) for r in rows]
        if product is None:
            raise DspError(f"{self.path} holds no product; import one with `dspstudio import`")
        return Assembly(name=product.name, parts=parts, source=product.source)

    def part_table(self) -> list[dict]:
        """Every part's labels and mass properties, without meshes (fast, for listings)."""
        cols = [PartRow.id, PartRow.name, PartRow.path, PartRow.task, PartRow.value,
                PartRow.base, PartRow.ignore, PartRow.flexible, PartRow.tool,
                PartRow.label_source, PartRow.volume, PartRow.com, PartRow.bbox,
                PartRow.watertight]
        with Session(self.engine) as s:
            rows = s.execute(select(*cols).order_by(PartRow.id)).all()
        return [
            {
                "id": r.id,
                "name": r.name,
                "path": r.path,
                "task": r.task,
                "value": r.value,
                "base": r.base,
                "ignore": r.ignore,
                "flexible": r.flexible,
                "tool": r.tool,
                "label_source": json.loads(r.label_source),
                "volume": r.volume,
                "com": json.loads(r.com),
                "bbox": json.loads(r.bbox),
                "watertight": r.watertight,
            }
            for r in rows
        ]

    def set_labels(self, part_ids: list[int], **changes) -> list[dict]:
        """Set labels on parts as operator edits, in one transaction; returns the changed rows.

        `changes` keys: task, value, base, ignore, flexible, tool (None values are skipped,
        except `tool=""` which clears an override). Refuses an unknown task and a second base.
        """
        changes = {k: v for k, v in changes.items() if v is not None}
        unknown = set(changes) - set(LABEL_KINDS)
        if unknown:
            raise DspError(f"unknown label kind(s) {sorted(unknown)}; use {LABEL_KINDS}")
        if "task" in changes and changes["task"] not in TASKS:
            raise DspError(
                f"unknown task label {changes['task']!r}; use one of: {', '.join(TASKS)}"
            )
        if changes.get("base") and len(part_ids) > 1:
            raise DspError("only one part can be base; select a single part for --base")
        with self.session() as s:
            rows = {r.id: r for r in s.scalars(select(PartRow).where(PartRow.id.in_(part_ids)))}
            missing = [i for i in part_ids if i not in rows]
            if missing:
                raise DspError(f"unknown part id(s) {missing}; list parts with `dspstudio parts`")
            if changes.get("base"):
                (target,) = rows.values()
                other = s.scalar(select(PartRow).where(PartRow.base, PartRow.id != target.id))
                if other is not None:
                    raise DspError(
                        f"part {other.id} ({other.name}) is already the base part; only one "
                        f"part can be base: clear it first with `dspstudio label -p "
                        f"{self.name} {other.id} --no-base`"
                    )
            for row in rows.values():
                source = json.loads(row.label_source)
                for key, value in changes.items():
                    if key == "tool":
                        value = value or None
                    setattr(row, key, value)
                    source[key] = "operator"
                row.label_source = json.dumps(source)
            product = s.scalar(select(ProductRow))
            product.updated = _now()
        return [r for r in self.part_table() if r["id"] in rows]

    def assembly_hash(self) -> str:
        """SHA-256 of every part's geometry and labels (not the tool override).

        Results store it; a result whose hash differs from the current one is stale.
        """
        h = hashlib.sha256()
        with Session(self.engine) as s:
            rows = s.execute(
                select(PartRow.id, PartRow.vertices, PartRow.faces, PartRow.task, PartRow.value,
                       PartRow.base, PartRow.ignore, PartRow.flexible).order_by(PartRow.id)
            ).all()
        for r in rows:
            h.update(str(r.id).encode())
            h.update(r.vertices)
            h.update(r.faces)
            h.update(f"{r.task}|{r.value}|{r.base}|{r.ignore}|{r.flexible}".encode())
        return h.hexdigest()

    # -- results and runs -------------------------------------------------------------------------

    def save_result(
        self, kind: str, arrays: dict[str, np.ndarray], meta: dict, input_hash: str
    ) -> None:
        """Store the result of an analysis, replacing the previous one of that kind."""
        blob = pack_arrays(arrays)
        with self.session() as s:
            row = s.get(ResultRow, kind)
            if row is None:
                row = ResultRow(kind=kind)
                s.add(row)
            row.created = _now()
            row.input_hash = input_hash
            row.meta = json.dumps(meta)
            row.arrays = blob

    def load_result(self, kind: str) -> Result | None:
        with Session(self.engine) as s:
            row = s.get(ResultRow, kind)
            if row is None:
                return None
            return Result(kind, unpack_arrays(row.arrays), json.loads(row.meta), row.input_hash,
                          row.created)

    def delete_result(self, kind: str) -> None:
        with self.session() as s:
            row = s.get(ResultRow, kind)
            if row is not None:
                s.delete(row)

    def is_stale(self, result: Result | Run) -> bool:
        """True when the geometry or labels changed since `result` was computed."""
        return result.input_hash != self.assembly_hash()

    def save_run(
        self,
        kind: str,
        settings: dict,
        summary: dict,
        arrays: dict[str, np.ndarray],
        input_hash: str,
    ) -> int:
        """Store a run and return its id."""
        row = RunRow(kind=kind, settings=json.dumps(settings), summary=json.dumps(summary),
                     arrays=pack_arrays(arrays), input_hash=input_hash, created=_now())
        with self.session() as s:
            s.add(row)
            s.flush()
            return row.id

    def list_runs(self, kind: str | None = None) -> list[Run]:
        """Runs, oldest first, without their arrays."""
        query = select(RunRow.id, RunRow.kind, RunRow.settings, RunRow.summary, RunRow.input_hash,
                       RunRow.created).order_by(RunRow.id)
        if kind is not None:
            query = query.where(RunRow.kind == kind)
        with Session(self.engine) as s:
            rows = s.execute(query).all()
        return [Run(r.id, r.kind, json.loads(r.settings), json.loads(r.summary), {},
                    r.input_hash, r.created) for r in rows]

    def load_run(self, run_id: int | None = None, kind: str | None = None) -> Run:
        """A run by id, or the latest run (of `kind`) when `run_id` is None."""
        with Session(self.engine) as s:
            if run_id is None:
                query = select(RunRow).order_by(RunRow.id.desc())
                if kind is not None:
                    query = query.where(RunRow.kind == kind)
                row = s.scalars(query).first()
                if row is None:
                    raise DspError(f"{self.name} has no {kind or ''} runs yet; run "
                                   f"`dspstudio plan -p {self.name}` first")
            else:
                row = s.get(RunRow, run_id)
                if row is None:
                    raise DspError(f"unknown run {run_id}; list runs with "
                                   f"`dspstudio runs -p {self.name}`")
            return Run(row.id, row.kind, json.loads(row.settings), json.loads(row.summary),
                       unpack_arrays(row.arrays), row.input_hash, row.created)


def _copy_operator_labels(previous: PartRow, row: PartRow) -> int:
    """Copy the operator's label edits of `previous` onto `row`; returns how many were copied."""
    old_source = json.loads(previous.label_source)
    source = json.loads(row.label_source)
    copied = 0
    for key in LABEL_KINDS:
        if old_source.get(key) == "operator":
            setattr(row, key, getattr(previous, key))
            source[key] = "operator"
            copied += 1
    row.label_source = json.dumps(source)
    return copied


def _resolve_bases(rows: list[PartRow]) -> None:
    """At most one base: an operator's base wins over one read from a name; first one kept."""
    bases = [r for r in rows if r.base]
    if len(bases) <= 1:
        return
    bases.sort(key=lambda r: json.loads(r.label_source).get("base") != "operator")
    for r in bases[1:]:
        r.base = False
        source = json.loads(r.label_source)
        source["base"] = "default"
        r.label_source = json.dumps(source)


def list_products(projects_dir: Path | str | None = None) -> list[str]:
    """Names of the product stores in a projects folder."""
    directory = Path(projects_dir) if projects_dir else default_projects_dir()
    if not directory.is_dir():
        return []
    return sorted(p.stem for p in directory.glob(f"*{SUFFIX}") if p.is_file())
