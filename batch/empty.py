"""Why a synthesis gave no grasps, in words a user can act on.

A mesh exported in millimetres and read as metres is a 100 m object: no parallel-jaw
line fits it and synthesis returns nothing, which is a correct answer to the wrong
question. The run records such an object as complete (its inputs did not change, so a
rerun would give the same) but warns, with the reason: the units its extent suggests, or
that the jaws cannot open across it.
"""

from __future__ import annotations

import numpy as np

#: the meshes' units and their size in metres (as graspq.meshes.loading reads them)
UNIT_M = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
#: the longest side of a graspable object, m
PLAUSIBLE = (0.01, 1.5)


def suggested_units(extents_m, units: str, scale: float = 1.0) -> str | None:
    """The unit in which the mesh's longest side would be a graspable size, when the
    unit it was read in does not make it one (None: the size is plausible, or no unit helps).

    >>> suggested_units([108.9, 178.4, 36.7], "m")
    'mm'
    >>> suggested_units([0.109, 0.178, 0.037], "m") is None
    True
    >>> suggested_units([0.000109, 0.000178, 0.000037], "mm")
    'm'
    """
    longest = float(np.max(extents_m))
    lo, hi = PLAUSIBLE
    if lo <= longest <= hi:
        return None
    raw = longest / (UNIT_M[units] * scale)  # the file's own numbers
    for u in ("mm", "cm", "m", "in"):
        if u != units and lo <= raw * UNIT_M[u] * scale <= hi:
            return u
    return None


def empty_reason(extents_m, units: str, scale: float, max_opening: float | None,
                 candidates: int | None) -> dict:
    """``{"reason", "message"}`` for a synthesis that returned no grasp: a suspect unit
    (``units_suspect``), jaws that cannot open across the object (``too_wide_for_gripper``),
    or none found (``no_grasp_found``).

    >>> empty_reason([108.9, 178.4, 36.7], "m", 1.0, 0.08, 0)["reason"]
    'units_suspect'
    >>> empty_reason([0.3, 0.4, 0.2], "m", 1.0, 0.08, 0)["message"]
    'no grasps: no antipodal line fits the gripper: the narrowest side of the mesh is 0.2 m, wider than its 0.08 m opening'
    """
    ext = np.asarray(extents_m, float)
    size = " x ".join(f"{e:.3g}" for e in ext)
    unit = suggested_units(ext, units, scale)
    if unit is not None:
        return {"reason": "units_suspect", "message": (
            f"no grasps: read in {units}, the mesh is {size} m; its extent suggests {unit} "
            f"(give units {unit})" + ("" if max_opening is None else
                                      f"; no antipodal line fits the gripper's {max_opening:g} m opening"))}
    if max_opening is not None and float(ext.min()) > max_opening:
        return {"reason": "too_wide_for_gripper", "message": (
            f"no grasps: no antipodal line fits the gripper: the narrowest side of the mesh is "
            f"{ext.min():.3g} m, wider than its {max_opening:g} m opening")}
    tried = "" if candidates is None else f" among {candidates} candidates"
    return {"reason": "no_grasp_found", "message": f"no grasps: synthesis found no grasp{tried} (mesh {size} m)"}
