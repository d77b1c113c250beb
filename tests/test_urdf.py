"""The bundled Pegasus URDF carries Table 1 exactly (parsed independently with yourdfpy)."""

from __future__ import annotations

import numpy as np
import yourdfpy

from pegasus.dynamics.pegasus_arm import TABLE1, pegasus_urdf_path


def _urdf() -> yourdfpy.URDF:
    return yourdfpy.URDF.load(str(pegasus_urdf_path()), load_meshes=False)


def test_links_and_joints():
    """Three revolute joints waist/shoulder/elbow in a chain, plus a fixed spring-tip frame."""
    u = _urdf()
    assert set(u.link_map) == {
        "base_link",
        "waist_link",
        "link1",
        "link2",
        "spring_tip",
    }
    kinds = {name: j.type for name, j in u.joint_map.items()}
    assert kinds == {
        "waist": "revolute",
        "shoulder": "revolute",
        "elbow": "revolute",
        "spring_mount": "fixed",
    }
    chain = [(j.parent, j.child) for j in u.joint_map.values()]
    assert ("base_link", "waist_link") in chain and ("waist_link", "link1") in chain
    assert ("link1", "link2") in chain and ("link2", "spring_tip") in chain


def test_axes_and_lengths():
    """Waist about +z; shoulder and elbow about -y (positive raises); l1, l2 from Table 1."""
    u = _urdf()
    np.testing.assert_array_equal(u.joint_map["waist"].axis, [0, 0, 1])
    np.testing.assert_array_equal(u.joint_map["shoulder"].axis, [0, -1, 0])
    np.testing.assert_array_equal(u.joint_map["elbow"].axis, [0, -1, 0])
    np.testing.assert_allclose(u.joint_map["elbow"].origin[:3, 3], [TABLE1.l1, 0, 0], atol=0)
    np.testing.assert_allclose(u.joint_map["spring_mount"].origin[:3, 3], [TABLE1.l2, 0, 0], atol=0)


def test_inertial_parameters():
    """Masses, centres of mass and inertias are Table 1's (notes E8 assignment)."""
    u = _urdf()
    l1, l2 = u.link_map["link1"].inertial, u.link_map["link2"].inertial
    assert l1.mass == TABLE1.m1 and l2.mass == TABLE1.m2
    np.testing.assert_allclose(l1.origin[:3, 3], [TABLE1.lc1, 0, 0], atol=0)
    np.testing.assert_allclose(l2.origin[:3, 3], [TABLE1.lc2, 0, 0], atol=0)
    # axial moment 1e-12 kg m^2 instead of the slender rod's 0 (every moment > 0, see the URDF)
    np.testing.assert_allclose(np.diag(l1.inertia), [1e-12, TABLE1.I2, TABLE1.I2], atol=0)
    np.testing.assert_allclose(np.diag(l2.inertia), [1e-12, TABLE1.I3, TABLE1.I3], atol=0)
    waist = u.link_map["waist_link"].inertial
    assert waist.inertia[2, 2] == TABLE1.I1
    # only izz enters the waist's dynamics; ixx = iyy = izz make the tensor a real body's
    np.testing.assert_array_equal(np.diag(waist.inertia), [TABLE1.I1] * 3)


def test_visual_geometry_present():
    """Each moving link has coloured primitive visuals so a viewer shows an arm."""
    u = _urdf()
    for name in ("base_link", "waist_link", "link1", "link2", "spring_tip"):
        vis = u.link_map[name].visuals
        assert vis, name
        for v in vis:
            assert v.geometry.cylinder is not None or v.geometry.box is not None
            assert v.material is not None


def test_header_comment_states_provenance_units_frames():
    """The file begins with a comment giving provenance, units and frames."""
    text = pegasus_urdf_path().read_text()
    head = text[: text.index("<robot")]
    for word in ("Table 1", "Units", "Frames", "ABSOLUTE", "spring_tip"):
        assert word in head
