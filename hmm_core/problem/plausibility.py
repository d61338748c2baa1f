"""Notes on a model that floats but looks implausible (a unit slip: masses in tonnes, lengths
in mm): never errors, the model still runs (docs/inputs.md, "Plausibility notes").

Computed at the stowed floating equilibrium (q = 0):

* **draft** below :data:`MIN_DRAFT_FRACTION` (1 %) of the base hull's height;
* **displacement**: the mass is below :data:`MIN_DISPLACEMENT_FRACTION` (1 %) of the
  displacement of every hull fully submerged (``ρ_water · Σ length · area``) — the system
  floats with its hulls almost entirely above the water;
* **natural periods** of heave and roll outside :data:`PERIOD_RANGE` (0.3–60 s), from the
  undamped one-degree-of-freedom estimates ``T = 2π √(M / C)`` without added mass:
  heave ``M`` = total mass, ``C`` = ∂(buoyancy − weight)/∂heave; roll ``M`` = the
  system's moment of inertia about its centre of mass, ``C`` = the roll stiffness about
  it (both stiffnesses by central differences of the exact hydrostatics,
  :func:`hmm_core.hydrodynamics.database.hydrostatic_stiffness`). A stiffness ≤ 0 is noted as such.
"""
from __future__ import annotations

import math

import numpy as np

#: a draft below this fraction of the base hull's height is noted
MIN_DRAFT_FRACTION = 0.01
#: a mass below this fraction of the fully submerged hulls' displacement is noted
MIN_DISPLACEMENT_FRACTION = 0.01
#: natural periods (s) of heave and roll outside this range are noted
PERIOD_RANGE = (0.3, 60.0)

_HINT = "units slipped (masses in tonnes instead of kg, lengths in mm instead of m)?"


def natural_periods(model, equilibrium=None) -> dict:
    """``{"heave": T, "roll": T}`` (s) of the stowed system, undamped, without added mass
    (``nan`` where the stiffness is not positive). See the module docstring."""
    from hmm_core.hydrodynamics.database import hydrostatic_stiffness, rigid_body_mass_matrix
    from hmm_core.loads.hydrostatics import solve_equilibrium, static_states

    eq = solve_equilibrium(model) if equilibrium is None else equilibrium
    pose = (0.0, eq.y, eq.theta)
    s = static_states(model, pose)
    m = np.array([b.mass for b in model.bodies])
    G = (m[:, None] * s.com).sum(axis=0) / m.sum()
    C = hydrostatic_stiffness(model, G, base_pose=pose)
    M = rigid_body_mass_matrix(model, G, base_pose=pose)
    out = {}
    for name, i in (("heave", 1), ("roll", 2)):
        out[name] = (2.0 * math.pi * math.sqrt(M[i, i] / C[i, i]) if C[i, i] > 0.0
                     else float("nan"))
    return out


def plausibility_notes(model, equilibrium=None) -> list[str]:
    """One line per implausible property of ``model`` at its stowed equilibrium (empty when
    nothing looks wrong). Each line names the model file and the quantity."""
    from hmm_core.loads.hydrostatics import solve_equilibrium

    eq = solve_equilibrium(model) if equilibrium is None else equilibrium
    name = getattr(model, "source", "model")
    notes = []
    base = model.bodies[0]
    if base.hull is not None:
        height = float(np.ptp(base.hull[:, 1]))
        if height > 0.0 and eq.draft < MIN_DRAFT_FRACTION * height:
            notes.append(f"{name}: the draft at rest is {eq.draft * 1e3:.3g} mm, "
                         f"{100 * eq.draft / height:.2g} % of the base hull's height "
                         f"({height:g} m): {_HINT}")
    volume = sum(b.length * b.hull_area for b in model.bodies if b.hull is not None)
    full = model.environment.rho_water * volume
    if full > 0.0 and model.total_mass < MIN_DISPLACEMENT_FRACTION * full:
        notes.append(f"{name}: the mass ({model.total_mass:.4g} kg) is "
                     f"{100 * model.total_mass / full:.2g} % of the hulls' displacement when "
                     f"fully submerged ({full:.4g} kg): it floats almost entirely above the "
                     f"water; {_HINT}")
    lo, hi = PERIOD_RANGE
    try:
        periods = natural_periods(model, eq)
    except Exception:  # noqa: BLE001 - a note, never an error: no periods, no period note
        periods = {}
    for dof, T in periods.items():
        if math.isnan(T):
            notes.append(f"{name}: no restoring {dof} stiffness at rest (the {dof} natural "
                         "period is undefined)")
        elif not lo <= T <= hi:
            notes.append(f"{name}: the undamped {dof} natural period at rest is {T:.3g} s, "
                         f"outside {lo:g}-{hi:g} s: {_HINT}")
    return notes
