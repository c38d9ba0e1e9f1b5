"""Righting manoeuvres: segments that put a fallen robot back on three tips (Fig. 9A).

A fallen robot rests on fewer than three tips, or with its up tip low (executor.run.observe):
its limbs are bent (a segment cut mid-tumble, bends held on relief). The geometry that the
executor relies on: a tetrahedron of straight limbs whose hub lies inside the hull of its tips
can only come to rest on three tips (the hub sits in the hull, so the lowest face of the hull
is a triangle of tips). So the manoeuvres are:

1. ``relax``: every limb straightened (from wherever the backend holds it, at the backend's
   entry ramp rate) and held ``hold_s``, then the move's settle: the robot tumbles back onto
   the three tips of its lowest hull face;
2. ``curl`` (when relaxing left it caught, e.g. a limb across a bump): every limb curled to
   ``curl_rad`` in its own x direction over ``ramp_s``, held, and straightened again, which
   rolls the hub off whatever holds it before it settles on three tips.

Each is a Segment of kind ``tumble`` whose move is ``{"type": "righting", "manoeuvre": ...}``;
its start and end states are the executor's best guess (the backend does not read them).
"""

from __future__ import annotations

import numpy as np

from executor.robot.kinematics import muscle_lengths
from executor.robot.model import RobotModel
from executor.wire import protocol
from lattice_planner.errors import BadInput
from lattice_planner.lattice import Lattice, State

MANOEUVRES = ("relax", "curl")
SAMPLE_HZ = 50.0


def _profile(manoeuvre: str, *, hold_s: float, ramp_s: float, curl_rad: float) -> tuple:
    """(t_s, phi per sample) of one manoeuvre (the same bend on all four limbs)."""
    if manoeuvre == "relax":
        t = np.linspace(0.0, hold_s, max(2, int(hold_s * SAMPLE_HZ) + 1))
        return t, np.zeros_like(t)
    n = max(2, int(ramp_s * SAMPLE_HZ))
    up = np.linspace(0.0, ramp_s, n)
    rise = curl_rad * (0.5 - 0.5 * np.cos(np.pi * up / ramp_s))
    t = np.concatenate([up, ramp_s + hold_s + up, [2 * ramp_s + 2 * hold_s]])
    phi = np.concatenate([rise, rise[::-1], [0.0]])
    return t, phi


def righting_segment(
    *,
    run_id: str,
    index: int,
    guess: State,
    manoeuvre: str,
    lattice: Lattice,
    robot: RobotModel,
    hold_s: float = 1.0,
    ramp_s: float = 0.6,
    curl_rad: float = 2.0,
    settle_s: float = 1.0,
    robot_id: str = protocol.DEFAULT_ROBOT,
) -> protocol.Segment:
    """One righting manoeuvre as a Segment (see the module's text)."""
    if manoeuvre not in MANOEUVRES:
        raise BadInput(
            f"righting manoeuvre must be one of {', '.join(MANOEUVRES)}, got {manoeuvre!r}"
        )
    if not 0.0 < curl_rad <= robot.bend_limit_rad:
        raise BadInput(f"curl_rad must be in (0, {robot.bend_limit_rad:.3f}], got {curl_rad}")
    t, phi1 = _profile(manoeuvre, hold_s=hold_s, ramp_s=ramp_s, curl_rad=curl_rad)
    phi = np.repeat(phi1[:, None], 4, axis=1)
    theta = np.zeros_like(phi)
    lengths = muscle_lengths(theta, phi, radius_m=robot.limb_radius_m).reshape(len(t), 12)
    return protocol.Segment(
        robot=protocol.validate_robot(robot_id),
        run_id=run_id,
        segment_id=f"{run_id}-{index:04d}",
        index=index,
        kind="tumble",
        move={"type": "righting", "manoeuvre": manoeuvre},
        start_state=list(guess.as_tuple()),
        end_state=list(guess.as_tuple()),
        lattice=protocol.LatticeMsg(**lattice.to_json()),
        roles=["righting"] * 4,
        gamma_rad=[0.0] * 4,
        frequency_hz=1.0 / float(t[-1]),
        settle_s=settle_s,
        t_s=t.tolist(),
        theta_rad=theta.tolist(),
        phi_rad=phi.tolist(),
        l_m=lengths.tolist(),
    )


def manoeuvre_for(attempt: int) -> str:
    """The first attempt relaxes; later ones curl and relax."""
    return "relax" if attempt == 0 else "curl"
