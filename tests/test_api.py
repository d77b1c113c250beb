"""The public API: every exported name resolves; `import pegasus` stays light."""

from __future__ import annotations

import subprocess
import sys

import pegasus


def test_every_exported_name_resolves():
    """Each name in pegasus.__all__ is an attribute of the package."""
    for name in pegasus.__all__:
        assert getattr(pegasus, name) is not None, name


def test_import_does_not_load_heavy_optional_modules():
    """`import pegasus` loads neither meshcat, matplotlib, numba nor python-control."""
    code = ("import sys, pegasus; print([m for m in ('meshcat', 'matplotlib', 'numba', "
            "'control') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    assert out.strip() == "[]"
