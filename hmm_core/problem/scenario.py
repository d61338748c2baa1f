"""Scenario files: spreading, waves, wind, time grid (docs/model.md §3–5; docs/inputs.md).

A scenario is read from a TOML file by :func:`load_scenario` (or from parsed
data by :func:`load_scenario_data`) or built in code as ``Scenario(...)``;
either way :func:`check_scenario` holds every check of its values, and
:func:`check_run_size` refuses runs too large to finish (:class:`RunLimits`).
Every bad input is an :class:`~hmm_core.problem.errors.InputError` naming the file
and the key.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hmm_core.problem.errors import SCENARIO_IN_CODE, InputError
from hmm_core.problem.model import Model
from hmm_core.loads.schedule import FORMS, PROFILES, SPREAD_DEG, Schedule, Stage, named_stages
from hmm_core.problem.tomlio import Table, read_toml, suggest
from hmm_core.loads.seastate import SPECTRA

#: Beaufort number -> upper bound of its speed range (m/s), docs/model.md §5.5.
BEAUFORT = {0: 0.0, 1: 1.5, 2: 3.3, 3: 5.4, 4: 7.9, 5: 10.7, 6: 13.8, 7: 17.1,
            8: 20.7, 9: 24.4, 10: 28.4, 11: 32.6}

#: the keys of a scenario file, per table (docs/inputs.md documents each; a test checks it)
SCENARIO_KEYS = ("name", "t_end", "dt", "output_dt", "start", "start_joints_deg", "spreading",
                 "waves", "wind")
#: where a run starts: every joint at 0 (stowed), or held at the named forms' final angles
STARTS = ("stowed", "spread")
SPREADING_KEYS = ("form", "duration", "profile", "stage")
STAGE_KEYS = ("joint", "start", "end", "delta_deg")
WAVES_KEYS = ("height", "period", "GM", "excitation", "spectrum", "gamma", "seed",
              "components")
#: how the waves act: the paper's long-wave roll torque (on the base, or shared by the bodies
#: in proportion to their weight), or the BEM excitation (docs/hydro.md)
EXCITATIONS = ("eq25", "eq25-shared", "bem")
WIND_KEYS = ("beaufort", "mean_speed", "fluctuating", "shielding")
FLUCTUATING_KEYS = ("v10", "K", "dt", "order", "seed")

#: Physical ranges (inclusive) of scenario values, as ``(low, high)``; docs/inputs.md gives
#: the reasons. Outside them a value is a typo or a unit slip, or the formulas stop meaning
#: anything (a 1e-300 s wave period, a 1e300 m/s wind).
RANGES = {
    "waves.height": (0.0, 50.0),            # m, crest to trough
    "waves.period": (0.1, 100.0),           # s
    "waves.GM": (1e-6, 100.0),              # m (> 0)
    "wind.mean_speed": (-100.0, 100.0),     # m/s
    "wind.fluctuating.v10": (1.0, 100.0),   # m/s
    "wind.fluctuating.K": (1e-6, 0.1),      # surface drag coefficient (> 0)
    "wind.fluctuating.dt": (1e-3, 60.0),    # s, AR step
    "wind.fluctuating.order": (1, 64),
    "waves.gamma": (1.0, 10.0),             # JONSWAP's peak enhancement (DNV: 1 to 7)
}

#: the step count a float time step can count exactly (2**53): no run may exceed it
HARD_MAX_STEPS = 2 ** 53


@dataclass(frozen=True)
class Waves:
    """Beam-sea wave torque: ``height`` crest to trough (m), ``period`` (s)."""

    height: float
    period: float
    GM: float | None = None  # m; None: the stowed equilibrium's GM
    #: "eq25": the paper's roll torque on body 1; "eq25-shared": the same torque shared by
    #: the bodies in proportion to their weight (Φ_FWA_i, i = 1…n); "bem": the BEM
    #: excitation of the base hull (sway, heave, roll; needs the model's [hydrodynamics])
    excitation: str = "eq25"
    #: an irregular sea (``hmm_core.loads.seastate``): "jonswap" or "pierson-moskowitz", with
    #: ``height`` the significant height H_s and ``period`` the peak period T_p; None: regular
    spectrum: str | None = None
    gamma: float = 3.3
    seed: int = 0
    components: int = 200

    def sea_state(self):
        """The :class:`hmm_core.loads.seastate.SeaState` of an irregular sea (None: regular)."""
        if self.spectrum is None:
            return None
        from hmm_core.loads.seastate import SeaState

        return SeaState(self.spectrum, self.height, self.period, self.gamma, self.seed,
                        self.components)


@dataclass(frozen=True)
class Fluctuating:
    """Davenport/AR(p) fluctuating wind parameters (docs/model.md §5.6)."""

    v10: float = 23.6   # m/s, reference mean speed at 10 m
    K: float = 0.03     # surface drag coefficient
    dt: float = 0.1     # s, AR step
    order: int = 4
    seed: int = 0


@dataclass(frozen=True)
class Wind:
    """Mean speed (m/s, positive towards +x) plus an optional fluctuating part."""

    mean_speed: float = 0.0
    fluctuating: Fluctuating | None = None
    beaufort: int | None = None
    #: Eq. 27's area as the system's silhouette: each hull's exposed height less what the
    #: hulls upwind of it already cover (docs/model.md §5); False: each hull's own height
    shielding: bool = False


@dataclass
class Scenario:
    """One simulation case. Times in s.

    ``form`` is ``"none"`` (no joint moves), ``"sequential"``,
    ``"synchronous"`` or ``"custom"``; ``duration`` the spreading time T
    (for ``custom`` the last stage's end, 0 for ``none``). Checked by
    :func:`check_scenario` (the loaders and :class:`hmm_core.System` call it).
    """

    name: str
    t_end: float
    dt: float
    output_dt: float
    schedule: Schedule
    form: str = "none"
    duration: float = 0.0
    waves: Waves | None = None
    wind: Wind | None = None
    source: str = SCENARIO_IN_CODE
    #: "stowed", "spread" or "joints" (``start_joints_deg``): the joints' angles at t = 0,
    #: held for the whole run (``schedule.held``)
    start: str = "stowed"

    @property
    def steps_per_output(self) -> int:
        return int(round(self.output_dt / self.dt))

    @property
    def n_rows(self) -> int:
        return int(np.floor(self.t_end / self.output_dt + 1e-9)) + 1


# ------------------------------------------------------------------------------ reading

def load_scenario(path, model: Model) -> Scenario:
    """Read and validate a scenario TOML file against ``model``."""
    path = Path(path)
    return load_scenario_data(read_toml(path), model, path)


def load_scenario_data(data: dict, model: Model, source=SCENARIO_IN_CODE) -> Scenario:
    """Validate already-parsed scenario data (a dict as ``tomllib`` gives it) against ``model``.

    The checks and messages are those of :func:`load_scenario`. ``source`` is
    the file that errors name (and ``Scenario.source``); the default ``name``
    is its stem. ``data`` is not modified.

    Every table's keys are checked first (an unknown key is reported before
    the missing key it may cause); then the types are read here and the
    values checked by :func:`check_scenario`.
    """
    root = Table(source, "", data, SCENARIO_KEYS)
    sp = root.table("spreading", keys=SPREADING_KEYS)
    stage_tables = [] if sp is None else sp.table_list("stage", keys=STAGE_KEYS)
    wt = root.table("waves", keys=WAVES_KEYS)
    wd = root.table("wind", keys=WIND_KEYS)
    ft = None if wd is None else wd.table("fluctuating", keys=FLUCTUATING_KEYS)

    default_name = Path(str(source)).stem if source != SCENARIO_IN_CODE else "scenario"
    start = root.string("start", "stowed", choices=STARTS)
    held = np.zeros(model.n)
    if root.has("start_joints_deg"):
        if root.has("start"):
            raise root.error("start_joints_deg", "either start or start_joints_deg, not both")
        held[1:] = np.radians(root.vector("start_joints_deg", model.n - 1))
        start = "joints"
    elif start == "spread":
        if model.n < 4:
            raise root.error("start", "a model with bodies 2, 3, 4 for start = 'spread' (the "
                             "named forms' final angles; model "
                             f"{Path(model.source).name} has {model.n} bodies): use "
                             "start_joints_deg", start)
        for j, deg in SPREAD_DEG.items():
            held[j - 1] = math.radians(deg)
    if start != "stowed" and sp is not None:
        raise root.error("spreading", f"no [spreading] with start = {start!r} (the joints are "
                         "held at their start angles for the whole run)")
    name = root.string("name", default_name)
    dt = root.number("dt", 0.005)
    output_dt = root.number("output_dt", 0.05)

    form, duration, stages, profile = "none", 0.0, [], "quintic"
    if sp is not None:
        form = sp.string("form", choices=FORMS)
        profile = sp.string("profile", "quintic", choices=PROFILES)
        if form == "custom":
            if sp.has("duration"):
                raise sp.error("duration", "no duration with form = 'custom' (the stages give "
                               "the times)", sp.raw("duration"))
            for s in stage_tables:
                jname = s.string("joint")
                if jname not in model.names:
                    close = suggest(jname, model.names[1:])
                    raise s.error("joint", "the name of a joint (its child body) of model "
                                  f"{Path(model.source).name}: " + ", ".join(model.names[1:])
                                  + (f" (did you mean {close!r}?)" if close else ""), jname)
                j = model.index_of(jname)
                if j == 0:
                    raise s.error("joint", f"a joint, not the floating base {jname!r} (a joint "
                                  "is named by its child body)", jname)
                stages.append(Stage(j, s.number("start"), s.number("end"),
                                    math.radians(s.number("delta_deg"))))
            if stages:
                duration = max(st.end for st in stages)
            else:                           # a custom form with no stages: nothing moves
                form = "none"
        else:
            duration = sp.number("duration")
            if stage_tables or sp.has("stage"):
                raise sp.error("stage", f"stages only with form = 'custom' (form {form!r} sets "
                               "its own)")
            if model.n < 4:
                raise sp.error("form", f"a model with bodies 2, 3, 4 for form {form!r} (it moves "
                               "joints 2, 3 and 4 as in the paper; model "
                               f"{Path(model.source).name} has {model.n} bodies): use 'custom'",
                               form)
            stages = named_stages(form, duration)
    schedule = Schedule(model.n, stages, profile, held=held)
    if form == "none":                       # nothing moves: no spreading to time the run by
        if not root.has("t_end"):
            raise root.error("t_end", "a value (required when nothing moves: without "
                             "[spreading], or with form = 'custom' and no stages, there is no "
                             "default run length)")
        t_end = root.number("t_end")
    else:
        t_end = root.number("t_end", schedule.end_time + 20.0)

    waves = None
    if wt is not None:
        waves = Waves(height=wt.number("height"), period=wt.number("period"),
                      GM=wt.number("GM", None),
                      excitation=wt.string("excitation", "eq25", choices=EXCITATIONS),
                      spectrum=wt.string("spectrum", None, choices=SPECTRA),
                      gamma=wt.number("gamma", 3.3), seed=wt.integer("seed", 0, min=0),
                      components=wt.integer("components", 200, min=1, max=2000))
        if waves.spectrum is None:
            for key in ("gamma", "seed", "components"):
                if wt.has(key):
                    raise wt.error(key, "a spectrum for it (waves.spectrum = 'jonswap' or "
                                   "'pierson-moskowitz'; without one the waves are regular)")
        elif waves.excitation != "bem":
            raise wt.error("excitation", "'bem' with a spectrum (an irregular sea is the sum "
                           "of its components' BEM excitations; Eq. 25 is one regular wave's "
                           "torque)", waves.excitation)
        elif waves.spectrum == "pierson-moskowitz" and wt.has("gamma"):
            raise wt.error("gamma", "no gamma with spectrum = 'pierson-moskowitz' (it is "
                           "JONSWAP's peak enhancement; gamma = 1 is Pierson-Moskowitz)")

    wind = None
    if wd is not None:
        beaufort = wd.integer("beaufort", None, min=0, max=11)
        mean = wd.number("mean_speed", None)
        if beaufort is not None and mean is not None:
            raise wd.error("mean_speed", "either beaufort or mean_speed, not both", mean)
        if beaufort is not None:
            mean = BEAUFORT[beaufort]
        fl = None
        if ft is not None:
            d = Fluctuating()
            fl = Fluctuating(v10=ft.number("v10", d.v10), K=ft.number("K", d.K),
                             dt=ft.number("dt", d.dt), order=ft.integer("order", d.order),
                             seed=ft.integer("seed", d.seed, min=0))
        wind = Wind(mean_speed=0.0 if mean is None else mean, fluctuating=fl, beaufort=beaufort,
                    shielding=wd.boolean("shielding", False))
    sc = Scenario(name=name, t_end=t_end, dt=dt, output_dt=output_dt, schedule=schedule,
                  form=form, duration=duration, waves=waves, wind=wind, source=str(source),
                  start=start)
    check_scenario(sc, model)
    return sc


# ------------------------------------------------------------------------------ checking

def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) \
        and math.isfinite(v)


def _range(path, key, v, what="a number"):
    lo, hi = RANGES[key]
    if not _is_number(v):
        raise InputError(path, key, f"a finite number in [{lo:g}, {hi:g}]", v)
    if not lo <= v <= hi:
        raise InputError(path, key, f"{what} in [{lo:g}, {hi:g}] (physical range, "
                         "docs/inputs.md)", v)


#: the shortest stage of each named form, as a fraction of its duration T
_SHORTEST = {"sequential": 0.25, "synchronous": 0.5}


def check_scenario(sc: Scenario, model: Model) -> None:
    """Every check of a scenario's values, whether it comes from a file or from code.

    The time grid: ``dt > 0``, ``output_dt`` a whole multiple of ``dt``,
    ``t_end >= output_dt``. The spreading: a schedule for this model's bodies,
    a form the model can take, every stage inside ``[0, ∞)``, lasting at least
    one time step ``dt``, on a joint of the model. Waves and wind: inside
    :data:`RANGES`. Raises :class:`InputError` naming ``sc.source`` and the key.
    """
    path = sc.source
    if not isinstance(sc.name, str) or not sc.name.strip():
        raise InputError(path, "name", "a string with at least one visible character (it "
                         "names the run's output folder and its lines in the report)", sc.name)
    for key in ("dt", "output_dt", "t_end"):
        v = getattr(sc, key)
        if not _is_number(v):
            raise InputError(path, key, "a finite number", v)
        if not v > 0.0:
            raise InputError(path, key, "a number > 0", float(v))
    dt, output_dt, t_end = float(sc.dt), float(sc.output_dt), float(sc.t_end)
    steps = t_end / dt
    if not steps <= HARD_MAX_STEPS:         # (a subnormal dt: t_end / dt overflows to inf)
        raise InputError(path, "dt", "a time step that t_end spans at most 2**53 times",
                         message=f"t_end, dt: t_end / dt = {t_end:g} s / {dt:g} s = "
                         f"{steps:.3g} integrator steps, more than any run can count (2**53); "
                         "raise dt or shorten t_end")
    k = output_dt / dt
    if not 1.0 - 1e-9 <= k <= HARD_MAX_STEPS or abs(k - round(k)) > 1e-6 * k:
        raise InputError(path, "output_dt", f"a whole multiple of dt = {dt:g} s", output_dt)
    if t_end < output_dt:
        raise InputError(path, "t_end", f"a time >= output_dt = {output_dt:g} s", t_end)

    sch = sc.schedule
    if not isinstance(sch, Schedule):
        raise InputError(path, "spreading", "a hmm_core.loads.schedule.Schedule", type(sch).__name__)
    if sch.n != model.n:
        raise InputError(path, "spreading", f"a schedule of the model's {model.n} bodies",
                         sch.n)
    if sc.form not in ("none",) + FORMS:
        raise InputError(path, "spreading.form", "one of " + ", ".join(
            repr(f) for f in ("none",) + FORMS), sc.form)
    if sc.form == "none" and len(sch.stages) > sch.n_held:
        raise InputError(path, "spreading.form", "a form that moves joints (the schedule has "
                         f"{len(sch.stages)} stages)", sc.form)
    if sc.form in ("sequential", "synchronous"):
        T = sc.duration
        if not _is_number(T):
            raise InputError(path, "spreading.duration", "a finite number", T)
        if not T > 0.0:
            raise InputError(path, "spreading.duration", "a number > 0", float(T))
        if model.n < 4:
            raise InputError(path, "spreading.form", f"a model with bodies 2, 3, 4 for form "
                             f"{sc.form!r}: use 'custom'", sc.form)
        if len(sch.stages) - sch.n_held != 3:
            raise InputError(path, "spreading", f"the three stages of form {sc.form!r} (the "
                             f"schedule has {len(sch.stages)})", sc.form)
        frac = _SHORTEST[sc.form]
        if T * frac < dt * (1.0 - 1e-9):
            raise InputError(path, "spreading.duration", f"a duration whose shortest stage "
                             f"(T*{frac:g} for {sc.form!r}) lasts at least one time step "
                             f"dt = {dt:g} s, i.e. T >= {dt / frac:g} s", float(T))
    for i, s in enumerate(sch.stages[sch.n_held:]):
        key = f"spreading.stage[{i}]"
        if not (isinstance(s.joint, (int, np.integer)) and 1 <= s.joint < model.n):
            raise InputError(path, f"{key}.joint", f"a joint of the model (body index 1 to "
                             f"{model.n - 1})", s.joint)
        for attr in ("start", "end", "delta"):
            if not _is_number(getattr(s, attr)):
                raise InputError(path, f"{key}.{attr if attr != 'delta' else 'delta_deg'}",
                                 "a finite number", getattr(s, attr))
        if s.start < 0.0:
            raise InputError(path, f"{key}.start", "a time >= 0 s", float(s.start))
        if not s.end > s.start:
            raise InputError(path, f"{key}.end", f"a time > start = {s.start:g} s (a positive "
                             "duration)", float(s.end))
        if s.end - s.start < dt * (1.0 - 1e-9):         # (round-off of named stages)
            raise InputError(path, f"{key}.end", f"a time >= start + dt = {s.start + dt:g} s "
                             f"(a stage lasts at least one time step dt = {dt:g} s)",
                             float(s.end))

    w = sc.waves
    if w is not None:
        _range(path, "waves.height", w.height)
        _range(path, "waves.period", w.period)
        if w.GM is not None:
            _range(path, "waves.GM", w.GM)
        if w.spectrum is not None:
            _range(path, "waves.gamma", w.gamma)
        if w.excitation not in EXCITATIONS:
            raise InputError(path, "waves.excitation", "one of " + ", ".join(map(repr, EXCITATIONS)),
                             w.excitation)
        if w.excitation == "bem" and getattr(model, "hydrodynamics", None) is None:
            raise InputError(path, "waves.excitation", "'eq25' for a model without a "
                             "[hydrodynamics] table ('bem' takes the wave excitation from the "
                             f"model's BEM database; {Path(model.source).name} has none)",
                             w.excitation)
        if w.excitation == "bem" and w.GM is not None:
            raise InputError(path, "waves.GM", "no GM with excitation = 'bem' (GM enters only "
                             "the paper's Eq. 25 torque)", w.GM)
    wind = sc.wind
    if wind is not None:
        if wind.beaufort is not None and wind.beaufort not in BEAUFORT:
            raise InputError(path, "wind.beaufort", "an integer from 0 to 11", wind.beaufort)
        _range(path, "wind.mean_speed", wind.mean_speed)
        f = wind.fluctuating
        if f is not None:
            for attr in ("v10", "K", "dt"):
                _range(path, f"wind.fluctuating.{attr}", getattr(f, attr))
            lo, hi = RANGES["wind.fluctuating.order"]
            if not (isinstance(f.order, (int, np.integer)) and not isinstance(f.order, bool)
                    and lo <= f.order <= hi):
                raise InputError(path, "wind.fluctuating.order", f"an integer from {lo} to {hi}",
                                 f.order)
            if not (isinstance(f.seed, (int, np.integer)) and not isinstance(f.seed, bool)
                    and f.seed >= 0):
                raise InputError(path, "wind.fluctuating.seed", "an integer >= 0", f.seed)


# ------------------------------------------------------------------------------ run size

@dataclass(frozen=True)
class RunLimits:
    """The largest run :class:`hmm_core.System` accepts (``None``: no limit).

    ``max_steps``: integrator steps ``t_end / dt`` (default 10 million: about
    a minute with engine ``hmm``, hours with the plain ones). ``max_memory``:
    bytes of the result rows and the wind series (default 1 GiB).
    ``how_to_lift`` is named in the error (a CLI sets its own flag there).
    Whatever the limits, no run may exceed :data:`HARD_MAX_STEPS` steps.
    """

    max_steps: int | None = 10_000_000
    max_memory: float | None = 2.0 ** 30
    how_to_lift: str = ("System(..., limits=hmm_core.problem.scenario.RunLimits(max_steps=..., "
                        "max_memory=...)) or hmm_core.problem.scenario.set_default_limits(...)")


_default_limits = RunLimits()


def set_default_limits(limits: RunLimits | None = None) -> RunLimits:
    """Set the limits ``System`` uses when given none (``None``: back to the defaults).

    Returns the previous setting. ``RunLimits(None, None)`` lifts both limits.
    """
    global _default_limits
    old = _default_limits
    _default_limits = RunLimits() if limits is None else limits
    return old


def default_limits() -> RunLimits:
    """The limits ``System`` uses when given none."""
    return _default_limits


def run_size(sc: Scenario, model: Model) -> tuple[float, float, float]:
    """``(steps, rows, bytes)`` a run of ``sc`` needs, estimated without allocating.

    Bytes: every output row of every quantity (base state, COM, ``n − 1``
    torques, ``n`` angles, time, wind) three times over (the run's arrays or
    lists, the result table, the CSV buffer) plus 600 bytes of per-row
    overhead, and the fluctuating wind's samples (with burn-in) three times.
    """
    from hmm_core.loads.wind import BURN_IN

    steps = sc.t_end / sc.dt
    rows = float(np.floor(sc.t_end / sc.output_dt + 1e-9)) + 1.0   # may be inf: no int here
    per_row = 8.0 * (11 + 2 * model.n) * 3 + 600.0
    nbytes = rows * per_row
    f = None if sc.wind is None else sc.wind.fluctuating
    if f is not None:
        nbytes += 3 * 8.0 * (sc.t_end / f.dt + 3 + BURN_IN)
    return steps, rows, nbytes


def check_run_size(sc: Scenario, model: Model, limits: RunLimits | None = None) -> None:
    """Refuse a run whose step count or memory exceeds ``limits`` (default: :func:`default_limits`).

    The error names the keys that set the size, the estimate and how to lift
    the limit.
    """
    limits = default_limits() if limits is None else limits
    steps, rows, nbytes = run_size(sc, model)
    path = sc.source
    if not steps <= HARD_MAX_STEPS:
        raise InputError(path, "t_end", f"a run of at most 2**53 integrator steps (t_end / dt "
                         f"= {sc.t_end:g} / {sc.dt:g} = {steps:.3g} steps cannot be counted)",
                         message=f"t_end, dt: t_end / dt = {sc.t_end:g} s / {sc.dt:g} s = "
                         f"{steps:.3g} integrator steps, more than any run can count (2**53); "
                         "shorten t_end or raise dt")
    if limits.max_steps is not None and steps > limits.max_steps:
        raise InputError(path, "t_end", f"a run of at most {limits.max_steps:,} steps",
                         message=f"t_end, dt: t_end / dt = {sc.t_end:g} s / {sc.dt:g} s = "
                         f"{steps:.3g} integrator steps, more than the limit of "
                         f"{limits.max_steps:,}; shorten t_end, raise dt, or lift the limit "
                         f"({limits.how_to_lift})")
    if limits.max_memory is not None and nbytes > limits.max_memory:
        f = None if sc.wind is None else sc.wind.fluctuating
        keys = "t_end, output_dt" + (", wind.fluctuating.dt" if f is not None else "")
        parts = [f"{rows:.3g} output rows (t_end / output_dt)"]
        if f is not None:
            parts.append(f"{sc.t_end / f.dt:.3g} wind samples (t_end / wind.fluctuating.dt)")
        raise InputError(path, "t_end", f"a run needing at most {limits.max_memory:.3g} bytes",
                         message=f"{keys}: {' and '.join(parts)} need about "
                         f"{_size(nbytes)}, more than the limit of {_size(limits.max_memory)}; "
                         "shorten t_end, raise output_dt"
                         + (" or wind.fluctuating.dt" if f is not None else "")
                         + f", or lift the limit ({limits.how_to_lift})")


def _size(nbytes: float) -> str:
    for unit, scale in (("TiB", 2.0 ** 40), ("GiB", 2.0 ** 30), ("MiB", 2.0 ** 20)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{nbytes / 1024:.3g} KiB"
