"""MJCF of the 3-DOF Pegasus arm (Table 1), dynamically equal to urdf/pegasus.urdf.

Used by benchmarks/bench_mujoco.py. Same tree and joint conventions as the URDF:

* waist (q1): hinge about +z of the world, at the origin.
* shoulder (q2): hinge about -y of the waist body, at the origin.
* elbow (q3 - q2): hinge about -y of link 1, at x = l1 of link 1 (RELATIVE angle, as the URDF;
  the paper's absolute q3 is mapped by q_urdf = T q in the benchmark).
* site ``spring_tip`` at x = l2 of link 2: the point that touches the wall.

Inertias: links 1 and 2 as the URDF (COM at lc on the link's x axis, central inertia I about y
and z); the URDF's axial inertia 0 is 1e-13 kg m^2 here (MuJoCo requires every principal inertia
of a moving body > mjMINVAL = 1e-15), a change of at most 1e-13 kg m^2 in M(q).
The waist body carries I1 about z; the URDF gives it ixx = iyy = 0 and mass 0, which MuJoCo
rejects (inertia triangle inequality, zero mass of a moving body), so here ixx = iyy = I1 / 2
and mass 1e-6 kg at the origin: both are dynamically inert, because the waist body only ever
rotates about z through its own centre of mass (the mass never moves, and only izz enters its
kinetic energy). bench_mujoco.py checks M(q) and the bias forces against Pinocchio (measured:
M within 2e-13 kg m^2, bias forces within 4e-12 N m).

No joint damping, armature, friction loss or limits; no geoms (nothing to collide), contacts
disabled anyway: the wall is the paper's spring, applied through qfrc_applied by the benchmark.
Gravity 9.80665 m/s^2 along -z.
"""

from __future__ import annotations

from pegasus.dynamics.pegasus_arm import TABLE1, PegasusParameters

WAIST_MASS = 1e-6  # [kg], inert (see module docstring)
AXIAL = 1e-13  # [kg m^2], axial inertia of the rods (URDF: 0; MuJoCo needs > 1e-15)


def pegasus_mjcf(
    timestep: float = 1e-4, integrator: str = "implicitfast", p: PegasusParameters = TABLE1
) -> str:
    """The MJCF text of the arm with the given time step [s] and MuJoCo integrator name."""
    return f"""<mujoco model="pegasus">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{timestep!r}" gravity="0 0 {-p.g!r}" integrator="{integrator}">
    <flag contact="disable"/>
  </option>
  <default>
    <joint type="hinge" damping="0" armature="0" frictionloss="0" limited="false"/>
  </default>
  <worldbody>
    <body name="waist_link" pos="0 0 0">
      <joint name="waist" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{WAIST_MASS!r}"
                diaginertia="{p.I1 / 2!r} {p.I1 / 2!r} {p.I1!r}"/>
      <body name="link1" pos="0 0 0">
        <joint name="shoulder" axis="0 -1 0"/>
        <inertial pos="{p.lc1!r} 0 0" mass="{p.m1!r}" diaginertia="{AXIAL!r} {p.I2!r} {p.I2!r}"/>
        <body name="link2" pos="{p.l1!r} 0 0">
          <joint name="elbow" axis="0 -1 0"/>
          <inertial pos="{p.lc2!r} 0 0" mass="{p.m2!r}" diaginertia="{AXIAL!r} {p.I3!r} {p.I3!r}"/>
          <site name="spring_tip" pos="{p.l2!r} 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
