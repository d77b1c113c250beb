"""Checks of a URDF that Pinocchio accepts but that are physically or practically wrong.

`check_urdf_text` returns one `Finding` per problem, each naming the element and the fix:

* inertia: a tensor with a negative principal moment, or one that breaks the triangle
  inequality (each principal moment at most the sum of the other two, as for any real body),
  or a zero principal moment on a moving link (MuJoCo and Drake refuse both);
* limits: a revolute or prismatic joint whose lower limit is not below its upper limit;
* mimic: a ``<mimic>`` joint (pegasus would drive it as an independent joint);
* mesh: a visual or collision mesh file that does not exist;
* massless: a link moved by a joint with no mass (its inertia cannot be real).

`RobotModel.from_urdf` issues them as `ModelWarning` (mimic joints are an error there, unless
locked); ``pegasus check URDF`` prints them all. With the ``check`` extra (yourdfpy), the
command also runs yourdfpy's own validation.
"""

from __future__ import annotations

import math
import os
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pegasus.errors import ModelError, ModelWarning

#: Relative slack of the triangle inequality (URDF values are printed with ~6 digits).
TRIANGLE_RTOL = 1e-6

_MOVING = ("revolute", "continuous", "prismatic", "floating", "planar")


@dataclass(frozen=True)
class Finding:
    """One problem of a URDF: its kind, the element it is about and the message."""

    kind: str  # "inertia", "limits", "mimic", "mesh", "massless", "parse"
    element: str
    message: str

    def __str__(self) -> str:
        return f"{self.kind}: {self.message}"


def _floats(raw: str | None, default: float = 0.0) -> list[float]:
    if raw is None:
        return [default]
    try:
        return [float(x) for x in raw.split()]
    except ValueError:
        return [math.nan]


def _inertia(el: Any) -> tuple[float, np.ndarray] | None:
    """(mass, 3x3 inertia) of an <inertial>, or None if it has none."""
    if el is None:
        return None
    mass_el = el.find("mass")
    mass = _floats(None if mass_el is None else mass_el.get("value"))[0]
    i = el.find("inertia")
    get = (lambda k: 0.0) if i is None else (lambda k: _floats(i.get(k))[0])
    ixx, ixy, ixz, iyy, iyz, izz = (get(k) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))
    return mass, np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def _check_inertia(link: str, mass: float, inertia: np.ndarray, moving: bool) -> list[Finding]:
    if not (np.all(np.isfinite(inertia)) and math.isfinite(mass)):
        return []  # non-finite numbers are RobotModel's errors
    eig = np.linalg.eigvalsh(inertia)
    scale = max(float(np.abs(eig).max()), 1e-300)
    out = []
    if eig.min() < -TRIANGLE_RTOL * scale:
        out.append(Finding("inertia", link, (
            f"link {link!r} has an inertia tensor with a negative principal moment "
            f"({eig.min():.3g} kg m^2): no body has one; fix its <inertia>")))
        return out
    a, b, c = sorted(float(x) for x in eig)
    if a + b < c - TRIANGLE_RTOL * scale:
        out.append(Finding("inertia", link, (
            f"link {link!r} has principal moments {a:.6g}, {b:.6g}, {c:.6g} kg m^2 that break "
            f"the triangle inequality ({a:.6g} + {b:.6g} < {c:.6g}); no real body has them and "
            "MuJoCo and Drake refuse the file: raise the two smaller moments (if the link never "
            "turns about their axes, that does not change the dynamics)")))
    elif moving and a <= 0.0 and scale > 0.0:
        out.append(Finding("inertia", link, (
            f"link {link!r} has a zero principal moment (moments {a:.6g}, {b:.6g}, {c:.6g} "
            "kg m^2): fine for Pinocchio, but MuJoCo and Drake need every moment > 0; give "
            "it a value far below the others (the Pegasus URDF uses 1e-12 kg m^2 for its "
            "slender rods)")))
    if moving and mass <= 0.0 and scale > 0.0:
        out.append(Finding("massless", link, (
            f"link {link!r} moves and has rotational inertia but mass {mass:g} kg: a real body "
            "with inertia has mass; give it one (on the joint axis it changes nothing)")))
    return out


def _resolve_mesh(filename: str, base: Path, package_dirs: Sequence[str]) -> list[Path]:
    """Candidate files of a mesh reference (package://, file://, relative or absolute)."""
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        pkg, _, sub = rest.partition("/")
        cands = []
        for d in package_dirs:
            cands += [Path(d) / pkg / sub, Path(d) / sub, Path(d) / rest]
        env = os.environ.get("ROS_PACKAGE_PATH", "")
        cands += [Path(d) / pkg / sub for d in env.split(os.pathsep) if d]
        return cands
    if filename.startswith("file://"):
        return [Path(filename[len("file://"):])]
    p = Path(filename)
    return [p if p.is_absolute() else base / p]


def check_urdf_text(
    text: str,
    *,
    source: str = "URDF",
    base_dir: str | os.PathLike[str] = ".",
    package_dirs: Sequence[str] = (),
    check_meshes: bool = True,
) -> list[Finding]:
    """Every finding of a URDF text (see the module docstring); empty if none.

    Args:
        text: the URDF XML.
        source: a label for messages (the file name).
        base_dir: folder that relative mesh paths are relative to (the URDF's).
        package_dirs: folders where ``package://NAME/...`` meshes are looked up.
        check_meshes: look for the mesh files.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        return [Finding("parse", source, f"{source} is not well-formed XML: {exc}")]
    moving_child: set[str] = set()
    findings: list[Finding] = []
    for joint in root.findall("joint"):
        jname = joint.get("name", "?")
        jtype = joint.get("type", "")
        child = joint.find("child")
        if jtype in _MOVING and child is not None and child.get("link"):
            moving_child.add(str(child.get("link")))
        lim = joint.find("limit")
        if jtype in ("revolute", "prismatic") and lim is not None:
            lo = _floats(lim.get("lower"))[0]
            hi = _floats(lim.get("upper"))[0]
            if math.isfinite(lo) and math.isfinite(hi) and not lo < hi:
                what = "equal" if lo == hi else "inverted"
                findings.append(Finding("limits", jname, (
                    f"joint {jname!r} has {what} limits lower = {lo:g}, upper = {hi:g}: it "
                    "cannot move (pegasus's inverse kinematics and sampling use the limits); "
                    "swap them, or make the joint fixed")))
        mimic = joint.find("mimic")
        if mimic is not None:
            findings.append(Finding("mimic", jname, (
                f"joint {jname!r} mimics joint {mimic.get('joint')!r}: pegasus would control it "
                f"as an independent joint; lock it (locked_joints=[{jname!r}]) or make it fixed")))
    base = Path(base_dir)
    for link in root.findall("link"):
        lname = link.get("name", "?")
        got = _inertia(link.find("inertial"))
        if got is not None:
            findings += _check_inertia(lname, got[0], got[1], lname in moving_child)
        if not check_meshes:
            continue
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                mesh = el.find("geometry/mesh")
                if mesh is None or not mesh.get("filename"):
                    continue
                fn = str(mesh.get("filename"))
                cands = _resolve_mesh(fn, base, package_dirs)
                if not any(c.is_file() for c in cands):
                    hint = ("pass package_dirs= the folder that holds the package"
                            if fn.startswith("package://") else "fix the path (relative paths "
                            "are relative to the URDF file)")
                    findings.append(Finding("mesh", lname, (
                        f"link {lname!r}: {tag} mesh {fn!r} not found; {hint}")))
    return findings


def mimic_joints(text: str) -> dict[str, str]:
    """{mimic joint: the joint it follows} of a URDF text (empty if unparsable or none)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return {}
    return {
        str(j.get("name")): str(m.get("joint"))
        for j in root.findall("joint")
        if (m := j.find("mimic")) is not None
    }


def yourdfpy_findings(path: str | os.PathLike[str]) -> list[Finding] | None:
    """The findings of yourdfpy's validation of a URDF file; None without yourdfpy."""
    import logging

    try:
        import yourdfpy
    except ImportError:
        return None
    records: list[str] = []

    class _Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            records.append(record.getMessage())

    log = logging.getLogger("yourdfpy")
    handler = _Keep(level=logging.WARNING)
    log.addHandler(handler)
    try:
        try:
            urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
            urdf.validate()
        except Exception as exc:  # yourdfpy raises many types on bad files
            records.append(f"{type(exc).__name__}: {exc}")
    finally:
        log.removeHandler(handler)
    return [Finding("yourdfpy", str(path), " ".join(r.split())) for r in records]


def warn_findings(text: str, path: Path, package_dirs: Sequence[str], locked: list[str]) -> None:
    """Raise or warn on load: `ModelError` for mimic or immovable joints, else `ModelWarning`.

    Unlocked mimic joints and joints with equal or inverted limits are a `ModelError`; every
    other finding of `check_urdf_text` is a `ModelWarning`.
    """
    mimic = {j: f for j, f in mimic_joints(text).items() if j not in locked}
    if mimic:
        j, f = next(iter(mimic.items()))
        raise ModelError(
            f"URDF {str(path)!r}: joint {j!r} mimics {f!r} (mimic joints: "
            f"{', '.join(mimic)}); pegasus has no coupled joints: lock them with "
            f"locked_joints={sorted(mimic)!r}, or make them fixed in the URDF"
        )
    findings = check_urdf_text(text, source=str(path), base_dir=path.parent,
                               package_dirs=package_dirs)
    # a joint that cannot move (equal or inverted limits) would be controlled as if it could
    frozen = [f for f in findings if f.kind == "limits" and f.element not in locked]
    if frozen:
        names = sorted(f.element for f in frozen)
        raise ModelError(
            f"URDF {str(path)!r}: {frozen[0]}; or lock it with locked_joints={names!r}"
        )
    for finding in findings:
        if finding.kind not in ("mimic", "limits"):
            warnings.warn(f"URDF {str(path)!r}: {finding}", ModelWarning, stacklevel=3)
