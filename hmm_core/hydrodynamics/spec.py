"""The ``[hydrodynamics]`` table of a model file, as data (a leaf: imports nothing of the
package, so that ``hmm_core.problem.model`` can hold it; ``hmm_core.hydrodynamics.cummins`` uses it)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

#: default error bound of the radiation fit (max |K_fit − K| per entry, fraction of its peak)
FIT_TOLERANCE = 0.003


@dataclass(frozen=True)
class HydroSpec:
    """The ``[hydrodynamics]`` table of a model (docs/inputs.md).

    database      : the BEM database of body 1 (``validation/hydro.py`` writes it), a path
    added_mass    : A∞ in the engines' mass matrices
    radiation     : the radiation memory (state-space fit of K(t))
    fit_tolerance : the fit's error bound, fraction of each kernel entry's peak
    hulls         : a multi-hull database's hulls to use, by body name (None: all); the
                    others keep the quasi-static model (their blocks and couplings dropped)
    """

    database: Path
    added_mass: bool = True
    radiation: bool = True
    fit_tolerance: float = FIT_TOLERANCE
    hulls: tuple | None = None
