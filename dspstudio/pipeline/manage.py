"""Delete, rename and copy product stores, only ever through SQLite.

A live SQLite file is never deleted or replaced under another connection: delete and rename
first take the file for themselves (`PRAGMA locking_mode = EXCLUSIVE` and `BEGIN EXCLUSIVE`,
which fails while any other connection, even an idle one in WAL mode, holds the file) and refuse
when that fails. A copy goes through SQLite's backup API, which reads a consistent snapshot even
while other processes write; it is never a file copy of a WAL database.
"""

from __future__ import annotations

import contextlib
import os
import sqlite3
from collections.abc import Iterator
from pathlib import Path

from dspstudio.errors import DspError
from dspstudio.store import (
    SUFFIX,
    Store,
    check_name,
    list_products,
    read_only_message,
    read_only_place,
)

LOCK_TIMEOUT_S = 0.5  # how long delete and rename wait for other connections to let go


def _path(name: str, projects_dir: Path | str | None) -> Path:
    path = Store.path_for(name, projects_dir)
    if not path.exists():
        where = path.parent
        known = ", ".join(list_products(where)) or "none"
        raise DspError(f"unknown product {name!r}: no {path} (products in {where}: {known})")
    Store.open(path).close()  # a store, of a version this program reads (it upgrades an old one)
    return path


@contextlib.contextmanager
def _alone(path: Path) -> Iterator[sqlite3.Connection]:
    """The file held exclusively by this process; DspError when another connection has it."""
    con = sqlite3.connect(path, timeout=LOCK_TIMEOUT_S, isolation_level=None)
    try:
        con.execute("PRAGMA locking_mode = EXCLUSIVE")
        try:
            con.execute("BEGIN EXCLUSIVE")
        except sqlite3.OperationalError as exc:
            if read_only_place(path):
                raise DspError(read_only_message(path, "change")) from None
            raise DspError(
                f"{path.stem} is open in another process (a TUI or a running command); close it "
                f"there first ({exc})"
            ) from None
        yield con
    finally:
        con.close()


def _unlink_all(path: Path) -> None:
    for extra in ("", "-wal", "-shm", "-journal"):
        with contextlib.suppress(FileNotFoundError):
            os.unlink(f"{path}{extra}")


def copy_product(name: str, new: str, projects_dir: Path | str | None = None) -> Path:
    """Copy a product's store to a new name (SQLite backup API: a consistent snapshot, also
    while another process writes). The new name must be free. Returns the new file."""
    source = _path(name, projects_dir)
    check_name(new)
    target = source.parent / f"{new}{SUFFIX}"
    if target.exists():
        raise DspError(f"a product {new!r} exists already ({target}); pick another name")
    partial = target.with_name(f".{new}{SUFFIX}.copying")
    _unlink_all(partial)
    try:
        src = sqlite3.connect(source, timeout=30)
        dst = sqlite3.connect(partial)
        try:
            src.backup(dst)
            dst.execute("PRAGMA journal_mode = WAL")
        finally:
            dst.close()
            src.close()
        # the new name is not open anywhere yet: a rename into place is safe
        os.link(partial, target)  # fails, and leaves nothing, if the name was taken meanwhile
    except FileExistsError:
        raise DspError(f"a product {new!r} appeared meanwhile; pick another name") from None
    finally:
        _unlink_all(partial)
    return target


def delete_product(name: str, projects_dir: Path | str | None = None) -> Path:
    """Delete a product's store; refused while another process has it open."""
    path = _path(name, projects_dir)
    with _alone(path):
        _unlink_all(path)  # while held: nobody opens the file between the check and the delete
    return path


def rename_product(name: str, new: str, projects_dir: Path | str | None = None) -> Path:
    """Rename a product (a copy under the new name, then the old file deleted); refused while
    another process has it open. Returns the new file."""
    path = _path(name, projects_dir)
    with _alone(path) as con:
        con.execute("ROLLBACK")  # hold the file (exclusive locking mode) but let backup read it
        con.execute("SELECT count(*) FROM sqlite_master").fetchone()  # keeps the lock
        check_name(new)
        target = path.parent / f"{new}{SUFFIX}"
        if target.exists():
            raise DspError(f"a product {new!r} exists already ({target}); pick another name")
        partial = target.with_name(f".{new}{SUFFIX}.copying")
        _unlink_all(partial)
        try:
            dst = sqlite3.connect(partial)
            try:
                con.backup(dst)
                dst.execute("PRAGMA journal_mode = WAL")
            finally:
                dst.close()
            os.link(partial, target)
        except FileExistsError:
            raise DspError(f"a product {new!r} appeared meanwhile; pick another name") from None
        finally:
            _unlink_all(partial)
        _unlink_all(path)
    return target
