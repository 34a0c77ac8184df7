"""The settled-state cache is keyed by the engine's source: every file that decides its numbers,
as the process imported them."""

from __future__ import annotations

from pathlib import Path

import demcal.engine.kernels.bonds as bonds_module
from demcal.engine import fingerprint
from demcal.experiments import _adapters as ad


def _edited_bonds(monkeypatch) -> None:
    real = Path.read_bytes

    def edited(self: Path) -> bytes:
        data = real(self)
        return data + b"\n# edited\n" if self == Path(bonds_module.__file__) else data

    monkeypatch.setattr(Path, "read_bytes", edited)


def test_fingerprint_covers_the_kernel_modules(monkeypatch):
    """A change to a kernel module (``engine/kernels/``) must change the fingerprint: the kernels
    decide every number of a settled state (a bug: only ``engine/*.py`` was hashed, so a cached
    state settled by an older bond kernel was reused after the kernel changed)."""
    files = ad.engine_source_files()
    assert Path(bonds_module.__file__) in files
    assert any(f.name == "materials.py" for f in files)
    before = fingerprint.compute_fingerprint()
    assert before == ad.engine_fingerprint()  # the files are as imported
    _edited_bonds(monkeypatch)
    assert fingerprint.compute_fingerprint() != before


def test_fingerprint_is_the_code_imported_not_the_files_on_disk_later(monkeypatch):
    """A kernel file changed on disk after the engine was imported (a checkout or a revert while
    a long run goes on) must not change the key this process stores its results under: it
    still runs the code it imported (a bug: the key was hashed from disk at its first use, so a
    state settled by the old code could be stored under the new code's key)."""
    before = ad.engine_fingerprint()
    _edited_bonds(monkeypatch)
    monkeypatch.setattr(ad, "_ENGINE_FP", None, raising=False)  # the old lazy cache, if any
    assert ad.engine_fingerprint() == before
