"""Every code block of the README runs as written (the files it needs are made here).

* ```python blocks: executed in a fresh folder that holds ``my_arm.urdf`` (a two-link arm);
  the "Your own robot" block also runs with the UR5 line its comment suggests.
* ```bash blocks: each ``pegasus ...`` command runs through `pegasus.cli.main` in a fresh
  folder and must exit 0 and write the files it names; ``pip install``, ``python3 -m venv``,
  ``. .venv/bin/activate`` and ``python -m pytest`` (this suite) are the install steps that
  `.ci/run` executes, and the test command line must be the one `.ci/run` calls.
* plain blocks: every ``pegasus COMMAND`` synopsis line names a real command, and each of its
  ``--flags`` is one of that command's options.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import warnings
from pathlib import Path

import pytest

from pegasus.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

MY_ARM = """<?xml version="1.0"?>
<robot name="my_arm">
  <link name="base"/>
  <link name="upper">
    <inertial><origin xyz="0.25 0 0"/><mass value="2.0"/>
      <inertia ixx="0.002" iyy="0.042" izz="0.042" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="fore">
    <inertial><origin xyz="0.2 0 0"/><mass value="1.0"/>
      <inertia ixx="0.001" iyy="0.0137" izz="0.0137" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="tool"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/><origin xyz="0 0 1.0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="50" velocity="5"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/><origin xyz="0.5 0 0" rpy="0 0.9 0"/>
    <axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="50" velocity="5"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="fore"/><child link="tool"/><origin xyz="0.4 0 0"/>
  </joint>
</robot>
"""

_BLOCK = re.compile(r"^```(\w*)\n(.*?)^```$", re.S | re.M)


def _blocks(lang: str) -> list[str]:
    return [body for tag, body in _BLOCK.findall(README.read_text()) if tag == lang]


def _sections_with(lang: str) -> list[tuple[str, str]]:
    """(section title, block) of every block in ``lang``, in README order."""
    out = []
    text = README.read_text()
    for m in _BLOCK.finditer(text):
        if m.group(1) == lang:
            title = text.rfind("\n## ", 0, m.start())
            out.append((text[title + 4:text.index("\n", title + 1)].strip(), m.group(2)))
    return out


def _section_block(title: str) -> str:
    text = README.read_text()
    start = text.index(f"## {title}")
    end = text.find("\n## ", start + 1)
    found = _BLOCK.findall(text[start:end])
    assert found, f"no code block in section {title!r}"
    return found[0][1]


def _run_python(code: str, folder: Path) -> dict:
    (folder / "my_arm.urdf").write_text(MY_ARM)
    scope: dict = {"__name__": "__readme__"}
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with contextlib.redirect_stdout(io.StringIO()):
                exec(compile(code, str(README), "exec"), scope)  # noqa: S102 - the README's code
    finally:
        os.chdir(cwd)
    return scope


def test_readme_has_the_blocks_this_test_knows():
    """The python blocks this file checks beyond running them, and the quickstart."""
    titles = [t for t, _ in _sections_with("python")]
    assert "The API in ten lines" in titles and "Your own robot" in titles
    assert [t for t, _ in _sections_with("bash")][0] == "Quickstart"


def _api_block_claims(scope: dict, folder: Path) -> None:
    """The API block: the paper's run (its table's figures), its figure and animation."""
    assert scope["run"].metrics["rebounds"] == 0
    # the README's table (25.062 N), inside the 1 % force target
    assert abs(scope["run"].metrics["final_force_N"] - 25.062) < 1e-3
    assert (folder / "fig.png").stat().st_size > 0
    assert (folder / "a.html").stat().st_size > 0


def _own_robot_claims(scope: dict, folder: Path) -> None:
    """What the README says of the "Your own robot" block: pressing a floor 50 mm below the
    tool with 20 N gives one contact, no rebound, the final force within 0.5 N (2.5 %) of
    20 N after 4 s, and the run does not start in contact."""
    result = scope["result"]
    assert result.metrics["contacts"] == 1 and result.metrics["rebounds"] == 0
    assert not result.metrics["initial_contact"]
    assert abs(result.contact_force[-1] - 20.0) < 0.5


_CLAIMS = {"The API in ten lines": _api_block_claims, "Your own robot": _own_robot_claims}


@pytest.mark.slow
@pytest.mark.parametrize(
    ("title", "code"), _sections_with("python"), ids=[t for t, _ in _sections_with("python")]
)
def test_every_python_block_runs(tmp_path, title, code):
    """Each python block of the README runs as written in a folder that has my_arm.urdf."""
    scope = _run_python(code, tmp_path)
    if title in _CLAIMS:
        _CLAIMS[title](scope, tmp_path)


@pytest.mark.slow
def test_own_robot_block_with_the_ur5(tmp_path):
    """"Your own robot" with the UR5 line its comment suggests: the same claims hold."""
    code = _section_block("Your own robot")
    line = next(ln for ln in code.splitlines() if "from_urdf(" in ln)
    alt = re.search(r"# or (from_example_robot_data\(.*\))", line)
    assert alt is not None, "the comment names the UR5 alternative"
    code = code.replace(line, f"robot = pegasus.RobotModel.{alt.group(1)}")
    _own_robot_claims(_run_python(code, tmp_path), tmp_path)


def _bash_commands() -> list[str]:
    block = _section_block("Quickstart")
    cmds = []
    for line in block.splitlines():
        cmds += [c.strip() for c in line.split("&&") if c.strip()]
    return cmds


_INSTALL = ("pip install", "python3 -m venv", ". .venv/bin/activate", "python -m pytest")


def test_quickstart_test_command_is_what_ci_runs():
    """The README's second line is the line `.ci/run` executes after making its venv."""
    block = _section_block("Quickstart")
    test_line = block.strip().splitlines()[1].strip()
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert test_line in [ln.strip() for ln in ci]
    assert "python3 -m venv .venv" in [ln.strip() for ln in ci]


@pytest.mark.slow
def test_quickstart_commands_run(tmp_path, monkeypatch):
    """Each pegasus command of the quickstart exits 0 and writes the files it names."""
    monkeypatch.chdir(tmp_path)
    ran = 0
    for cmd in _bash_commands():
        if cmd.startswith(_INSTALL):
            continue
        argv = shlex.split(cmd)
        assert argv[0] == "pegasus", f"unknown quickstart command {cmd!r}"
        with contextlib.redirect_stdout(io.StringIO()):
            assert main(argv[1:]) == 0
        for flag in ("--plot", "--html"):
            if flag in argv:
                assert (tmp_path / argv[argv.index(flag) + 1]).stat().st_size > 0
        ran += 1
    assert ran == 1


def _options(parser) -> dict[str, set[str]]:
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return {
        name: {opt for a in p._actions for opt in a.option_strings}
        for name, p in sub.choices.items()
    }


def test_command_line_synopsis_matches_the_parser():
    """Every synopsis line's command exists and every --flag it shows is an option of it."""
    opts = _options(build_parser())
    text = _section_block("Command line")
    lines = [ln.strip() for ln in text.splitlines()]
    seen = set()
    command = None
    for ln in lines:
        if ln.startswith("pegasus "):
            command = ln.split()[1]
            assert command in opts, f"README names unknown command {command!r}"
            seen.add(command)
        assert command is not None
        for flag in re.findall(r"--[a-z][a-z-]*", ln):
            assert flag in opts[command], f"pegasus {command}: README shows unknown {flag}"
    assert {"simulate", "compare", "synth", "check", "sweep"} <= seen
