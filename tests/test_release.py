"""Release metadata: one version everywhere, the files a wheel must carry, the import mode.

The wheel's own file list is checked by ``.ci/check_dist.py`` on the built wheel and sdist
(``.ci/run``); here the sources of that list are checked, so a renamed or undeclared data file
fails in a developer's checkout too.
"""

from __future__ import annotations

import os
import re
import sys
from importlib import metadata
from pathlib import Path

import pytest

import pegasus
from pegasus._version import __version__ as SOURCE_VERSION
from pegasus.cli import main

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
DIST_NAME = "pegasus-contact"


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_version_has_one_source():
    """pyproject.toml takes the version from pegasus/_version.py; __version__ is that value."""
    project = _pyproject()
    assert "version" not in project["project"]
    assert "version" in project["project"]["dynamic"]
    attr = project["tool"]["setuptools"]["dynamic"]["version"]["attr"]
    assert attr == "pegasus._version.__version__"
    assert pegasus.__version__ == SOURCE_VERSION
    assert re.fullmatch(r"\d+\.\d+\.\d+([ab]|rc|\.dev|\.post)?\d*", SOURCE_VERSION)


def test_distribution_name_is_not_the_pypi_pegasus():
    """The distribution is pegasus-contact (PyPI's `pegasus` is an unrelated PEG parser)."""
    assert _pyproject()["project"]["name"] == DIST_NAME


def test_cli_version_flag(capsys):
    """`pegasus --version` prints the package version and exits 0."""
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"pegasus {pegasus.__version__}"


def test_citation_cff_version_matches():
    """CITATION.cff cites the version the package reports."""
    text = (ROOT / "CITATION.cff").read_text()
    found = re.findall(r"^version:\s*\"?([^\"\s]+)\"?\s*$", text, flags=re.MULTILINE)
    assert found == [pegasus.__version__]
    assert re.search(r"^cff-version:\s*1\.2\.0\s*$", text, flags=re.MULTILINE)


def test_installed_metadata_matches_when_installed():
    """The installed distribution's metadata (the wheel's) carries the same version.

    Required when PEGASUS_TEST_INSTALLED=1 (CI's run against the installed wheel); in a bare
    checkout with nothing installed there is no metadata to compare.
    """
    try:
        installed = metadata.version(DIST_NAME)
    except metadata.PackageNotFoundError:
        if os.environ.get("PEGASUS_TEST_INSTALLED") == "1":
            raise
        pytest.skip(f"{DIST_NAME} is not installed in this environment")
    assert installed == pegasus.__version__
    scripts = {ep.name: ep.value for ep in metadata.entry_points(group="console_scripts")
               if ep.dist is not None and ep.dist.name == DIST_NAME}
    assert scripts == {"pegasus": "pegasus.cli:main"}


def test_imported_package_is_the_installed_one_when_asked():
    """With PEGASUS_TEST_INSTALLED=1 the suite runs on the installed wheel, not the checkout."""
    if os.environ.get("PEGASUS_TEST_INSTALLED") != "1":
        pytest.skip("running on the checkout (set PEGASUS_TEST_INSTALLED=1 for the wheel run)")
    here = Path(pegasus.__file__).resolve()
    assert ROOT not in here.parents, f"pegasus imported from the checkout: {here}"
    assert "site-packages" in here.parts


def test_package_data_is_declared_and_present():
    """py.typed, the URDF, the scenarios and the study specs are package data that exists."""
    st = _pyproject()["tool"]["setuptools"]
    data = st["package-data"]
    assert "py.typed" in data["pegasus"]
    assert (ROOT / "pegasus" / "py.typed").is_file()
    expected = {
        "pegasus.urdf": (ROOT / st["package-dir"]["pegasus.urdf"], "*.urdf", 1),
        "pegasus.scenarios": (ROOT / "pegasus" / "scenarios", "*.toml", 3),
        "pegasus.study.specs": (ROOT / "pegasus" / "study" / "specs", "*.toml", 3),
    }
    for package, (folder, pattern, at_least) in expected.items():
        assert package in st["packages"]
        assert pattern in data[package]
        assert len(list(folder.glob(pattern))) >= at_least, (package, folder)


def test_sweep_table_records_the_version(tmp_path):
    """Every sweep row carries pegasus_version, the value saved result files record."""
    from pegasus.results.format import _versions
    from pegasus.study.sweep import SweepSpec, read_table, run_sweep

    spec = SweepSpec.from_dict(
        {"sweep": {"duration_s": 0.05}, "parameters": {"controller.beta": [0.5, 1.0]}}
    )
    out = tmp_path / "r.csv"
    run_sweep(spec, out, workers=1, progress=False, parquet=False)
    rows = read_table(out)
    assert len(rows) == 2
    assert {r["pegasus_version"] for r in rows} == {_versions()["pegasus"]}
    assert _versions()["pegasus"] == pegasus.__version__
    assert "pegasus_version" in out.read_text().splitlines()[0].split(",")
