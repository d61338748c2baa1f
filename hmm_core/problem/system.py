"""``System``: one model, one scenario, their loads and the stowed equilibrium."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from hmm_core.loads.hydrostatics import Equilibrium, solve_equilibrium
from hmm_core.loads.common import Loads, LoadSwitches
from hmm_core.problem.model import Model, load_model
from hmm_core.problem.errors import InputError
from hmm_core.problem.scenario import RunLimits, Scenario, check_run_size, check_scenario, load_scenario
from hmm_core.problem.shipped import resolve_model, resolve_scenario
from hmm_core.problem.tomlio import suggest
from hmm_core.loads.wind import ARFitError, WindSeries


def configuration_offset(schedule, q_config, t_end: float) -> float:
    """The largest angle (degrees) by which any joint is away from ``q_config`` (rad) during
    ``[0, t_end]``: at t = 0, at every stage's start and end, and at the run's end (a joint's
    angle is monotonic within a stage and constant between stages)."""
    times = {0.0, float(t_end)}
    for st in schedule.stages:
        times.update(t for t in (st.start, st.end) if 0.0 <= t <= t_end)
    worst = 0.0
    for t in sorted(times):
        q = schedule.reference(t)[0]
        worst = max(worst, float(np.max(np.abs(q[1:] - np.asarray(q_config)[1:]),
                                        initial=0.0)))
    return float(np.degrees(worst))


class System:
    """The problem every engine solves (docs/model.md §2–7).

    Attributes
    ----------
    model : Model
    scenario : Scenario
    equilibrium : Equilibrium at the start: of the stowed system (q = 0), or of the system
        held at the scenario's start angles (``start = "spread"``, ``start_joints_deg``)
    stowed_equilibrium : Equilibrium of the stowed system (the single-hull BEM database's)
    GM : float, m — metacentric height used by the wave torque (scenario override, or of the
        start equilibrium)
    loads : Loads — the common load interface
    initial_base_state : (6,) ``[x, y, θ, ẋ, ẏ, θ̇]`` of the base frame origin at t = 0
    """

    def __init__(self, model: Model, scenario: Scenario, switches: LoadSwitches = LoadSwitches(),
                 limits: RunLimits | None = None):
        """Check ``scenario`` against ``model``, refuse a run beyond ``limits``, solve the
        stowed equilibrium, build the wind series and the loads.

        ``limits`` (a :class:`~hmm_core.problem.scenario.RunLimits`) defaults to
        :func:`hmm_core.problem.scenario.default_limits`. Every problem with the input
        is a one-line :class:`~hmm_core.problem.errors.InputError`.
        """
        if not isinstance(model, Model):
            raise TypeError(f"System needs a hmm_core.Model, got {type(model).__name__}")
        if not isinstance(scenario, Scenario):
            raise TypeError(f"System needs a hmm_core.Scenario, got {type(scenario).__name__}")
        check_scenario(scenario, model)
        check_run_size(scenario, model, limits)
        self.model = model
        self.scenario = scenario
        self.limits = limits
        #: the stowed equilibrium (q = 0); a run that starts elsewhere (``scenario.start``)
        #: starts at rest at the equilibrium of its held joints, ``equilibrium``
        self.stowed_equilibrium: Equilibrium = solve_equilibrium(model)
        held = scenario.schedule.held
        self.equilibrium: Equilibrium = (solve_equilibrium(model, held) if np.any(held)
                                         else self.stowed_equilibrium)
        env = model.environment
        waves = scenario.waves
        self.GM = self.equilibrium.GM if waves is None or waves.GM is None else waves.GM
        amp, period = 0.0, 1.0
        #: the time-domain hydrodynamics of the base hull (hmm_core.hydrodynamics.cummins), None without
        self.hydro = None
        if model.hydrodynamics is not None:
            from hmm_core.hydrodynamics.cummins import BaseHydro, PeriodOutsideGrid

            try:
                self.hydro = BaseHydro(model.hydrodynamics, model, self.stowed_equilibrium,
                                       waves)
            except PeriodOutsideGrid as exc:   # (a damaged grid is the database's error)
                raise InputError(scenario.source, "waves.period", exc.expected,
                                 waves.period) from None
        #: how far the run's joints go from the configuration the BEM database was computed
        #: for (degrees, the largest over the joints and the run), when more than 1°; else None
        self.configuration_offset = None
        if self.hydro is not None:
            off = configuration_offset(scenario.schedule, self.hydro.q_config, scenario.t_end)
            if off > 1.0:
                self.configuration_offset = off
        if waves is not None and waves.height > 0.0 and waves.excitation != "bem":
            lam = env.g * waves.period ** 2 / (2.0 * np.pi)
            alpha0 = np.pi * waves.height / lam
            amp = model.total_mass * env.g * self.GM * alpha0
            period = waves.period
            if not np.isfinite(amp):
                raise InputError(scenario.source, "waves", "a wave torque amplitude that is a "
                                 f"finite number (D g GM alpha0 = {amp:.3g} N m)")
        wind = None
        if scenario.wind is not None:
            try:
                wind = WindSeries(scenario.wind.mean_speed, scenario.wind.fluctuating,
                                  scenario.t_end)
            except ARFitError as exc:
                raise InputError(scenario.source, "wind.fluctuating", "a fit",
                                 message="wind.fluctuating: v10, dt, order: no usable AR model "
                                 f"of the Davenport spectrum ({exc}); raise "
                                 "wind.fluctuating.dt or lower wind.fluctuating.order") from None
        self.wind = wind
        self.loads = Loads(model, wind=wind, wave_amplitude=amp, wave_period=period,
                           switches=switches, hydro=self.hydro,
                           wave_shared=waves is not None and waves.excitation == "eq25-shared",
                           wind_shielding=scenario.wind is not None and scenario.wind.shielding)
        self.initial_base_state = np.array([0.0, self.equilibrium.y, self.equilibrium.theta,
                                            0.0, 0.0, 0.0])

    @classmethod
    def from_files(cls, model_path, scenario_path, switches: LoadSwitches = LoadSwitches(),
                   limits: RunLimits | None = None):
        """Load and validate both files; every problem is a one-line ``InputError``.

        Either may be the name of a shipped file instead of a path:
        ``System.from_files("paper_4body", "static-seq-15")`` (:mod:`hmm_core.problem.shipped`).
        """
        model = load_model(resolve_model(model_path))
        scenario = load_scenario(resolve_scenario(scenario_path), model)
        return cls(model, scenario, switches, limits)

    def with_loads(self, **switches) -> "System":
        """A shallow copy whose loads have some switched off (``gravity=False``, …)."""
        new = System.__new__(System)
        new.__dict__.update(self.__dict__)
        new.loads = self.loads.with_switches(**switches)
        return new

    def with_scenario(self, **changes) -> "System":
        """A new System with scenario fields replaced (``dt=…``, ``t_end=…``).

        The new scenario is checked like a file (``dt > 0``, ``output_dt`` a
        multiple of ``dt``, the run size, …); errors name the scenario's file
        with the fields changed in code. Everything derived from the scenario
        (wind series, wave torque) is rebuilt; the load switches and limits
        are kept.
        """
        fields = [f.name for f in dataclasses.fields(Scenario)]
        for k in changes:
            if k not in fields:
                close = suggest(k, fields)
                raise InputError(self.scenario.source, None, "a Scenario field",
                                 message=f"with_scenario: unknown scenario field {k!r} ("
                                 + (f"did you mean {close!r}?)" if close else
                                    "fields: " + ", ".join(fields) + ")"))
        if "source" not in changes:
            base, _, done = self.scenario.source.partition(" (changed in code: ")
            names = [n for n in done.rstrip(")").split(", ") if n]
            names += [k for k in changes if k not in names]
            changes["source"] = f"{base} (changed in code: {', '.join(names)})"
        new = dataclasses.replace(self.scenario, **changes)
        return System(self.model, new, self.loads.switches, self.limits)

    def packed_case(self):
        """``(stages (S, 4), par (C_SIZE,), wind values (L,))``: the scenario and its loads as
        the compiled kernels take them (hmm_core.compiled.layout), ``par[C_PROFILE]`` set from the
        schedule. A fresh ``par`` each call; ``stages`` and ``values`` are shared, never written."""
        from hmm_core.compiled.layout import C_PROFILE

        par, values = self.loads.packed
        par = par.copy()
        par[C_PROFILE] = self.scenario.schedule.profile_code
        return self.scenario.schedule.packed, par, values

    def base_com(self, base_state):
        """World position of the base COM for a base state (m)."""
        x, y, th = base_state[0], base_state[1], base_state[2]
        c, s = np.cos(th), np.sin(th)
        cx, cy = self.model.bodies[0].com
        return np.array([x + c * cx - s * cy, y + s * cx + c * cy])

    @property
    def name(self) -> str:
        return self.scenario.name

    def __repr__(self):
        return (f"System(model={Path(self.model.source).name!r}, scenario={self.scenario.name!r}, "
                f"n={self.model.n})")
