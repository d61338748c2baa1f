"""The common RK4 integrator and the result table (docs/model.md §7–8)."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from hmm_core.problem.checks import base_state
from hmm_core.problem.errors import SimulationError

#: Limits beyond which a run is stopped as runaway (base motion from the initial state).
RUNAWAY = {"roll": math.radians(90.0), "heave": 100.0, "sway": 1.0e4}


def rk4_step(f, t: float, y, h: float):
    """One classic Runge–Kutta step of ``ẏ = f(t, y)``."""
    k1 = f(t, y)
    k2 = f(t + 0.5 * h, y + 0.5 * h * k1)
    k3 = f(t + 0.5 * h, y + 0.5 * h * k2)
    k4 = f(t + h, y + h * k3)
    return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


class Result:
    """Rows of a simulation, in SI units (``to_frame`` gives the result table of docs/inputs.md).

    Arrays, preallocated for ``capacity`` rows (grown if more are appended); each
    attribute is a view of the rows so far:

    t          : (r,) s
    base       : (r, 6) base frame origin state ``[x, y, θ, ẋ, ẏ, θ̇]``
    base_com   : (r, 2) base COM position (m)
    torques    : (r, n−1) joint torques τ_2..τ_n (N·m)
    q          : (r, n) prescribed joint angles (rad; column 0 unused)
    wind_speed : (r,) total wind speed (m/s)
    """

    def __init__(self, names, engine: str = "", scenario: str = "", capacity: int = 0):
        self.names = list(names)
        self.engine = engine
        self.scenario = scenario
        n = len(self.names)
        c = max(int(capacity), 0)
        self._a = {"t": np.zeros(c), "base": np.zeros((c, 6)), "base_com": np.zeros((c, 2)),
                   "torques": np.zeros((c, n - 1)), "q": np.zeros((c, n)),
                   "wind_speed": np.zeros(c)}
        self._r = 0

    @classmethod
    def from_arrays(cls, names, t, base, base_com, torques, q, wind_speed, engine: str = "",
                    scenario: str = "") -> "Result":
        """A result holding copies of whole arrays (rows ``len(t)``)."""
        res = cls(names, engine, scenario, 0)
        r = len(t)
        n = len(res.names)
        res._a = {"t": np.array(t, dtype=float).reshape(r),
                  "base": np.array(base, dtype=float).reshape(r, 6),
                  "base_com": np.array(base_com, dtype=float).reshape(r, 2),
                  "torques": np.array(torques, dtype=float).reshape(r, n - 1),
                  "q": np.array(q, dtype=float).reshape(r, n),
                  "wind_speed": np.array(wind_speed, dtype=float).reshape(r)}
        res._r = r
        return res

    def append(self, t, base, base_com, torques, q, wind):
        r = self._r
        a = self._a
        if r == len(a["t"]):                           # full: double the capacity
            for k, v in a.items():
                a[k] = np.concatenate((v, np.zeros((max(r, 16),) + v.shape[1:])))
        a["t"][r] = t
        a["base"][r] = base
        a["base_com"][r] = base_com
        a["torques"][r] = torques
        a["q"][r] = q
        a["wind_speed"][r] = wind
        self._r = r + 1

    t = property(lambda self: self._a["t"][:self._r])
    base = property(lambda self: self._a["base"][:self._r])
    base_com = property(lambda self: self._a["base_com"][:self._r])
    torques = property(lambda self: self._a["torques"][:self._r])
    q = property(lambda self: self._a["q"][:self._r])
    wind_speed = property(lambda self: self._a["wind_speed"][:self._r])

    def __len__(self):
        return self._r

    def columns(self) -> dict:
        """The result table's columns as numpy arrays (roll and angles in degrees, torques in
        kN·m)."""
        base, com, tq, q = self.base, self.base_com, self.torques, self.q
        n = len(self.names)
        cols = {"t": self.t.copy()}
        if len(base):
            cols["sway"] = com[:, 0] - com[0, 0]
            cols["heave"] = com[:, 1] - com[0, 1]
            cols["roll"] = np.degrees(base[:, 2] - base[0, 2])
        else:
            cols["sway"] = cols["heave"] = cols["roll"] = np.zeros(0)
        for i in range(1, n):
            cols[f"M{i + 1}"] = tq[:, i - 1] / 1000.0
        for i in range(1, n):
            cols[f"q{i + 1}"] = np.degrees(q[:, i])
        cols["wind_speed"] = self.wind_speed.copy()
        return cols

    def to_frame(self):
        """The result as a pandas DataFrame with exactly the result table's columns.

        pandas is imported here only, so that the rest of ``hmm_core`` needs
        numpy, scipy and numba alone.
        """
        import pandas as pd

        return pd.DataFrame(self.columns())


def full_state(loads, state) -> np.ndarray:
    """The integrator's state ``[base (6), aux (m)]``: ``state`` is a base state (the loads'
    auxiliary states then start at rest, ``loads.aux_initial()``) or already a full one."""
    m = getattr(loads, "aux_size", 0)
    a = np.asarray(state, dtype=float)
    if m and a.shape == (6 + m,):
        return np.ascontiguousarray(a, dtype=float).copy()
    y = base_state(state, "initial_state").copy()
    return np.concatenate((y, loads.aux_initial())) if m else y


def state_rate(engine, loads):
    """``f(t, y)`` of the common RK4 on full states ``y = [base (6), aux (m)]``:
    ``[ẋ, ẏ, θ̇, base accelerations, aux rates]`` (the engine's ``accelerations`` gets the
    auxiliary states, the loads give their rates)."""
    acc = engine.accelerations
    m = getattr(loads, "aux_size", 0)
    if not m:
        def f(t, s):
            a, _ = acc(t, s)
            return np.concatenate((s[3:], a))
        return f

    # the hulls' velocities need the body states: the engine's own kinematics give them
    # (``aux_rate(t, base_state, aux)``); a base hull alone follows from the base state
    own = getattr(engine, "aux_rate", None)

    def f_aux(t, s):
        b, z = s[:6], s[6:]
        a, _ = acc(t, b, z)
        return np.concatenate((s[3:6], a, own(t, b, z) if own is not None
                               else loads.aux_rate(b, z)))
    return f_aux


def simulate(system, engine, initial_state=None, progress=None, name: str = "") -> Result:
    """Integrate ``engine`` over ``system``'s scenario with the common RK4.

    Parameters
    ----------
    system : hmm_core.System
    engine : object with ``accelerations(t, base_state) -> (base_acc, joint_torques)``
        (``accelerations(t, base_state, aux)`` when the loads carry auxiliary states)
    initial_state : (6,) base state at t = 0, default ``system.initial_base_state``; with
        auxiliary states (the base hull's radiation memory) also ``(6 + m,)``, the base
        state and the states (default: at rest)
    progress : callable ``fraction -> None`` or None, called after every output row
    name : engine name recorded in the result

    The auxiliary states are integrated with the base state (the same RK4 stages); the
    rows record the base.

    Raises
    ------
    SimulationError
        When the state turns non-finite or runs away (see ``RUNAWAY``); its
        ``partial`` holds the rows computed so far.
    """
    sc = system.scenario
    loads = system.loads
    m = getattr(loads, "aux_size", 0)
    acc = engine.accelerations
    y = full_state(loads, system.initial_base_state if initial_state is None else initial_state)
    y0 = y[:6].copy()
    dt = sc.dt
    k = sc.steps_per_output
    rows = sc.n_rows
    res = Result(system.model.names, engine=name, scenario=sc.name, capacity=rows)
    f = state_rate(engine, loads)

    rate = getattr(engine, "rate_into", None)
    if rate is not None:                  # the engine's unchecked right side, in place
        K = np.zeros((5, len(y)))
        y_next = np.empty_like(y)

    t = 0.0
    step = 0
    for r in range(rows):
        t = r * k * dt
        a, tq = acc(t, y[:6], y[6:]) if m else acc(t, y)
        bad = check_state(y[:6], y0, a, tq)
        if bad:
            raise stopped(t, *bad, res)
        q = sc.schedule(t)[0]
        res.append(t, y[:6], system.base_com(y), tq, q, loads.wind_speed(t))
        if progress is not None:
            progress((r + 1) / rows)
        if r == rows - 1:
            break
        for _ in range(k):
            if rate is None:
                y = rk4_step(f, step * dt, y, dt)
                finite = np.all(np.isfinite(y))
            else:
                finite = rk4_step_into(rate, step * dt, y, dt, K, y_next)
                y, y_next = y_next, y
            step += 1
            if not finite:
                raise stopped(step * dt, "base state", "base state is non-finite", res)
    return res


def rk4_step_into(rate, t: float, y, h: float, K, out) -> bool:
    """:func:`rk4_step` on an engine's in-place right side ``rate(t, y, dy)`` (the optional
    ``rate_into`` of the engine contract): ``K`` (5, len(y)) work rows, the new state into
    ``out``; the same arithmetic as :func:`rk4_step`. Returns whether ``out`` is finite."""
    k1, k2, k3, k4, ys = K[0], K[1], K[2], K[3], K[4]
    rate(t, y, k1)
    _stage(y, 0.5 * h, k1, ys)
    rate(t + 0.5 * h, ys, k2)
    _stage(y, 0.5 * h, k2, ys)
    rate(t + 0.5 * h, ys, k3)
    _stage(y, h, k3, ys)
    rate(t + h, ys, k4)
    return _combine(y, h, K, out)


@njit("void(float64[::1], float64, float64[::1], float64[::1])", cache=True,
      error_model="numpy")
def _stage(y, c, k, out):
    """``out = y + c k`` (an RK4 stage state, as numpy's ``y + c * k``)."""
    for i in range(y.shape[0]):
        out[i] = y[i] + c * k[i]


@njit("boolean(float64[::1], float64, float64[:, ::1], float64[::1])", cache=True,
      error_model="numpy")
def _combine(y, h, K, out):
    """``out = y + (h/6)(k1 + 2 k2 + 2 k3 + k4)`` (the order of :func:`rk4_step`); whether
    every entry is finite."""
    c = h / 6.0
    finite = True
    for i in range(y.shape[0]):
        v = y[i] + c * (K[0, i] + 2.0 * K[1, i] + 2.0 * K[2, i] + K[3, i])
        out[i] = v
        if not math.isfinite(v):
            finite = False
    return finite


def check_state(y, y0, a, tq):
    """``(quantity, description)`` of the first non-finite or runaway value, or ``None``.

    ``y``, ``y0``: base state now and at t = 0; ``a``, ``tq``: its accelerations
    and joint torques. Shared by every engine that steps itself.
    """
    if not np.all(np.isfinite(y)):
        return "base state", "base state is non-finite"
    if not np.all(np.isfinite(a)):
        return "base acceleration", "base acceleration is non-finite"
    if not np.all(np.isfinite(tq)):
        return "joint torque", "joint torque is non-finite"
    d = y - y0
    if abs(d[2]) > RUNAWAY["roll"]:
        return "roll", f"roll runs away ({math.degrees(d[2]):.1f} deg, capsized beyond ±90 deg)"
    if abs(d[1]) > RUNAWAY["heave"]:
        return "heave", f"heave runs away ({d[1]:.4g} m)"
    if abs(d[0]) > RUNAWAY["sway"]:
        return "sway", f"sway runs away ({d[0]:.4g} m)"
    return None


def stopped(t: float, quantity: str, description: str, partial) -> SimulationError:
    """The SimulationError of a run stopped at ``t`` (keeps the rows in ``partial``)."""
    return SimulationError(f"simulation stopped at t = {t:.4f} s: {description}", t, quantity,
                           partial=partial)


def compiled_rows(system, name, T, Y, COM, TQ, Q, V, r) -> Result:
    """The :class:`Result` of ``r`` rows of a compiled run (``hmm_core.compiled.batchkernel``)."""
    return Result.from_arrays(system.model.names, T[:r], Y[:r], COM[:r], TQ[:r], Q[:r], V[:r],
                              engine=name, scenario=system.scenario.name)


def compiled_stop(status, r, step, k, dt, y, y0, acc, res) -> SimulationError:
    """The SimulationError of a compiled run that stopped with ``status`` (its rows ``res``),
    worded by :func:`check_state` as every engine's."""
    from hmm_core.compiled.layout import ST_BAD_ROW

    if status == ST_BAD_ROW:
        bad = check_state(y, y0, acc[:3], acc[3:])
        return stopped(r * k * dt, *bad, res)
    return stopped(step * dt, "base state", "base state is non-finite", res)


def runaway_limits() -> np.ndarray:
    """``[roll (rad), heave (m), sway (m)]`` of :data:`RUNAWAY`, as the compiled runs take them."""
    return np.array([RUNAWAY["roll"], RUNAWAY["heave"], RUNAWAY["sway"]])
