"""Where the shared meshes are: the one place tests and benchmarks look for them.

The larger test meshes (the Stanford bunny, fandisk, cow, suzanne) and a corpus of
geometry-processing models are not in the repository; they live in a ``shared/`` folder
inside the checkout or beside it (``shared/data/meshes``, ``shared/data/corpus``). Each
function returns the folder, or None where it is absent, so that a caller can skip; an
installed copy (``surfwbn_data_gen``, outside a checkout) looks nowhere and always returns None.

Examples
--------
>>> from data_gen.shared import shared_mesh
>>> path = shared_mesh("stanford-bunny.obj")
>>> path is None or path.name == "stanford-bunny.obj"
True
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["corpus_dir", "shared_data_dir", "shared_mesh", "shared_meshes_dir"]

ROOT = Path(__file__).resolve().parents[1]
# the folder above this package is a checkout when it holds the project file; an installed
# copy sits in site-packages, whose neighbours are no business of its own
IN_CHECKOUT = (ROOT / "pyproject.toml").is_file()


def shared_data_dir() -> Path | None:
    """The ``shared/data`` folder inside the checkout or beside it, or None where there is none."""
    if not IN_CHECKOUT:
        return None
    for base in (ROOT, ROOT.parent):
        folder = base / "shared" / "data"
        if folder.is_dir():
            return folder
    return None


def _subfolder(name: str) -> Path | None:
    data = shared_data_dir()
    if data is None or not (data / name).is_dir():
        return None
    return data / name


def shared_meshes_dir() -> Path | None:
    """The folder of the shared test meshes (``stanford-bunny.obj``, ``cow.obj``, ...), or None."""
    return _subfolder("meshes")


def corpus_dir() -> Path | None:
    """The folder of the mesh corpus (models to judge the sampler on, not to tune it to), or None."""
    return _subfolder("corpus")


def shared_mesh(name: str) -> Path | None:
    """Path of one shared mesh, e.g. ``shared_mesh("cow.obj")``, or None where it is absent."""
    folder = shared_meshes_dir()
    if folder is None or not (folder / name).is_file():
        return None
    return folder / name
