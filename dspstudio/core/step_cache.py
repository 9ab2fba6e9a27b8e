"""The tessellation cache of STEP files: the reader's GLB kept by the file's SHA-256.

An entry is `<key>.glb` beside `<key>.json`; the key hashes the file's content, the tessellation
settings and the reader's version, so a re-import of the same file with the same settings reads
the GLB instead of running OpenCASCADE again. The JSON holds the GLB's own SHA-256: an entry whose
GLB does not match it (a disk error, a half-copied folder) is ignored and written again. Entries
are written to a temporary name and renamed into place, so a reader never sees half an entry.

The folder is $DSP_STEP_CACHE, else $XDG_CACHE_HOME/dspstudio/step, else ~/.cache/dspstudio/step;
DSP_STEP_CACHE=off turns the cache off.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections import Counter
from importlib import metadata
from pathlib import Path

from dspstudio.core.step import Declared, Tessellation

FORMAT = 2  # of the entries: a change makes every older entry a miss (2: strings end early)


def cache_dir() -> Path | None:
    """The cache folder, or None when the cache is off."""
    chosen = os.environ.get("DSP_STEP_CACHE")
    if chosen:
        return None if chosen.lower() in ("off", "0", "no", "none") else Path(chosen)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "dspstudio" / "step"


def _reader_version() -> str:
    try:
        return metadata.version("cascadio")
    except metadata.PackageNotFoundError:
        return "unknown"


def entry_key(digest: str, tessellation: Tessellation) -> str:
    """The key of a file's entry: its SHA-256, the tessellation settings, the reader version."""
    settings = json.dumps([FORMAT, tessellation.as_dict(), _reader_version()], sort_keys=True)
    return f"{digest[:40]}-{hashlib.sha256(settings.encode()).hexdigest()[:16]}"


def lookup(folder: Path | None, key: str) -> tuple[Path, Declared] | None:
    """The entry's GLB and the text's declared instances, or None on a miss or a damaged entry."""
    if folder is None:
        return None
    glb, info = folder / f"{key}.glb", folder / f"{key}.json"
    try:
        meta = json.loads(info.read_text())
        data = glb.read_bytes()
        if meta.get("format") != FORMAT or hashlib.sha256(data).hexdigest() != meta["glb_sha256"]:
            return None
        d = meta["declared"]
        declared = Declared(Counter(d["instances"]), int(d["solids"]),
                            [tuple(x) for x in d["dangling"]], int(d["broken"]),
                            [int(x) for x in d["repeated"]])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return glb, declared


def save(folder: Path | None, key: str, glb: Path, declared: Declared, source: str) -> bool:
    """Keep `glb` (the reader's output) and `declared` as the entry `key`; False when the cache
    is off or cannot be written (a read-only home): the import goes on without it."""
    if folder is None:
        return False
    data = glb.read_bytes()
    meta = {
        "format": FORMAT,
        "source": source,
        "glb_sha256": hashlib.sha256(data).hexdigest(),
        "declared": {
            "instances": dict(declared.instances), "solids": declared.solids,
            "dangling": [list(x) for x in declared.dangling], "broken": declared.broken,
            "repeated": list(declared.repeated),
        },
    }
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for suffix, payload in ((".glb", data), (".json", json.dumps(meta).encode())):
            fd, temporary = tempfile.mkstemp(dir=folder, prefix=f".{key}.", suffix=".tmp")
            try:
                with os.fdopen(fd, "wb") as out:
                    out.write(payload)
                os.replace(temporary, folder / f"{key}{suffix}")  # GLB first: JSON seals it
            except BaseException:
                Path(temporary).unlink(missing_ok=True)
                raise
    except OSError:
        return False
    return True
