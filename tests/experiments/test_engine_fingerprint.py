"""The settled-state cache is keyed by the engine's source: every file that decides its numbers."""

from __future__ import annotations

from pathlib import Path

import demcal.engine.kernels.bonds as bonds_module
from demcal.experiments import _adapters as ad


def test_fingerprint_covers_the_kernel_modules(monkeypatch):
    """A change to a kernel module (``engine/kernels/``) must change the fingerprint: the kernels
    decide every number of a settled state (a bug: only ``engine/*.py`` was hashed, so a cached
    state settled by an older bond kernel was reused after the kernel changed)."""
    files = ad.engine_source_files()
    assert Path(bonds_module.__file__) in files
    assert any(f.name == "materials.py" for f in files)
    monkeypatch.setattr(ad, "_ENGINE_FP", None)
    before = ad.engine_fingerprint()
    real = Path.read_bytes

    def edited(self: Path) -> bytes:
        data = real(self)
        return data + b"\n# edited\n" if self == Path(bonds_module.__file__) else data

    monkeypatch.setattr(Path, "read_bytes", edited)
    monkeypatch.setattr(ad, "_ENGINE_FP", None)
    assert ad.engine_fingerprint() != before
