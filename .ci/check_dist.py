"""Check the built sdist and wheel against the source tree (run by .ci/run after `python -m build`).

Usage: python .ci/check_dist.py DIST_DIR

The wheel must hold every module of pegasus/ (a subpackage missing from pyproject's package
list would be left out silently), py.typed, the URDF, the bundled scenarios and the study
specs, the licence, the console script and the version of pegasus/_version.py; the sdist
must hold the same sources and the release files. Exits non-zero naming each problem.
"""

from __future__ import annotations

import re
import sys
import tarfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NAME = "pegasus-contact"
SDIST_EXTRA = ["LICENSE", "README.md", "pyproject.toml", "CITATION.cff", "CHANGELOG.md"]


def _source_version() -> str:
    text = (ROOT / "pegasus" / "_version.py").read_text()
    m = re.search(r'^__version__ = "([^"]+)"$', text, flags=re.MULTILINE)
    if m is None:
        raise SystemExit("pegasus/_version.py has no __version__ line")
    return m.group(1)


def _expected_package_files() -> list[str]:
    """Paths inside the wheel (pegasus/...) that the source tree says must be there."""
    files = [
        p.relative_to(ROOT).as_posix()
        for p in (ROOT / "pegasus").rglob("*")
        if p.is_file() and (p.suffix in (".py", ".toml") or p.name == "py.typed")
        and "__pycache__" not in p.parts
    ]
    files += [f"pegasus/urdf/{p.name}" for p in (ROOT / "urdf").glob("*.urdf")]
    for must in ("pegasus/py.typed", "pegasus/urdf/pegasus.urdf", "pegasus/scenarios/paper.toml"):
        if must not in files:
            raise SystemExit(f"source tree lacks {must}")
    return sorted(files)


def _metadata_field(text: str, key: str) -> list[str]:
    head = text.split("\n\n", 1)[0]
    return [line.split(":", 1)[1].strip() for line in head.splitlines()
            if line.startswith(f"{key}:")]


def check_wheel(path: Path, version: str, expected: list[str]) -> list[str]:
    """Problems found in the wheel at `path`."""
    problems = []
    want_name = f"{NAME.replace('-', '_')}-{version}-py3-none-any.whl"
    if path.name != want_name:
        problems.append(f"wheel is named {path.name}, expected {want_name}")
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        info = f"{NAME.replace('-', '_')}-{version}.dist-info"
        problems += [f"wheel lacks {f}" for f in expected if f not in names]
        if f"{info}/licenses/LICENSE" not in names:
            problems.append("wheel lacks the LICENSE file")
        meta = z.read(f"{info}/METADATA").decode()
        for key, want in (("Name", NAME), ("Version", version),
                          ("License-Expression", "BSD-3-Clause")):
            if _metadata_field(meta, key) != [want]:
                problems.append(f"METADATA {key} is {_metadata_field(meta, key)}, expected {want}")
        if not _metadata_field(meta, "Requires-Python"):
            problems.append("METADATA has no Requires-Python")
        entry = z.read(f"{info}/entry_points.txt").decode()
        if not re.search(r"^pegasus = pegasus\.cli:main$", entry, flags=re.MULTILINE):
            problems.append("wheel has no console script pegasus = pegasus.cli:main")
        stray = sorted(n for n in names if not n.startswith(("pegasus/", info)))
        problems += [f"wheel holds a file outside the package: {n}" for n in stray]
    return problems


def check_sdist(path: Path, version: str, expected: list[str]) -> list[str]:
    """Problems found in the sdist at `path`."""
    problems = []
    top = f"{NAME.replace('-', '_')}-{version}"
    if path.name != f"{top}.tar.gz":
        problems.append(f"sdist is named {path.name}, expected {top}.tar.gz")
    with tarfile.open(path) as t:
        names = {n.split("/", 1)[1] for n in t.getnames() if "/" in n}
    sources = [f.replace("pegasus/urdf/", "urdf/") for f in expected]
    problems += [f"sdist lacks {f}" for f in sources + SDIST_EXTRA if f not in names]
    return problems


def main(argv: list[str]) -> int:
    """Check DIST_DIR's one wheel and one sdist; print what was checked."""
    if len(argv) != 1:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    dist = Path(argv[0])
    wheels, sdists = sorted(dist.glob("*.whl")), sorted(dist.glob("*.tar.gz"))
    if len(wheels) != 1 or len(sdists) != 1:
        print(f"check_dist: expected one wheel and one sdist in {dist}, found "
              f"{[p.name for p in wheels + sdists]}", file=sys.stderr)
        return 1
    version, expected = _source_version(), _expected_package_files()
    problems = check_wheel(wheels[0], version, expected)
    problems += check_sdist(sdists[0], version, expected)
    for p in problems:
        print(f"check_dist: {p}", file=sys.stderr)
    if not problems:
        print(f"check_dist: {wheels[0].name} and {sdists[0].name} hold the {len(expected)} "
              f"package files, py.typed, the URDF, scenarios, specs and licence; version {version}")
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
