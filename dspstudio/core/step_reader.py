"""Child process of the STEP import: OpenCASCADE (cascadio) turns a STEP file into a GLB file.

Run as `python step_reader.py IN.stp OUT.glb [LINEAR ANGULAR RELATIVE]` (the tessellation
settings of step.Tessellation; cascadio's defaults without them), by path, so that it imports
neither dspstudio nor trimesh (the cascadio package imports trimesh; its compiled core alone
starts in a tenth of the time). A crash of the reader kills only this process. Exit status: 0
written, 2 the reader failed.
"""

import importlib.machinery
import importlib.util
import sys
from pathlib import Path


def _cascadio_core():
    """The compiled `cascadio._core` module, loaded without running `cascadio/__init__.py`."""
    package = importlib.util.find_spec("cascadio")
    if package is None or not package.submodule_search_locations:
        raise SystemExit("cascadio is not installed; run scripts/setup.sh")
    folder = Path(package.submodule_search_locations[0])
    found = (folder / f"_core{suffix}" for suffix in importlib.machinery.EXTENSION_SUFFIXES)
    library = next((path for path in found if path.exists()), None)
    if library is None:
        raise SystemExit("cascadio is installed without its compiled core; reinstall it")
    spec = importlib.util.spec_from_file_location("cascadio._core", library)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(source: str, target: str, linear: str = "0.01", angular: str = "0.5",
         relative: str = "0") -> int:
    status = _cascadio_core().step_to_glb(source, target, tol_linear=float(linear),
                                          tol_angular=float(angular),
                                          tol_relative=relative == "1", merge_primitives=True)
    return 0 if status == 0 and Path(target).exists() else 2


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:6]))
