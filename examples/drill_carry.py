"""Worked example (docs/dynamics.md): carry the YCB power drill sideways with a parallel-jaw grasp.

1. Load ``ycb_power_drill.obj`` (metres) and take its mass from the YCB data
   (``ycb_mass.json``: 0.895 kg); uniform density over the mesh's volume gives the inertia.
2. Synthesize parallel-jaw grasps (seed 0, robust_epsilon ranking, pose perturbations)
   and take the best one; each jaw's contact patch becomes one soft finger at the patch
   centroid (its mean inward normal, gamma = 2 mu a / 3 of the disc of the patch's area).
3. Grip forces to accelerate the drill at 3 m/s^2 sideways (world +x, drill upright:
   object frame = world frame, gravity -z), minimum total normal force; the split into
   the manipulating and the internal part.
4. The largest sideways acceleration the grasp sustains at 70 N per finger: one SOCP,
   checked against the cvxpy reference and a bisection over feasibility.

Run: ``.venv/bin/python docs/examples/drill_carry.py`` (prints JSON).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from graspq import solvers
from graspq.meshes.loading import load_mesh
from graspq.meshes.mass import rigid_body
from graspq.meshes.synthesis import synthesize_parallel_jaw
from graspq.solvers.dynamics import (
    MotionState,
    acceleration_wrench_rate,
    dynamic_external_wrench,
)
from graspq.solvers.load_limit import max_load

REPO = Path(__file__).resolve().parents[1]
MESHES = REPO.parent / "shared" / "meshes"
F_MAX = 70.0  # N per finger
ACCEL = np.array([3.0, 0.0, 0.0])  # m/s^2, world frame


def bisection(grasp, w0, w1, f_max, tol=1e-7):
    def ok(s):
        return solvers.optimal_forces(grasp, w0 + s * w1, max_normal_force=f_max).status == "optimal"
    lo, hi = 0.0, 1.0
    while ok(hi):
        lo, hi = hi, 2 * hi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return 0.5 * (lo + hi)


def main() -> dict:
    lm = load_mesh(MESHES / "ycb_power_drill.obj", units="m")
    mass = json.loads((MESHES / "ycb_mass.json").read_text())["power_drill"]
    body, approximate = rigid_body(lm, mass=mass)
    d = lm.grasp_defaults()
    syn = synthesize_parallel_jaw(lm.mesh, d["center"], d["torque_scale"], count=10, seed=0,
                                  metric="robust_epsilon")
    p = syn.patches.centroid[0]
    n = np.nanmean(syn.patches.normals[0], axis=1)
    gamma = 2 * syn.friction * np.sqrt(syn.patches.area[0] / np.pi) / 3  # a disc of the patch's area
    grasp = solvers.make_grasp(p, n / np.linalg.norm(n, axis=1, keepdims=True), friction=syn.friction,
                               torsional_friction=gamma, model="soft", **d)

    carry = MotionState(linear_acceleration=ACCEL)
    w = dynamic_external_wrench(body, carry, grasp.center[0])
    w_still = dynamic_external_wrench(body, MotionState(), grasp.center[0])
    r = solvers.optimal_forces(grasp, w)
    still = solvers.optimal_forces(grasp, w_still)

    w0 = w_still
    w1 = acceleration_wrench_rate(body, np.eye(3), ACCEL, grasp.center[0])
    fast = max_load(grasp, w0, w1, F_MAX)
    ref = max_load(grasp, w0, w1, F_MAX, backend="cvxpy")
    bis = bisection(grasp, w0, w1, F_MAX)
    other = {name: max_load(grasp, w0, acceleration_wrench_rate(body, np.eye(3), v, grasp.center[0]), F_MAX).value
             for name, v in {"-x": [-1, 0, 0], "+y": [0, 1, 0], "-y": [0, -1, 0], "+z (up)": [0, 0, 1]}.items()}
    S = solvers.internal_force_basis(grasp)

    def rnd(x, k=4):
        return np.round(np.asarray(x, float), k).tolist()

    return {
        "mesh": "ycb_power_drill.obj", "mass_kg": mass, "mass_properties_approximate": approximate,
        "center_of_mass_m": rnd(body.center_of_mass, 5), "inertia_kg_m2_diag": rnd(np.diag(body.inertia), 7),
        "grasp": {"rank": 0, "positions_m": rnd(p, 4), "inward_normals": rnd(n, 3), "friction": syn.friction,
                  "torsional_friction_m": rnd(gamma, 5),
                  "epsilon_l1": round(float(syn.epsilon_l1[0]), 5),
                  "jaw_axis": rnd((p[1] - p[0]) / np.linalg.norm(p[1] - p[0]), 3)},
        "carry_3_m_s2_sideways": {
            "external_wrench_N_Nm": rnd(w, 4), "status": r.status,
            "normal_forces_N": rnd(r.normal_forces, 3), "sum_normal_N": round(float(r.objective_value), 3),
            "finger_forces_contact_frame": [rnd(x, 3) for x in r.per_contact],
            "manipulating_part": rnd(r.particular, 3), "internal_part": rnd(r.internal, 3),
            "internal_coordinates_f_cl": rnd(r.internal_coordinates, 3), "internal_dim": int(S.shape[1]),
            "slip_margins_N": rnd(r.friction_margins, 3),
            # |G f + w| is rounding noise that differs machine to machine: its bound is shown
            "residual_below_1e-9": bool(r.residual < 1e-9),
            "holding_still_sum_normal_N": round(float(still.objective_value), 3)},
        "max_sideways_acceleration_at_70N_per_finger": {
            "direction": "+x (world)", "socp_clarabel_m_s2": round(fast.value, 6),
            "cvxpy_reference_m_s2": round(ref.value, 6), "bisection_m_s2": round(bis, 6),
            "normal_forces_at_limit_N": rnd(fast.normal_forces, 3), "solve_ms": round(fast.solve_ms, 3),
            "other_directions_m_s2": {k: round(v, 4) for k, v in other.items()}},
    }


def compact(o, indent: int = 0) -> str:
    """JSON with one line per leaf (lists stay on one line)."""
    if not isinstance(o, dict):
        return json.dumps(o)
    pad = "  " * indent
    items = ",\n".join(f"{pad}  {json.dumps(k)}: {compact(v, indent + 1)}" for k, v in o.items())
    return "{\n" + items + "\n" + pad + "}"


if __name__ == "__main__":
    print(compact(main()))
