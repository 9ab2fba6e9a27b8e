"""The product store: one SQLite file per product, through SQLAlchemy 2.

A store holds one product: its parts (mesh, pose, mass properties, labels and where each label came
from), the results of the analyses (each with the hash of the geometry and labels it was computed
from, so a stale result is detected) and the planning runs. Every write is one transaction: an
operation that fails half way leaves the file as it was. The file is opened in WAL mode with a busy
timeout, so the TUI and a long CLI job can work on it side by side.
"""

from __future__ import annotations

import errno
import hashlib
import io
import json
import logging
import os
import re
import signal
import sqlite3
import tempfile
import threading
import zipfile
import zlib
from collections.abc import Callable, Iterable, Iterator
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
    delete,
    event,
    func,
    select,
)
from sqlalchemy.dialects.sqlite import insert as sqlite_insert
from sqlalchemy.exc import DatabaseError, OperationalError
from sqlalchemy.orm import DeclarativeBase, Mapped, Session, mapped_column, relationship

from dspstudio.advice import Action, Advice, say
from dspstudio.core.assembly import Assembly, Labels, Part, mass_properties
from dspstudio.core.relations import DIRECTIONS
from dspstudio.core.tasks import FLAGS, TASKS
from dspstudio.errors import DspError

# SQLAlchemy logs what it cannot clean up (a cursor of a query a Ctrl-C cut short, closed after
# its connection) through the logging module, whose last resort prints it as a traceback: the
# errors that matter raise, so its log stays quiet unless an application configures one
logging.getLogger("sqlalchemy").addHandler(logging.NullHandler())

SCHEMA_VERSION = 6  # 2: parts.permanent, 3: overrides, 4: edits (undo and redo),
# 5: revisions (the geometry of each design revision) and runs.revision, 6: geometry_cache
APPLICATION_ID = 0x44535031  # "DSP1", written in the SQLite header
SUFFIX = ".dsp"
BUSY_TIMEOUT_MS = 30_000
LABEL_KINDS = ("task", *FLAGS, "tool")
NAME_RULE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,79}")
NAME_HELP = "1 to 80 ASCII letters, digits, - and _, starting with a letter or digit"


def check_name(name: str) -> str:
    """`name` if it is a valid product name (it becomes a file name), else DspError."""
    if not NAME_RULE.fullmatch(name or ""):
        shown = name if len(name) <= 40 else name[:40] + "..."
        raise DspError(f"invalid product name {shown!r}: use {NAME_HELP}")
    return name


def name_from_file(stem: str) -> str:
    """A valid product name made from a file name: other characters become `-`."""
    name = re.sub(r"[^A-Za-z0-9_-]+", "-", stem).strip("-_")[:80]
    return name or "product"


def default_projects_dir() -> Path:
    """`$DSP_PROJECTS`, else `projects/` under the working directory."""
    return Path(os.environ.get("DSP_PROJECTS") or "projects")


def _now() -> datetime:
    return datetime.now(UTC)


def pack_arrays(arrays: dict[str, np.ndarray]) -> bytes:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **{k: np.asarray(v) for k, v in arrays.items()})
    return buffer.getvalue()



@contextmanager
def sigint_deferred() -> Iterator[None]:
    """Ctrl-C held back while the block runs (in the main thread), then delivered as usual."""
    main = threading.current_thread() is threading.main_thread()
    if main:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        if main:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})

class StoredValueError(Exception):
    """A stored value whose bytes no longer read back: the file is damaged."""


# what a stored value whose bytes flipped raises when it is read (JSON, text, arrays)
UNREADABLE = (json.JSONDecodeError, UnicodeDecodeError, StoredValueError)


def unpack_arrays(blob: bytes | None) -> dict[str, np.ndarray]:
    if not blob:
        return {}
    try:
        with np.load(io.BytesIO(blob), allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        raise StoredValueError(f"stored arrays: {exc}") from None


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
    permanent: Mapped[bool] = mapped_column(Boolean, default=False)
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
    revision: Mapped[int] = mapped_column(Integer, default=1)  # the product revision planned on


class RevisionRow(Base):
    """One design revision of the product: a re-import that changed a part's geometry or pose,
    added or removed a part starts the next. Per part name the geometry hash at that revision,
    so a run of an earlier revision says which parts changed since."""

    __tablename__ = "revisions"
    number: Mapped[int] = mapped_column(Integer, primary_key=True)
    created: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=_now)
    source: Mapped[str] = mapped_column(Text, default="")
    parts: Mapped[str] = mapped_column(Text)  # JSON: part name -> geometry hash


class GeometryCacheRow(Base):
    """What the analysis derived of one body (pipeline.revision), keyed by the hash of what it
    was derived from and of the code's version, so valid across re-imports: the bytes of its
    arrays one after the other, as they are, and their layout (JSON: name, dtype, shape of
    each)."""

    __tablename__ = "geometry_cache"
    key: Mapped[str] = mapped_column(String(64), primary_key=True)
    created: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=_now)
    layout: Mapped[str] = mapped_column(Text)
    arrays: Mapped[bytes] = mapped_column(LargeBinary)


class OverrideRow(Base):
    """An operator's override of one IF entry: PART moving along DIRECTION relative to OTHER is
    free or blocked. Parts are named (ids change on re-import); the geometry hashes say which
    geometry the operator judged, and the override holds only while both are unchanged."""

    __tablename__ = "overrides"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    part: Mapped[str] = mapped_column(String(300))
    other: Mapped[str] = mapped_column(String(300))
    direction: Mapped[str] = mapped_column(String(4))
    free: Mapped[bool] = mapped_column(Boolean)
    reason: Mapped[str] = mapped_column(Text, default="")
    created: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=_now)
    part_geometry: Mapped[str] = mapped_column(String(64))
    other_geometry: Mapped[str] = mapped_column(String(64))


class EditRow(Base):
    """One operator action on labels or overrides, for undo and redo: per part and per override
    entry its state before and after (JSON). Undone rows are the newest ones; a new edit drops
    them (no redo after a new edit)."""

    __tablename__ = "edits"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    created: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=_now)
    what: Mapped[str] = mapped_column(Text, default="")
    changes: Mapped[str] = mapped_column(Text)
    undone: Mapped[bool] = mapped_column(Boolean, default=False)


def _create_sql(table) -> str:
    from sqlalchemy.dialects import sqlite
    from sqlalchemy.schema import CreateTable

    return str(CreateTable(table, if_not_exists=True).compile(dialect=sqlite.dialect())).strip()


# how to bring a store of an older schema version up to this one: version -> SQL statements
MIGRATIONS = {
    1: ["ALTER TABLE parts ADD COLUMN permanent BOOLEAN NOT NULL DEFAULT 0"],
    2: [_create_sql(OverrideRow.__table__)],
    3: [_create_sql(EditRow.__table__)],
    4: [_create_sql(RevisionRow.__table__),  # none yet: the parts as they are are revision 1
        "ALTER TABLE runs ADD COLUMN revision INTEGER NOT NULL DEFAULT 1"],
    # version 5 kept the body geometry as result rows "cache:<key>" (of another layout): the
    # next analysis computes it again
    5: [_create_sql(GeometryCacheRow.__table__), "DELETE FROM results WHERE kind LIKE 'cache:%'"],
}
LABEL_STATE = ("task", "value", "base", "ignore", "flexible", "permanent", "tool", "label_source")
OVERRIDE_STATE = ("free", "reason", "part_geometry", "other_geometry")


@dataclass
class Override:
    """An operator override as listings and the planner read it."""

    id: int
    part: str
    other: str
    direction: str
    free: bool
    reason: str
    created: datetime
    active: bool  # False once either part's geometry changed (or a part is gone)

    def as_dict(self) -> dict:
        return {"id": self.id, "part": self.part, "other": self.other,
                "direction": self.direction, "free": self.free, "reason": self.reason,
                "created": self.created.isoformat(), "active": self.active}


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
    revision: int = 1  # the product revision it was planned on


@dataclass
class RevisionChange:
    """What changed in the parts from one revision to another, by part name."""

    since: int
    now: int
    added: list[str]
    removed: list[str]
    changed: list[str]

    def describe(self) -> str:
        """'revision 1 (the product is now at revision 2): parts changed since: ...'"""
        words = [f"{w} {', '.join(n)}" for w, n in (("changed", self.changed),
                 ("removed", self.removed), ("added", self.added)) if n]  # fmt: skip
        return (f"revision {self.since} (the product is now at revision {self.now}): parts "
                f"changed since: {'; '.join(words) or 'none'}")

    def as_dict(self) -> dict:
        return {"since": self.since, "now": self.now, "added": self.added,
                "removed": self.removed, "changed": self.changed}


def _array_bytes(a: np.ndarray, dtype) -> bytes:
    return np.ascontiguousarray(a, dtype=dtype).tobytes()


def _part_from_row(row: PartRow) -> Part:
    labels = Labels(
        task=row.task,
        value=row.value,
        base=row.base,
        ignore=row.ignore,
        flexible=row.flexible,
        permanent=row.permanent,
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
    volume, com, watertight = mass_properties(part)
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
        permanent=labels.permanent,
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
    """Raise DspError unless `path` is a dspstudio store (never modifies the file).

    The file is read through SQLite only: a plain open() and close() of a database file would
    release every POSIX lock this process holds on it (SQLite's "locks cancelled by close()"
    case), and another process could then checkpoint and delete the WAL under a live connection.
    """
    problem = f"{path} is not a dspstudio store"
    fix = say("pass a .dsp file made by ", Action("import"), ", or import the product again")
    if not os.access(path, os.R_OK):
        raise DspError(f"cannot read {path}: permission denied; check the file's permissions")
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=BUSY_TIMEOUT_MS / 1000)
        try:
            app_id = con.execute("PRAGMA application_id").fetchone()[0]
            tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master")}
        finally:
            con.close()
    except UnicodeDecodeError as exc:  # a name in the schema whose bytes flipped
        raise DspError(damaged_message(path, f"its schema does not read back: {exc}")) from None
    except sqlite3.DatabaseError as exc:
        message = str(exc)
        if "not a database" in message:
            raise DspError(f"{problem} (not an SQLite file); " + fix) from None
        if read_only_place(path):
            raise DspError(read_only_message(path)) from None
        raise DspError(damaged_message(path, message)) from None
    if app_id != APPLICATION_ID or "schema_version" not in tables:
        raise DspError(f"{problem} (an SQLite file of another program); " + fix)


def read_only_message(path: Path, verb: str = "open") -> str:
    """What to say of a store that cannot be written where it is (SQLite writes its -wal and
    -shm files beside it, even to read)."""
    return (f"cannot {verb} {path}: the file or its folder is read-only (SQLite writes its "
            "-wal and -shm files beside it); make it writable or copy the store to a writable "
            "folder")


def read_only_place(path: Path) -> bool:
    """True when the store at `path` cannot be written or its folder takes no new file (the
    -wal/-shm files SQLite writes beside it). Tried, not asked: `os.access` says yes to root
    for an immutable file or folder, and SQLite then reports "unable to open database file" or
    "disk I/O error", which read as damage or as another process holding the file. The store
    itself is never opened here (closing any descriptor of it would drop this process's SQLite
    locks on it): root's try is to set its times to what they are."""
    try:
        if path.exists():
            if not os.access(path, os.W_OK):
                return True
            if getattr(os, "geteuid", lambda: 1)() == 0:
                st = os.stat(path)
                os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))
        fd, probe = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".probe")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        return exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS)
    return False


def damaged_message(path: Path, detail: str, check: bool = False) -> Advice:
    """The message for a store SQLite cannot read, with what to do; the damaged pages where
    SQLite's integrity check names them (asked for a malformed file, or with `check`)."""
    where = integrity_problem(path) if "malformed" in detail or check else None
    if where and where != detail:
        lines = [x for x in where.replace("; ", "\n").splitlines() if "never used" not in x]
        pages = sorted({int(n) for n in re.findall(r"[Pp]age (\d+)", "\n".join(lines))})
        if pages:
            shown = ", ".join(map(str, pages[:8])) + (" ..." if len(pages) > 8 else "")
            detail = f"{detail}, at page {shown}"
    return say(
        f"{path} is damaged ({detail}); nothing was changed. Restore it from a backup, or import "
        "the product again ",
        Action("import", args=("FILE",), options=("--name", path.stem, "--force"), verb="with"),
        " (the damaged file is kept beside the new one as .damaged)",
    )


def integrity_problem(path: Path) -> str | None:
    """None when SQLite's integrity check passes on `path`, else its first complaint."""
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=BUSY_TIMEOUT_MS / 1000)
        try:
            rows = [r[0] for r in con.execute("PRAGMA integrity_check")]
        finally:
            con.close()
    except sqlite3.DatabaseError as exc:
        if read_only_place(path):  # SQLite cannot even read it there: not a damage
            raise DspError(read_only_message(path)) from None
        return str(exc)
    return None if rows == ["ok"] else "; ".join(rows[:3])


class Store:
    """One product's SQLite file. Open with `Store.open` or create with `Store.create`."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.engine = create_engine(f"sqlite:///{self.path}", future=True)
        event.listen(self.engine, "connect", _set_pragmas)
        self._writes = 0  # this store's own commits, which its connections' data_version misses
        self._hashes: dict[str, tuple[tuple, str]] = {}  # kind -> (store state, hash)

    # -- opening -------------------------------------------------------------------------------

    @staticmethod
    def path_for(name_or_path: str | Path, projects_dir: Path | str | None = None) -> Path:
        """The file of a product: a path as given if it looks like one, else `<dir>/<name>.dsp`.

        A name must follow NAME_RULE (it becomes a file name in the projects folder).
        """
        text = str(name_or_path)
        if text.endswith(SUFFIX) or os.sep in text or "/" in text:
            return Path(text)
        check_name(text)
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
                say(f"unknown product {str(name_or_path)!r}: no {path} (products in {where}: "
                    f"{known}); import it ", Action("import", args=("FILE",), verb="with"))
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

    @classmethod
    def create_atomic(cls, path: Path, write: Callable[[Store], None]) -> None:
        """Create a store at `path` whole or not at all: `write` fills a new store in a temporary
        file beside it, which is then hard-linked into place.

        The link never replaces a file made meanwhile (FileExistsError, and nothing is left), and
        a failure or kill half way leaves at most a hidden temporary file that listings ignore.
        """
        path = Path(path)
        temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            with cls.create(temporary) as store:
                write(store)
            _checkpoint(temporary)
            os.link(temporary, path)
        finally:
            for leftover in (temporary, *wal_files(temporary)):
                if leftover.exists():
                    leftover.unlink()

    @staticmethod
    def set_aside(path: Path) -> Path:
        """Move a store nobody can use (a damaged one) and its -wal/-shm to `<name>.damaged[-N]`,
        so nothing is lost; returns where it lies. OSError when it cannot be moved."""
        path = Path(path)
        aside = path.with_name(path.name + ".damaged")
        n = 1
        while aside.exists():
            n += 1
            aside = path.with_name(f"{path.name}.damaged-{n}")
        os.replace(path, aside)
        for wal, wal_aside in zip(wal_files(path), wal_files(aside)):
            if wal.exists():
                os.replace(wal, wal_aside)
        return aside

    def _check_version(self) -> None:
        """Bring an older store up to SCHEMA_VERSION (one transaction), refuse a newer one."""
        with self._reading() as s:
            version = s.scalar(select(func.max(SchemaRow.version)))
        if version == SCHEMA_VERSION:
            return
        if version is None or version > SCHEMA_VERSION or version not in MIGRATIONS:
            raise DspError(
                say(f"{self.path} has store schema version {version}, this dspstudio reads "
                    f"{SCHEMA_VERSION}; use a matching dspstudio, or re-import the product ",
                    Action("import", args=("FILE",), options=("--force",), verb="with"))
            )
        try:
            con = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_MS / 1000, isolation_level=None)
            try:
                con.execute("BEGIN IMMEDIATE")  # the write lock first, then look again
                (current,) = con.execute("SELECT max(version) FROM schema_version").fetchone()
                while current < SCHEMA_VERSION:
                    for statement in MIGRATIONS[current]:
                        con.execute(statement)
                    current += 1
                    con.execute("INSERT INTO schema_version (version, created) VALUES (?, ?)",
                                (current, _now().isoformat(sep=" ")))
                con.execute("COMMIT")
            finally:
                con.close()
        except sqlite3.DatabaseError as exc:
            raise DspError(
                f"cannot upgrade {self.path} from store schema version {version} to "
                f"{SCHEMA_VERSION} ({exc}); the store is unchanged"
            ) from None

    def close(self) -> None:
        # Ctrl-C while SQLite closes its connections would be logged by the pool as a
        # traceback: the signal waits until they are closed, then interrupts as usual
        with sigint_deferred():
            self.engine.dispose()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @contextmanager
    def session(self) -> Iterator[Session]:
        """One transaction: committed on success, rolled back on any exception."""
        try:
            with Session(self.engine) as s:
                transaction = s.begin()
                try:
                    yield s
                except BaseException:
                    transaction.rollback()
                    raise
                # a Ctrl-C between SQLite's commit and the session's after-commit hooks would
                # leave the command unaware that its result is saved: the signal waits for them
                with sigint_deferred():
                    transaction.commit()
        except DatabaseError as exc:
            raise DspError(self._problem(exc, writing=True)) from None
        except UNREADABLE as exc:
            raise DspError(self._unreadable(exc)) from None
        finally:
            self._writes += 1

    def _state(self) -> tuple:
        """What identifies the store's content: unchanged while neither this store nor any other
        connection committed (`PRAGMA data_version` of one connection, and own commits)."""
        with self.engine.connect() as con:
            version = con.exec_driver_sql("PRAGMA data_version").scalar()
            return id(con.connection.dbapi_connection), version, self._writes

    def _memo(self, kind: str, compute: Callable[[], str]) -> str:
        """A hash computed once per store state (the state is read first, so a commit made
        while it is computed only makes the next call compute it again)."""
        state = self._state()
        known = self._hashes.get(kind)
        if known is not None and known[0] == state:
            return known[1]
        value = compute()
        self._hashes[kind] = (state, value)
        return value

    @contextmanager
    def _reading(self) -> Iterator[Session]:
        """A session for reads; SQLite's errors become DspError naming the problem."""
        try:
            with Session(self.engine) as s:
                yield s
        except DatabaseError as exc:
            raise DspError(self._problem(exc, writing=False)) from None
        except UNREADABLE as exc:
            raise DspError(self._unreadable(exc)) from None

    def _unreadable(self, exc: Exception) -> Advice:
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        return damaged_message(self.path, f"a stored value does not read back: {detail}",
                               check=True)

    def _problem(self, exc: DatabaseError, writing: bool) -> str | Advice:
        detail = str(exc.orig)
        verb = "write" if writing else "read"
        if "readonly" in detail or "read-only" in detail or read_only_place(self.path):
            return read_only_message(self.path, verb)
        if "locked" in detail or "busy" in detail:
            return (f"cannot {verb} {self.path}: another process has held it locked for "
                    f"{BUSY_TIMEOUT_MS // 1000} s; wait for it to finish, or stop it")
        if "full" in detail:
            return f"cannot {verb} {self.path}: the disk is full; free some space and try again"
        if "decode to UTF-8" in detail:  # bytes of a text value flipped: the file is damaged
            column = re.search(r"column '([^']+)'", detail)
            what = f"a text value (column {column.group(1)!r})" if column else "a text value"
            return damaged_message(self.path, f"{what} is not text any more: {detail}",
                                   check=True)
        if isinstance(exc, OperationalError) and "malformed" not in detail:
            return f"cannot {verb} {self.path}: {detail}; nothing was changed"
        return damaged_message(self.path, detail)

    # -- product and parts ----------------------------------------------------------------------

    @property
    def name(self) -> str:
        """The name `-p` takes: the file's (a store renamed by hand keeps working)."""
        return self.path.stem

    def info(self) -> dict:
        """Name, source, dates and counts, for listings."""
        with self._reading() as s:
            row = s.scalar(select(ProductRow))
            n_parts = s.scalar(select(func.count(PartRow.id))) or 0
            kinds = list(s.scalars(select(ResultRow.kind)))
            n_runs = s.scalar(select(func.count(RunRow.id))) or 0
        return {
            "name": self.path.stem,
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
        Old results are dropped (they describe the old geometry; the geometry cache, keyed by
        content, stays), except the operator's joint edits (by part name, applied again by the
        next analysis);
        runs stay, each with the revision it was planned on: a re-import that changes a part's
        geometry or pose, adds or removes one starts the next revision. Returns kept edits.
        """
        kept = 0
        with self.session() as s:
            old = {r.name: r for r in s.scalars(select(PartRow))}
            product = s.scalar(select(ProductRow))
            old_source = product.source if product is not None else ""
            if product is None:
                product = ProductRow(name=assembly.name, source=assembly.source)
                s.add(product)
                s.flush()
            product.name = assembly.name
            product.source = assembly.source
            product.imported = product.updated = _now()
            s.execute(delete(ResultRow).where(ResultRow.kind != "joint_edits"))
            new_rows = []
            for part in assembly.parts:
                row = _row_from_part(part, product.id)
                previous = old.get(part.name)
                if keep_operator_labels and previous is not None:
                    kept += _copy_operator_labels(previous, row)
                new_rows.append(row)
            geometry = {row.name: _geometry_hash(row.vertices, row.faces) for row in new_rows}
            if keep_operator_labels:
                _copy_analysis_marks(old, new_rows, geometry)
            self._next_revision(s, old, old_source, geometry, assembly.source)
            for o in s.scalars(select(OverrideRow)):
                if (geometry.get(o.part) != o.part_geometry
                        or geometry.get(o.other) != o.other_geometry):
                    s.delete(o)  # judged on geometry that is no more
            for r in old.values():
                s.delete(r)
            s.flush()
            _resolve_bases(new_rows)
            s.add_all(new_rows)
        return kept

    @staticmethod
    def _next_revision(s: Session, old: dict[str, PartRow], old_source: str,
                       geometry: dict[str, str], source: str) -> None:
        """Record the revision of a (re-)import: the first, or the next when parts changed."""
        latest = s.scalar(select(RevisionRow).order_by(RevisionRow.number.desc()))
        if latest is None and old:  # a store from before revisions were kept: revision 1
            before = {r.name: _geometry_hash(r.vertices, r.faces) for r in old.values()}
            latest = RevisionRow(number=1, source=old_source, parts=json.dumps(before),
                                 created=_now())
            s.add(latest)
        if latest is None:
            s.add(RevisionRow(number=1, source=source, parts=json.dumps(geometry), created=_now()))
        elif json.loads(latest.parts) != geometry:
            s.add(RevisionRow(number=latest.number + 1, source=source,
                              parts=json.dumps(geometry), created=_now()))

    def revision(self) -> int:
        """The product's design revision now (1 until a re-import changes a part)."""
        with self._reading() as s:
            return self._revision(s)

    @staticmethod
    def _revision(s: Session) -> int:
        return int(s.scalar(select(func.max(RevisionRow.number))) or 1)

    def revision_parts(self, number: int) -> dict[str, str] | None:
        """Part name -> geometry hash at revision `number`; None when it is not recorded."""
        with self._reading() as s:
            row = s.get(RevisionRow, number)
            if row is not None:
                return json.loads(row.parts)
            if number == self._revision(s):  # the present one of a store from before revisions
                return self._geometry_by_name(s)
        return None

    def revision_change(self, number: int) -> RevisionChange | None:
        """The parts added, removed and changed from revision `number` to the present one; None
        when `number` is the present revision."""
        now = self.revision()
        if number == now:
            return None
        before = self.revision_parts(number) or {}
        current = self.revision_parts(now) or {}
        return RevisionChange(
            number, now, sorted(set(current) - set(before)), sorted(set(before) - set(current)),
            sorted(k for k in set(before) & set(current) if before[k] != current[k]))

    def load_assembly(self) -> Assembly:
        """The product with all its parts (ids set), in store order."""
        with self._reading() as s:
            product = s.scalar(select(ProductRow))
            rows = list(s.scalars(select(PartRow).order_by(PartRow.id)))
            parts = [_part_from_row(r) for r in rows]
        if product is None:
            raise DspError(say(f"{self.path} holds no product; import one ",
                               Action("import", verb="with")))
        return Assembly(name=product.name, parts=parts, source=product.source)

    def part_table(self) -> list[dict]:
        """Every part's labels and mass properties, without meshes (fast, for listings)."""
        cols = [PartRow.id, PartRow.name, PartRow.path, PartRow.task, PartRow.value,
                PartRow.base, PartRow.ignore, PartRow.flexible, PartRow.permanent, PartRow.tool,
                PartRow.label_source, PartRow.volume, PartRow.com, PartRow.bbox,
                PartRow.watertight]
        with self._reading() as s:  # the rows' JSON read inside: damage is named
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
                    "permanent": r.permanent,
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

        `changes` keys: task, value, base, ignore, flexible, permanent, tool (None values are
        skipped, except `tool=""` which clears an override). Refuses an unknown task and a
        second base.
        """
        with self.session() as s:
            before = self._label_state(s, part_ids)
            changed = self._set_labels(s, part_ids, changes)
            names = list(s.scalars(select(PartRow.name).where(PartRow.id.in_(part_ids))
                                   .order_by(PartRow.id)))  # fmt: skip
            self._record(s, _describe_labels(changes, names), before, {})
        return [r for r in self.part_table() if r["id"] in changed]

    def apply_edits(self, labels: list[tuple[list[int], dict]],
                    overrides: list[tuple[str, str, str, bool, str]]) -> None:
        """Several operator edits in one transaction: all of them land, or none does.

        labels    : (part ids, changes as for `set_labels`) each
        overrides : (part, other, direction, free, reason) each, as for `set_override`
        """
        with self.session() as s:
            before = self._label_state(s, [i for ids, _ in labels for i in ids])
            keys = [(p, o, d) for p, o, d, _, _ in overrides]
            before_o = self._override_state(s, keys)
            for ids, changes in labels:
                self._set_labels(s, ids, changes)
            for part, other, direction, free, reason in overrides:
                self._set_override(s, part, other, direction, free, reason)
            self._record(s, "edits", before, before_o)

    def _set_labels(self, s: Session, part_ids: list[int], changes: dict) -> set[int]:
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
        rows = {r.id: r for r in s.scalars(select(PartRow).where(PartRow.id.in_(part_ids)))}
        missing = [i for i in part_ids if i not in rows]
        if missing:
            raise DspError(say(f"unknown part id(s) {missing}; list parts ",
                               Action("parts", self.name, verb="with")))
        if changes.get("base"):
            (target,) = rows.values()
            other = s.scalar(select(PartRow).where(PartRow.base, PartRow.id != target.id))
            if other is not None:
                raise DspError(
                    say(f"part {other.id} ({other.name}) is already the base part; only one "
                        "part can be base: clear it first ",
                        Action("label", self.name, (str(other.id),), ("--no-base",),
                               verb="with"))
                )
        for row in rows.values():
            source = json.loads(row.label_source)
            for key, value in changes.items():
                if key == "tool":
                    value = value or None
                setattr(row, key, value)
                source[key] = "operator"
                # the rule or pattern that gave the label no longer gives it
                source.get("reasons", {}).pop(key, None)
            if source.get("reasons") == {}:
                source.pop("reasons")
            row.label_source = json.dumps(source)
        product = s.scalar(select(ProductRow))
        product.updated = _now()
        return set(rows)

    def assembly_hash(self) -> str:
        """SHA-256 of every part's geometry and labels (not the tool override).

        Results store it; a result whose hash differs from the current one is stale. Computed
        once per store state: it reads every part's geometry.
        """
        return self._memo("assembly", self._assembly_hash)

    def _assembly_hash(self) -> str:
        h = hashlib.sha256()
        with self._reading() as s:
            rows = s.execute(
                select(PartRow.id, PartRow.vertices, PartRow.faces, PartRow.task, PartRow.value,
                       PartRow.base, PartRow.ignore, PartRow.flexible, PartRow.permanent)
                .order_by(PartRow.id)
            ).all()
        for r in rows:
            h.update(str(r.id).encode())
            h.update(r.vertices)
            h.update(r.faces)
            h.update(f"{r.task}|{r.value}|{r.base}|{r.ignore}|{r.flexible}".encode())
            if r.permanent:  # only when set, so hashes of stores without permanent parts hold
                h.update(b"|permanent")
        return h.hexdigest()

    def plan_hash(self) -> str:
        """The hash a plan depends on: geometry and labels, tool overrides, matrix overrides and
        the operator's joint edits.

        Equal to `assembly_hash()` while there are no overrides, so older runs stay fresh.
        """
        return self._memo("plan", self._plan_hash)

    def _plan_hash(self) -> str:
        base = self.assembly_hash()
        with self._reading() as s:
            tools = s.execute(select(PartRow.id, PartRow.tool).where(PartRow.tool.is_not(None))
                              .order_by(PartRow.id)).all()
        extra = [f"tool|{r.id}|{r.tool}" for r in tools]
        extra += [f"override|{o.part}|{o.other}|{o.direction}|{o.free}"
                  for o in self.list_overrides() if o.active]
        joints = self.load_result("joint_edits")  # the operator's threaded-joint edits
        if joints is not None and joints.meta.get("edits"):
            extra.append("joints|" + json.dumps(joints.meta["edits"], sort_keys=True))
        if not extra:
            return base
        return hashlib.sha256("\n".join([base, *extra]).encode()).hexdigest()

    # -- operator overrides of the matrices -------------------------------------------------------

    def _geometry_by_name(self, s: Session) -> dict[str, str]:
        rows = s.execute(select(PartRow.name, PartRow.vertices, PartRow.faces)).all()
        return {r.name: _geometry_hash(r.vertices, r.faces) for r in rows}

    def set_override(self, part: str, other: str, direction: str, free: bool,
                     reason: str = "") -> Override:
        """Record (or replace) the operator's override of one entry; parts by name."""
        with self.session() as s:
            before = self._override_state(s, [(part, other, direction)])
            row_id = self._set_override(s, part, other, direction, free, reason)
            self._record(s, f"override {part} {direction} {other}", {}, before)
        return next(o for o in self.list_overrides() if o.id == row_id)

    def _set_override(self, s: Session, part: str, other: str, direction: str, free: bool,
                      reason: str) -> int:
        if direction not in DIRECTIONS:
            raise DspError(f"unknown direction {direction!r}; use one of "
                           f"{', '.join(DIRECTIONS)}")
        if part == other:
            raise DspError(f"a part does not block itself; give another part than {part!r}")
        geometry = self._geometry_by_name(s)
        for name in (part, other):
            if name not in geometry:
                raise DspError(say(f"unknown part {name!r} in {self.name}; list parts ",
                                   Action("parts", self.name, verb="with")))
        row = s.scalar(select(OverrideRow).where(
            OverrideRow.part == part, OverrideRow.other == other,
            OverrideRow.direction == direction))
        if row is None:
            row = OverrideRow(part=part, other=other, direction=direction)
            s.add(row)
        row.free, row.reason, row.created = free, reason, _now()
        row.part_geometry, row.other_geometry = geometry[part], geometry[other]
        s.flush()
        return row.id

    def clear_overrides(self, part: str, other: str | None = None,
                        direction: str | None = None) -> int:
        """Delete the overrides of `part` (from `other`, along `direction` when given)."""
        with self.session() as s:
            query = select(OverrideRow).where(OverrideRow.part == part)
            if other is not None:
                query = query.where(OverrideRow.other == other)
            if direction is not None:
                query = query.where(OverrideRow.direction == direction)
            rows = list(s.scalars(query))
            before = self._override_state(s, [(r.part, r.other, r.direction) for r in rows])
            for row in rows:
                s.delete(row)
            if rows:
                s.flush()
                self._record(s, f"clear overrides of {part}", {}, before)
        return len(rows)

    # -- undo and redo of the operator's label and override edits ----------------------------------

    def _label_state(self, s: Session, part_ids) -> dict[int, dict]:
        rows = s.scalars(select(PartRow).where(PartRow.id.in_(list(part_ids))))
        return {r.id: {k: getattr(r, k) for k in LABEL_STATE} for r in rows}

    def _override_state(self, s: Session, keys) -> dict[tuple, dict | None]:
        out = {}
        for part, other, direction in keys:
            row = s.scalar(select(OverrideRow).where(
                OverrideRow.part == part, OverrideRow.other == other,
                OverrideRow.direction == direction))
            out[(part, other, direction)] = (None if row is None else
                                             {k: getattr(row, k) for k in OVERRIDE_STATE})
        return out

    def _record(self, s: Session, what: str, labels: dict, overrides: dict) -> None:
        """One history row: the states before (given) and after (read now) of what changed."""
        s.flush()
        after = self._label_state(s, labels)
        after_o = self._override_state(s, overrides)
        changes = {
            "labels": [[i, labels[i], after[i]] for i in labels if labels[i] != after.get(i)],
            "overrides": [[list(k), overrides[k], after_o[k]] for k in overrides
                          if overrides[k] != after_o[k]],
        }
        if not changes["labels"] and not changes["overrides"]:
            return  # nothing changed: nothing to undo
        for row in s.scalars(select(EditRow).where(EditRow.undone)):
            s.delete(row)  # a new edit ends the redo branch
        s.add(EditRow(what=what, changes=json.dumps(changes), created=_now()))

    def history(self) -> list[dict]:
        """The operator's edits, oldest first: id, what, created, undone."""
        with self._reading() as s:
            rows = s.scalars(select(EditRow).order_by(EditRow.id))
            return [{"id": r.id, "what": r.what, "created": r.created.isoformat(),
                     "undone": r.undone} for r in rows]  # fmt: skip

    def undo(self) -> str | None:
        """Take back the newest edit not undone (one transaction); what it was, None if none."""
        return self._step(undo=True)

    def redo(self) -> str | None:
        """Make the oldest undone edit again (one transaction); what it was, None if none."""
        return self._step(undo=False)

    def _step(self, undo: bool) -> str | None:
        with self.session() as s:
            query = select(EditRow).where(EditRow.undone != undo)
            query = query.order_by(EditRow.id.desc() if undo else EditRow.id)
            row = s.scalars(query).first()
            if row is None:
                return None
            changes = json.loads(row.changes)
            frm, to = (2, 1) if undo else (1, 2)
            parts = {r.id: r for r in s.scalars(select(PartRow).where(
                PartRow.id.in_([c[0] for c in changes["labels"]])))}
            for entry in changes["labels"]:
                part = parts.get(entry[0])
                state = {k: getattr(part, k) for k in LABEL_STATE} if part else None
                if state != entry[frm]:
                    raise DspError(f"part {entry[0]} changed since that edit (a re-import or "
                                   "another edit); nothing undone or redone")
                for k, v in entry[to].items():
                    setattr(part, k, v)
            for key, *states in changes["overrides"]:
                part, other, direction = key
                row_o = s.scalar(select(OverrideRow).where(
                    OverrideRow.part == part, OverrideRow.other == other,
                    OverrideRow.direction == direction))
                now = None if row_o is None else {k: getattr(row_o, k) for k in OVERRIDE_STATE}
                if now != states[frm - 1]:
                    raise DspError(f"the override of {part} {direction} {other} changed since "
                                   "that edit; nothing undone or redone")
                target = states[to - 1]
                if target is None:
                    s.delete(row_o)
                    continue
                if row_o is None:
                    row_o = OverrideRow(part=part, other=other, direction=direction)
                    s.add(row_o)
                for k, v in target.items():
                    setattr(row_o, k, v)
                row_o.created = _now()
            row.undone = undo
            product = s.scalar(select(ProductRow))
            product.updated = _now()
            return row.what

    def list_overrides(self) -> list[Override]:
        """Every override, oldest first, each marked active while its parts are unchanged."""
        with self._reading() as s:
            rows = list(s.scalars(select(OverrideRow).order_by(OverrideRow.id)))
            if not rows:
                return []
            geometry = self._geometry_by_name(s)
            return [
                Override(o.id, o.part, o.other, o.direction, o.free, o.reason, o.created,
                         geometry.get(o.part) == o.part_geometry
                         and geometry.get(o.other) == o.other_geometry)
                for o in rows
            ]

    # -- results and runs -------------------------------------------------------------------------

    def load_cache(self, keys: list[str]) -> dict[str, dict[str, np.ndarray]]:
        """The cached arrays of those of `keys` the geometry cache holds (`save_cache`); a row
        whose layout does not account for its bytes exactly is left out (a miss: computed
        again)."""
        with self._reading() as s:
            rows = s.execute(select(GeometryCacheRow.key, GeometryCacheRow.layout,
                                    GeometryCacheRow.arrays)
                             .where(GeometryCacheRow.key.in_(keys))).all()
        out = {}
        for key, layout, blob in rows:
            arrays = _cache_arrays(layout, blob)
            if arrays is not None:
                out[key] = arrays
        return out

    def save_cache(self, entries: dict[str, dict[str, np.ndarray]], keep: Iterable[str] = ()
                   ) -> None:
        """One transaction: the geometry cache holds `entries` (key -> arrays, their bytes as
        they are: float meshes hardly compress, and compressing them takes longer than computing
        them), each replacing any row of its key, and the rows it holds of `keep`, and nothing
        else. Another process saving the same keys at the same time is no conflict."""
        rows = []
        for key, arrays in entries.items():
            arrays = {k: np.asarray(v) for k, v in arrays.items()}
            layout = [[k, v.dtype.str, list(v.shape)] for k, v in arrays.items()]
            rows.append({"key": key, "created": _now(), "layout": json.dumps(layout),
                         "arrays": b"".join(v.tobytes() for v in arrays.values())})  # C order
        with self.session() as s:
            s.execute(delete(GeometryCacheRow)
                      .where(GeometryCacheRow.key.not_in([*entries, *keep])))
            if rows:
                insert = sqlite_insert(GeometryCacheRow)
                s.execute(insert.on_conflict_do_update(
                    index_elements=[GeometryCacheRow.key],
                    set_={c: insert.excluded[c] for c in ("created", "layout", "arrays")}), rows)

    def save_result(
        self, kind: str, arrays: dict[str, np.ndarray], meta: dict, input_hash: str
    ) -> Result:
        """Store the result of an analysis, replacing the previous one of that kind (also one
        another process wrote meanwhile: an upsert, no read before the write); the result as
        `load_result` reads it back (its meta through JSON)."""
        row = {"kind": kind, "created": _now(), "input_hash": input_hash,
               "meta": json.dumps(meta), "arrays": pack_arrays(arrays)}
        insert = sqlite_insert(ResultRow)
        before = self._state()
        with self.session() as s:
            s.execute(insert.on_conflict_do_update(
                index_elements=[ResultRow.kind],
                set_={c: insert.excluded[c] for c in row if c != "kind"}), [row])
        self._carry("assembly", before)  # a result is no part: the parts' hash holds
        return Result(kind, {k: np.asarray(v) for k, v in arrays.items()}, json.loads(row["meta"]),
                      input_hash, row["created"])

    def _carry(self, kind: str, before: tuple) -> None:
        """After one commit of this store that changed nothing the hash `kind` reads: the hash
        known at the state `before` it holds at the state after, where no other commit came
        between (else it is computed again when next asked)."""
        known = self._hashes.get(kind)
        if known is not None and known[0] == before:
            after = self._state()
            if after == (before[0], before[1], before[2] + 1):
                self._hashes[kind] = (after, known[1])

    def load_result(self, kind: str) -> Result | None:
        with self._reading() as s:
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

    def is_stale(self, result) -> bool:
        """True when what `result` was computed from changed since: geometry and labels for an
        analysis result, and also tool and matrix overrides for a run (`plan_hash`). `result`:
        a Result or a Run, or a typed reading of one (pipeline/results.py: its `stored`)."""
        result = getattr(result, "stored", result)
        current = self.plan_hash() if isinstance(result, Run) else self.assembly_hash()
        return result.input_hash != current

    def save_run(
        self,
        kind: str,
        settings: dict,
        summary: dict,
        arrays: dict[str, np.ndarray],
        input_hash: str,
    ) -> int:
        """Store a run, marked with the product's present revision, and return its id."""
        row = RunRow(kind=kind, settings=json.dumps(settings), summary=json.dumps(summary),
                     arrays=pack_arrays(arrays), input_hash=input_hash, created=_now())
        with self.session() as s:
            row.revision = self._revision(s)
            s.add(row)
            s.flush()
            return row.id

    def set_run_summary(self, run_id: int, summary: dict) -> None:
        """Replace a run's summary (its chosen plan), in one transaction; arrays stay."""
        with self.session() as s:
            row = s.get(RunRow, run_id)
            if row is None:
                raise DspError(say(f"unknown run {run_id}; list runs ",
                                   Action("runs", self.name, verb="with")))
            row.summary = json.dumps(summary)

    def list_runs(self, kind: str | None = None) -> list[Run]:
        """Runs, oldest first, without their arrays."""
        query = select(RunRow.id, RunRow.kind, RunRow.settings, RunRow.summary, RunRow.input_hash,
                       RunRow.created, RunRow.revision).order_by(RunRow.id)
        if kind is not None:
            query = query.where(RunRow.kind == kind)
        with self._reading() as s:  # the rows' JSON read inside: damage is named
            rows = s.execute(query).all()
            return [Run(r.id, r.kind, json.loads(r.settings), json.loads(r.summary), {},
                        r.input_hash, r.created, r.revision) for r in rows]

    def load_run(self, run_id: int | None = None, kind: str | None = None) -> Run:
        """A run by id, or the latest run (of `kind`) when `run_id` is None."""
        with self._reading() as s:
            if run_id is None:
                query = select(RunRow).order_by(RunRow.id.desc())
                if kind is not None:
                    query = query.where(RunRow.kind == kind)
                row = s.scalars(query).first()
                if row is None:
                    raise DspError(say(f"{self.name} has no {kind or ''} runs yet; ",
                                       Action("plan", self.name, verb="run", then="first")))
            else:
                row = s.get(RunRow, run_id)
                if row is None:
                    raise DspError(say(f"unknown run {run_id}; list runs ",
                                       Action("runs", self.name, verb="with")))
            return Run(row.id, row.kind, json.loads(row.settings), json.loads(row.summary),
                       unpack_arrays(row.arrays), row.input_hash, row.created, row.revision)


def _cache_arrays(text: str, blob: bytes) -> dict[str, np.ndarray] | None:
    """The arrays of one geometry cache row (writable copies), None where its layout (name,
    dtype, shape of each) does not account for its bytes exactly."""
    try:
        layout = [(str(n), np.dtype(d), tuple(int(x) for x in shape))
                  for n, d, shape in json.loads(text)]
    except (ValueError, TypeError):
        return None
    if any(d.hasobject or min(shape, default=0) < 0 for _, d, shape in layout):
        return None
    sizes = [d.itemsize * int(np.prod(shape)) for _, d, shape in layout]
    if blob is None or sum(sizes) != len(blob):
        return None
    buffer, arrays, at = bytearray(blob), {}, 0  # a copy: writable arrays
    for (name, d, shape), size in zip(layout, sizes, strict=True):
        arrays[name] = (np.frombuffer(buffer, dtype=d, count=size // d.itemsize, offset=at)
                        .reshape(shape) if size else np.zeros(shape, dtype=d))
        at += size
    return arrays


def _describe_labels(changes: dict, names: list[str] | None = None) -> str:
    """'labels of rod: task manual, value' for a history row (the parts named, at most three
    and how many more)."""
    words = []
    for k, v in changes.items():
        if v is None:
            continue
        words.append(f"{k} {v or 'cleared'}" if k in ("task", "tool") else
                     (k if v else f"no {k}"))  # fmt: skip
    names = names or []
    who = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
    return (f"labels of {who}: " if who else "labels: ") + ", ".join(words)


def _geometry_hash(vertices: bytes, faces: bytes) -> str:
    return hashlib.sha256(vertices + b"|" + faces).hexdigest()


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


ANALYSIS_MARKS = ("captive in", "trapped with")  # reasons of the permanent labels analyze sets


def _copy_analysis_marks(old: dict[str, PartRow], rows: list[PartRow],
                         geometry: dict[str, str]) -> None:
    """Keep the permanent labels the analysis inferred (a captive or trapped part set in its
    host) where the part and its host are both unchanged: the next analysis then starts from
    the bodies the last one ended with, and reuses their pairs."""
    for row in rows:
        previous = old.get(row.name)
        if previous is None:
            continue
        was = json.loads(previous.label_source)
        why = str(was.get("reasons", {}).get("permanent", ""))
        host = was.get("host")
        now = json.loads(row.label_source)
        if (was.get("permanent") != "inferred" or not why.startswith(ANALYSIS_MARKS)
                or host not in old or host not in geometry or now.get("permanent") == "operator"
                or row.permanent):
            continue
        if (_geometry_hash(previous.vertices, previous.faces) != geometry[row.name]
                or _geometry_hash(old[host].vertices, old[host].faces) != geometry[host]):
            continue
        row.permanent = True
        now["permanent"] = "inferred"
        now["host"] = host
        now.setdefault("reasons", {})["permanent"] = why
        row.label_source = json.dumps(now)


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


class StoreWatcher:
    """Tells when another connection (any process) committed to a store since the last look.

    Holds one read-only SQLite connection and compares `PRAGMA data_version`, which changes
    exactly when another connection commits; a look costs microseconds, so a UI can poll it.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._con = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True,
                                    check_same_thread=False, timeout=BUSY_TIMEOUT_MS / 1000)
        self._version = self._read()

    def _read(self) -> int | None:
        try:
            return self._con.execute("PRAGMA data_version").fetchone()[0]
        except sqlite3.DatabaseError:
            return None

    def changed(self) -> bool:
        version = self._read()
        if version == self._version:
            return False
        self._version = version
        return True

    def close(self) -> None:
        self._con.close()


def wal_files(path: Path) -> list[Path]:
    """The -wal and -shm files SQLite keeps beside a store in WAL mode."""
    return [path.with_name(path.name + "-wal"), path.with_name(path.name + "-shm")]


def _checkpoint(path: Path) -> None:
    """Fold the WAL into the main file and leave WAL mode, so the file can be linked alone."""
    con = sqlite3.connect(path)
    try:
        con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        con.execute("PRAGMA journal_mode = DELETE")
    finally:
        con.close()


def list_products(projects_dir: Path | str | None = None) -> list[str]:
    """Names of the product stores in a projects folder."""
    directory = Path(projects_dir) if projects_dir else default_projects_dir()
    if not directory.is_dir():
        return []
    return sorted(p.stem for p in directory.glob(f"*{SUFFIX}") if p.is_file())
