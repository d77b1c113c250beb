"""Sphinx configuration: the API reference from the docstrings, the docs pages and notebooks.

Build with ``sphinx-build -W -b html docs docs/_build/html`` (``pip install '.[docs]'``).
"""

from __future__ import annotations

import inspect
import re
import shutil
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # document the checkout being built, installed or not

import pegasus  # noqa: E402

project = "pegasus"
author = "pegasus developers"
copyright = "2026, pegasus developers"  # noqa: A001 - Sphinx's name
release = pegasus.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "sphinx.ext.mathjax",
    "myst_nb",
]

# Google-style docstrings (the house style), types from the annotations.
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
# Attributes sections as fields of their class, so a property documented by autodoc (e.g.
# RobotModel.data) is not described twice
napoleon_use_ivar = True
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": True, "show-inheritance": True}
autoclass_content = "class"
# Every module defines FloatArray = NDArray[np.float64]; show the alias, not its expansion.
autodoc_type_aliases = {"FloatArray": "FloatArray", "ArrayLike": "ArrayLike"}

# The notebooks are stored without outputs (the test suite executes each of them, and the
# Meshcat cells would embed megabytes of HTML per page): the site shows them as they are in
# git, not executed, so building the docs is quick and needs no kernel.
nb_execution_mode = "off"
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}

exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]
html_theme = "furo"
html_title = f"pegasus {release}"

# The notebooks live in notebooks/ (the README and the test suite find them there); Sphinx
# reads only its source folder, so the build copies them in (docs/notebooks/ is gitignored).
_NB_SRC = ROOT / "notebooks"
_NB_DST = Path(__file__).resolve().parent / "notebooks"
_NB_DST.mkdir(exist_ok=True)
for _nb in sorted(_NB_SRC.glob("*.ipynb")):
    if not (_NB_DST / _nb.name).exists() or (_NB_DST / _nb.name).read_bytes() != _nb.read_bytes():
        shutil.copyfile(_nb, _NB_DST / _nb.name)


_LITERAL = re.compile(r"(``.*?``)")


def _escape_bars(app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    """Read ``|x|`` in docstrings as an absolute value or norm, not a reST substitution.

    The docstrings are written to be read in a terminal too, where ``|q - q_d|`` is the
    natural notation; escaping the bars here keeps the source as it is (the docstrings hold no
    reST tables or substitutions). Literals are left alone.
    """
    for i, line in enumerate(lines):
        parts = _LITERAL.split(line)
        lines[i] = "".join(p if p.startswith("``") else p.replace("|", "\\|") for p in parts)


def _public_classes() -> list[type]:
    """The controller, observer and synthesis classes the reference must hold."""
    import pegasus.control.baselines
    import pegasus.control.hinf
    import pegasus.control.sliding_mode
    import pegasus.observer.hinf_observer
    import pegasus.observer.joint_state
    import pegasus.observer.velocity

    mods = [
        pegasus.control.baselines,
        pegasus.control.sliding_mode,
        pegasus.control.hinf,
        pegasus.observer.hinf_observer,
        pegasus.observer.joint_state,
        pegasus.observer.velocity,
    ]
    return [
        obj
        for m in mods
        for name, obj in vars(m).items()
        if inspect.isclass(obj) and _defined_in(obj, m.__name__) and not name.startswith("_")
    ]


def _defined_in(obj: Any, module: str) -> bool:
    """``obj`` is defined in ``module`` or, for a package, in one of its modules."""
    return obj.__module__ == module or obj.__module__.startswith(module + ".")


def _paths(obj: Any) -> set[str]:
    """The names ``obj`` may be documented under: its module's, or its package's.

    A package split into modules (``pegasus.scenario``) is documented as the package: its
    ``__all__`` names are listed there (``pegasus.scenario.run_scenario``, defined in
    ``pegasus.scenario.runner``), and each module shows only its docstring.
    """
    module = obj.__module__
    out = {f"{module}.{obj.__qualname__}"}
    package = module.rpartition(".")[0]
    pkg = sys.modules.get(package)
    if pkg is not None and getattr(pkg, obj.__name__, None) is obj:
        if obj.__name__ in getattr(pkg, "__all__", ()):
            out.add(f"{package}.{obj.__qualname__}")
    return out


def _canonical(name: str, obj: Any) -> set[str]:
    if inspect.ismodule(obj):
        return {obj.__name__}
    if name == "__version__":
        return {"pegasus.__version__"}
    return _paths(obj)


def _check_coverage(app: Any, exception: Exception | None) -> None:
    """Fail the build if a public name or class is missing from the reference."""
    if exception is not None or app.builder.format != "html":
        return
    py = app.env.get_domain("py")
    documented = {entry[0] for entry in py.get_objects()}
    wanted = [_canonical(n, getattr(pegasus, n)) for n in pegasus.__all__]
    wanted += [_paths(c) for c in _public_classes()]
    missing = sorted(min(w) for w in wanted if not w & documented)
    listed = (Path(app.srcdir) / "api" / "pegasus.rst").read_text()
    missing += [f"pegasus.{n} (not listed on api/pegasus.rst)" for n in pegasus.__all__
                if f"pegasus.{n}" not in listed]
    if missing:
        raise RuntimeError(f"API reference misses {len(missing)} public names: {missing}")


def setup(app: Any) -> None:
    """Register the docstring filter and the coverage check."""
    app.connect("autodoc-process-docstring", _escape_bars)
    app.connect("build-finished", _check_coverage)
