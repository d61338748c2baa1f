"""Engines: one question, several solvers.

The engine contract. An engine is an object built from a
:class:`hmm_core.System` that provides:

1. ``name`` — the registry name (``"hmm"``, ``"pinocchio"``, …).
2. ``accelerations(t, base_state) -> (base_acc, joint_torques)``:
   ``base_state = [x, y, θ, ẋ, ẏ, θ̇]`` of body 1's frame origin in the world
   (m, rad, m/s, rad/s); ``base_acc = [ẍ, ÿ, θ̈]`` of that origin (m/s², rad/s²),
   shape (3,); ``joint_torques`` shape (n−1,), ``τ_2 … τ_n`` in N·m, the
   torque the parent applies to the child, counter-clockwise positive.
3. The joint motion comes from ``system.scenario.schedule``; the loads from
   ``system.loads.evaluate(t, BodyStates)``, with body states computed by the
   engine's *own* kinematics.
4. The loads' **auxiliary states** (``system.loads.aux_size`` of them: the base
   hull's radiation memory with the ``[hydrodynamics]`` option, none otherwise):
   ``accelerations(t, base_state, aux=None)`` takes them and hands them to
   ``system.loads.evaluate(t, BodyStates, aux)`` (None: at rest); the integrator
   carries them beside the base state (``hmm_core.reference.integrate.state_rate``). With
   the option, the wet hulls' **added mass** A∞ enters the base block of the engine's own
   mass matrix and the hulls' loads (``system.loads.hydro.added_mass_adapter`` in
   base-origin coordinates on the adapters' Python paths; on their lean ones
   ``engines.common`` on the compiled ``hmm_core.compiled.kernels.stacked_mass_terms``, which
   the in-house Eq. 23 uses too, from the packed ``BaseHydro.added`` and
   ``BaseHydro.hulls_packed``). An engine that cannot
   carry an option exactly refuses it when built, with a one-line
   ``hmm_core.problem.errors.NotApplicable`` (reports mark it n/a).
5. Optionally ``simulate(progress=None) -> hmm_core.Result`` when the engine
   steps itself (``mujoco-native``); otherwise the common RK4 integrates it.
6. No state between calls that changes the answer: the same inputs give the
   same outputs.
7. Optionally, for speed: ``rate_into(t, y, dy)``, the common RK4's right side
   ``dy ← [ẋ, ẏ, θ̇, base_acc, aux rates]`` of the full state ``y`` (float64,
   ``(6 + aux_size,)``) written in place and **unchecked** (the integrator
   checks its inputs once; ``hmm_core.reference.integrate.simulate`` uses it when present);
   and ``native_calls()``, a zero-argument call of exactly the engine library's
   calls that one ``accelerations`` makes, at the engine's current state, so that
   ``validation/bench.py`` can report the adapter's cost against them.

How the established engines' adapters keep their own cost small (a speed
experiment must time the engines, not this harness): everything is
preallocated when built; the inputs are checked once at the public call; the
loads are computed from the engine's own poses and velocities by compiled
kernels that read the engine's arrays in place and write its external forces in
place, taking one ``int64`` table of named slots (``engines/common.py``).

Engines are resolved by name through one registry (:data:`ENGINES`), imported
lazily so that a missing optional backend is a clear error only when asked for.
"""
from __future__ import annotations

import difflib
import importlib

from hmm_core.problem.errors import InputError

#: name -> "module:class"
ENGINES = {
    "hmm": "engines.hmm:HMMEngine",
    "hmm-reference": "engines.hmm:HMMReferenceEngine",
    "pinocchio": "engines.pinocchio:PinocchioEngine",
    "mujoco": "engines.mujoco:MuJoCoEngine",
    "mujoco-native": "engines.mujoco:MuJoCoNativeEngine",
    "drake": "engines.drake:DrakeEngine",
    "drake-native": "engines.drake:DrakeNativeEngine",
}


class EngineUnavailable(InputError):
    """The named engine exists but its backend cannot be imported."""


def engine_class(name):
    """The class registered under ``name`` (a class is returned as it is)."""
    if isinstance(name, type):
        return name
    if name not in ENGINES:
        close = difflib.get_close_matches(str(name), list(ENGINES), n=2, cutoff=0.6)
        hint = f" (did you mean {' or '.join(repr(c) for c in close)}?)" if close else ""
        raise InputError("--engines", str(name), "the name of an engine, one of "
                         + ", ".join(ENGINES) + hint)
    module, cls = ENGINES[name].split(":")
    try:
        return getattr(importlib.import_module(module), cls)
    except (ImportError, AttributeError) as exc:
        raise EngineUnavailable("--engines", name,
                                f"an importable backend ({exc}; install it with "
                                "'pip install -e .')") from None


def get_engine(name, system):
    """Build the engine ``name`` (or class) for ``system``."""
    return engine_class(name)(system)


def available_engines() -> list[str]:
    """Names of the engines whose backends import on this machine."""
    out = []
    for n in ENGINES:
        try:
            engine_class(n)
            out.append(n)
        except InputError:
            pass
    return out


def run(system, name, progress=None, initial_state=None):
    """Simulate with engine ``name`` (or an engine already built for ``system``); returns an
    :class:`hmm_core.Result`."""
    eng = get_engine(name, system) if isinstance(name, (str, type)) else name
    own = getattr(eng, "simulate", None)
    if own is not None:
        if initial_state is not None:
            return own(progress=progress, initial_state=initial_state)
        return own(progress=progress)
    from hmm_core.reference.integrate import simulate as _rk4_simulate   # here: the registry stays light

    return _rk4_simulate(system, eng, initial_state=initial_state, progress=progress,
                         name=eng.name)


def simulate(system, name="hmm", progress=None, initial_state=None):
    """Simulate with engine ``name``; returns the result table (docs/model.md §8) as a DataFrame."""
    return run(system, name, progress=progress, initial_state=initial_state).to_frame()


__all__ = ["ENGINES", "get_engine", "engine_class", "available_engines", "run", "simulate",
           "EngineUnavailable"]
