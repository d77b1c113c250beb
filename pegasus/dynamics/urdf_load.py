"""Reading a URDF into a Pinocchio model, and reducing a model by its locked joints.

The text is checked before Pinocchio parses it (well-formed XML, known joint types, finite
numbers in every ``<origin>``, ``<axis>``, ``<limit>``, ``<mass>`` and ``<inertia>``), so a
bad file gives a `ModelError` naming the tag instead of a crash or NaN dynamics; Pinocchio's
own complaints are captured and logged.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pegasus.dynamics.joint_locking import (
    lock_error,
)
from pegasus.errors import (
    ModelError,
)

FloatArray = NDArray[np.float64]

_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


# The logger keeps the name it had when this code lived in pegasus.dynamics.model.
logger = logging.getLogger("pegasus.dynamics.model")
logger.addHandler(logging.NullHandler())


def _parse_urdf(text: str, source: str) -> Any:
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"URDF {source!r} is not well-formed XML: {exc}") from None
    if root.tag != "robot":
        raise ModelError(f"URDF {source!r} has root <{root.tag}>; a URDF's root is <robot>")
    if not root.findall("link"):
        raise ModelError(f"URDF {source!r} has no <link>; add at least one link")
    _check_urdf_tree(root, source)
    for mass in root.iter("mass"):
        try:
            val = float(mass.get("value", "nan"))
        except ValueError:
            val = float("nan")
        if not np.isfinite(val) or val < 0:
            raise ModelError(
                f"URDF {source!r} has <mass value={mass.get('value')!r}>; masses must be "
                "finite and >= 0"
            )
    captured = ""
    try:
        with _captured_stderr() as err:
            try:
                model = pin.buildModelFromXML(text)
            finally:
                captured = err()
        if captured.strip():
            logger.warning("URDF %r: %s", source, " ".join(captured.split()))
        return model
    except (RuntimeError, ValueError, IndexError, KeyError) as exc:
        lines = [ln.strip() for ln in (captured + "\n" + str(exc)).splitlines()]
        why = [ln.removeprefix("Error:").strip() for ln in lines if ln and "at line" not in ln]
        msg = why[0] if why else type(exc).__name__
        raise ModelError(f"Pinocchio cannot build a model from URDF {source!r}: {msg}") from None


@contextlib.contextmanager
def _captured_stderr() -> Iterator[Callable[[], str]]:
    """Capture what C++ code (urdfdom) writes to file descriptor 2 (keeps the CLI one line)."""
    import tempfile

    try:
        if sys.stderr is not None:
            sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # no usable fd 2: capture nothing
        yield lambda: ""
        return
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        text: list[str] = []

        def read() -> str:
            if not text:
                os.dup2(saved, 2)
                tmp.seek(0)
                text.append(tmp.read().decode("utf-8", "replace"))
            return text[0]

        try:
            yield read
        finally:
            read()
            os.close(saved)


def _floats(el: Any, attr: str, count: int, where: str) -> list[float] | None:
    raw = el.get(attr)
    if raw is None:
        return None
    try:
        vals = [float(x) for x in raw.split()]
    except ValueError:
        vals = []
    if len(vals) != count or not all(np.isfinite(vals)):
        raise ModelError(f"{where}: {attr}={raw!r} must be {count} finite numbers")
    return vals


def _check_urdf_tree(root: Any, source: str) -> None:
    """Names unique, joints typed and linking existing links, one tree, finite numbers."""
    links = [link.get("name") for link in root.findall("link")]
    if any(not name for name in links):
        raise ModelError(f"URDF {source!r} has a <link> without a name")
    dup = sorted({name for name in links if links.count(name) > 1})
    if dup:
        raise ModelError(f"URDF {source!r} defines link {dup[0]!r} more than once")
    names: set[str] = set()
    parent_of: dict[str, str] = {}
    for joint in root.findall("joint"):
        jname = joint.get("name")
        where = f"URDF {source!r}, joint {jname!r}"
        if not jname:
            raise ModelError(f"URDF {source!r} has a <joint> without a name")
        if jname in names:
            raise ModelError(f"URDF {source!r} defines joint {jname!r} more than once")
        names.add(jname)
        jtype = joint.get("type")
        if jtype not in _JOINT_TYPES:
            raise ModelError(
                f"{where} has type {jtype!r}; valid types: {', '.join(_JOINT_TYPES)}"
            )
        ends = {}
        for tag in ("parent", "child"):
            el = joint.find(tag)
            link = None if el is None else el.get("link")
            if not link:
                raise ModelError(f"{where} has no <{tag} link=...>")
            if link not in links:
                raise ModelError(f"{where}: its {tag} link {link!r} is not defined")
            ends[tag] = link
        if ends["parent"] == ends["child"]:
            raise ModelError(f"{where} has the same parent and child link {ends['child']!r}")
        if ends["child"] in parent_of:
            raise ModelError(
                f"{where}: link {ends['child']!r} is already the child of another joint; a "
                "URDF is a tree (each link has at most one parent joint)"
            )
        parent_of[ends["child"]] = ends["parent"]
        for el in joint.findall("origin"):
            _floats(el, "xyz", 3, where)
            _floats(el, "rpy", 3, where)
        for el in joint.findall("axis"):
            axis = _floats(el, "xyz", 3, where)
            if axis is not None and not np.linalg.norm(axis) > 1e-9:
                raise ModelError(f"{where} has a zero <axis>; give a direction")
        for el in joint.findall("limit"):
            for attr in ("lower", "upper", "effort", "velocity"):
                _floats(el, attr, 1, where)
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        # with one parent per link, no root means a cycle; several roots: a disconnected link
        what = "a cycle of joints" if not roots else f"several root links {roots[:5]}"
        raise ModelError(f"URDF {source!r} is not one tree: it has {what}")
    for link in links:  # cycles not through the root: walk up at most len(links) steps
        seen = 0
        cur = link
        while cur in parent_of:
            cur = parent_of[cur]
            seen += 1
            if seen > len(links):
                raise ModelError(f"URDF {source!r} has a cycle of joints through {link!r}")
    for inertial in root.iter("inertial"):
        for el in inertial.findall("origin"):
            _floats(el, "xyz", 3, f"URDF {source!r}, <inertial>")
            _floats(el, "rpy", 3, f"URDF {source!r}, <inertial>")
        for el in inertial.findall("inertia"):
            for attr in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                _floats(el, attr, 1, f"URDF {source!r}, <inertia>")


def _lock(model: Any, locked_joints: Sequence[str]) -> Any:
    if not locked_joints:
        return model
    ids = _joint_ids(model, locked_joints)
    try:
        return pin.buildReducedModel(model, ids, pin.neutral(model))
    except (ValueError, RuntimeError) as exc:
        raise lock_error(locked_joints, exc) from None


def _lock_with_geometry(
    model: Any, locked_joints: Sequence[str], visual: Any, collision: Any
) -> tuple[Any, Any, Any]:
    ids = _joint_ids(model, locked_joints)
    q0 = pin.neutral(model)
    try:
        reduced, geoms = pin.buildReducedModel(model, [visual, collision], ids, q0)
    except (ValueError, RuntimeError) as exc:
        raise lock_error(locked_joints, exc) from None
    return reduced, geoms[0], geoms[1]


def _joint_ids(model: Any, names: Sequence[str]) -> list[int]:
    ids = []
    for n in names:
        if not model.existJointName(n):
            raise ModelError(
                f"cannot lock joint {n!r}: not in the model; joints: "
                f"{', '.join(list(model.names)[1:])}"
            )
        ids.append(int(model.getJointId(n)))
    return ids
