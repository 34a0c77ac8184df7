"""The engine's source fingerprint: what a cached result computed by the engine is keyed by.

It is taken once, when :mod:`demcal.engine` is imported, from the files that decide the
engine's numbers (every ``.py`` under ``demcal/engine/``, its kernels included, and
``demcal/materials.py``): the code this process runs was read then (Numba compiles the kernels
later, but from the functions imported then, and its cache is stamped the same way:
``demcal.engine.kernels``). Hashing the files again later would name whatever is on disk by
then: a checkout or a revert while a long run goes on would key that run's results by code
it does not run.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

__all__ = ["SOURCE_FINGERPRINT", "compute_fingerprint", "source_files"]

_PACKAGE = Path(__file__).resolve().parent  # demcal/engine


def source_files() -> list[Path]:
    """Every ``.py`` under ``demcal/engine/`` (``kernels/`` included), ``demcal/materials.py``."""
    return [*sorted(_PACKAGE.rglob("*.py")), _PACKAGE.parent / "materials.py"]


def compute_fingerprint(files: list[Path] | None = None) -> str:
    """sha256 (first 16 hex digits) of each file's path below ``demcal/`` and its content, in
    the order of ``files`` (default :func:`source_files`)."""
    base = _PACKAGE.parent
    h = hashlib.sha256()
    for f in source_files() if files is None else files:
        h.update(f.relative_to(base).as_posix().encode() + f.read_bytes())
    return h.hexdigest()[:16]


#: the fingerprint of the engine as this process imported it
SOURCE_FINGERPRINT: str = compute_fingerprint()
