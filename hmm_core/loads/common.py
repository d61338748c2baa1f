"""The common load interface (docs/model.md §5).

Every engine computes the bodies' world states with its own kinematics,
packs them into a :class:`BodyStates` and calls :meth:`Loads.evaluate`; the
answer is a world force at each body's COM and a torque about it. The loads
depend on ``t`` and these states only (plus data fixed at set-up: the wind
series, GM), so all engines see the same forces.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from hmm_core.compiled import batchkernel
from hmm_core.compiled import layout as L
from hmm_core.problem.checks import float_array

from hmm_core.problem.geometry import area_centroid, clip_below, transform
from hmm_core.problem.model import Model

#: the wind pressure P = WIND_PRESSURE · rho_air · v|v| (Pa): ½ c_P with c_P = 1.25 (Eq. 28)
WIND_PRESSURE = 0.625


class BodyStates(NamedTuple):
    """World states of all ``n`` bodies (frame 0: x right, y up, z towards the viewer).

    origin  : (n, 2) m      body frame origin
    angle   : (n,)   rad    body frame angle, counter-clockwise
    com     : (n, 2) m      centre of mass
    com_vel : (n, 2) m/s    velocity of the centre of mass
    omega   : (n,)   rad/s  angular velocity
    """

    origin: np.ndarray
    angle: np.ndarray
    com: np.ndarray
    com_vel: np.ndarray
    omega: np.ndarray


@dataclass(frozen=True)
class LoadSwitches:
    """Which loads are on. All on by default; tests switch some off."""

    gravity: bool = True
    hydrostatics: bool = True
    damping: bool = True
    waves: bool = True
    wind: bool = True


class Loads:
    """Evaluate all loads of a model and scenario.

    Parameters
    ----------
    model : Model
    wind : callable ``t -> v`` (m/s) or None
        Total wind speed, positive towards +x.
    wave_amplitude : float
        ``D g GM α0`` (N·m), the amplitude of the Eq. 25 torque on body 1; 0 for none.
    wave_period : float
        ``τ_b`` (s).
    switches : LoadSwitches
    hydro : hmm_core.hydrodynamics.cummins.BaseHydro or None
        The wet hulls' time-domain hydrodynamics: their radiation memory and BEM wave
        excitation are loads on the hulls' bodies (:meth:`evaluate` with ``aux``, the
        radiation states); the added mass is the engines' (``BaseHydro.added_mass_adapter``,
        the in-house Eq. 23).

    The auxiliary state vector: ``aux_size`` states (the radiation memory; 0 without
    hydrodynamics) that the integrator carries beside the base state, starting at
    :meth:`aux_initial`, with rates :meth:`aux_rate`; every engine hands them to
    :meth:`evaluate`.
    """

    def __init__(self, model: Model, wind=None, wave_amplitude: float = 0.0,
                 wave_period: float = 1.0, switches: LoadSwitches = LoadSwitches(),
                 hydro=None, wave_shared: bool = False, wind_shielding: bool = False):
        self.model = model
        self.hydro = hydro
        self.aux_size = 0 if hydro is None else hydro.aux_size
        self.wind = wind
        self.wave_amplitude = float(wave_amplitude)
        self.wave_period = float(wave_period)
        #: Eq. 25's torque shared by the bodies in proportion to their weight (scenario
        #: ``waves.excitation = "eq25-shared"``) instead of acting on body 1 alone
        self.wave_shared = bool(wave_shared)
        #: Eq. 27's area as the silhouette (scenario ``wind.shielding``): each hull's exposed
        #: height less the heights of the hulls upwind of it (:func:`exposed_height`)
        self.wind_shielding = bool(wind_shielding)
        self.switches = switches
        env = model.environment
        self._weight = np.array([b.mass * env.g for b in model.bodies])
        self._hulls = [(b.index, b.hull, b.length, b.hull_area, b.damping)
                       for b in model.bodies if b.hull is not None]
        self._rho_g = env.rho_water * env.g
        self._q_air = WIND_PRESSURE * env.rho_air
        self._packed = None

    @property
    def packed(self):
        """``(par (C_SIZE,), wind values (L,))``: the loads as the compiled kernels take them
        (hmm_core.compiled.layout; ``par[C_PROFILE]`` is 0, a case sets it from its schedule)."""
        if self._packed is None:
            self._packed = _pack(self)
        return self._packed

    def with_switches(self, **kw) -> "Loads":
        """A copy with some loads switched (e.g. ``gravity=False``)."""
        new = Loads.__new__(Loads)
        new.__dict__.update(self.__dict__)
        new.switches = replace(self.switches, **kw)
        new._packed = None
        return new

    def aux_initial(self) -> np.ndarray:
        """The auxiliary states at t = 0 (the radiation memory at rest: zeros)."""
        return np.zeros(self.aux_size)

    def aux_rate(self, base_state, aux, states=None) -> np.ndarray:
        """The auxiliary states' rates at a base state ``[x, y, θ, ẋ, ẏ, θ̇]`` (world);
        ``states``: the body states there (needed when a hull other than body 1's is wet)."""
        if self.hydro is None:
            return np.zeros(0)
        return self.hydro.aux_rate(base_state, aux, states)

    def _aux(self, aux) -> np.ndarray:
        """``aux`` checked (None: the memory at rest)."""
        if aux is None:
            return np.zeros(self.aux_size)
        return float_array(aux, (self.aux_size,), "aux", "the loads' auxiliary states")

    def _add_hydro(self, t, s: BodyStates, aux, force, torque):
        f = self.hydro.generalized_force(t, self._aux(aux), waves_on=self.switches.waves)
        self.hydro.add_wrenches(f, s, force, torque)

    def wind_speed(self, t: float) -> float:
        """Total wind speed at ``t`` (m/s); 0 with the wind off or absent."""
        if self.wind is None or not self.switches.wind:
            return 0.0
        return float(self.wind(t))

    def wave_torque(self, t: float) -> float:
        """Eq. 25 torque on body 1 at ``t`` (N·m)."""
        if self.wave_amplitude == 0.0 or not self.switches.waves:
            return 0.0
        return self.wave_amplitude * np.cos(2.0 * np.pi * t / self.wave_period)

    def evaluate(self, t: float, s: BodyStates, aux=None):
        """World forces at the COMs ``(n, 2)`` N and torques about the COMs ``(n,)`` N·m.

        The compiled loads of every engine (``hmm_core.compiled.batchkernel.loads_of``); they
        compute exactly what :meth:`evaluate_reference` computes (tested to round-off).
        """
        body, topo, hull = self.model.packed
        par, values = self._packed or self.packed
        n = body.shape[0]
        force = np.empty((n, 2))
        torque = np.empty(n)
        states = batchkernel.BodyArrays(float_array(s.origin, (n, 2), "states.origin"),
                                        float_array(s.angle, (n,), "states.angle"),
                                        float_array(s.com, (n, 2), "states.com"),
                                        float_array(s.com_vel, (n, 2), "states.com_vel"),
                                        float_array(s.omega, (n,), "states.omega"))
        batchkernel.loads_of(float(t), states, batchkernel.ModelArrays(body, topo, hull),
                             self.model.kmax, par.reshape(1, -1), values.reshape(1, -1), force,
                             torque)
        if self.hydro is not None:
            self._add_hydro(t, s, aux, force, torque)
        return force, torque

    def evaluate_reference(self, t: float, s: BodyStates, aux=None):
        """The plain numpy loads (the reference of :meth:`evaluate`)."""
        n = self.model.n
        sw = self.switches
        force = np.zeros((n, 2))
        torque = np.zeros(n)
        if sw.gravity:
            force[:, 1] -= self._weight
        v = self.wind_speed(t)
        pressure = self._q_air * v * abs(v)
        do_water = sw.hydrostatics or sw.damping
        above = {}                       # hull index -> (y_lo, y_max, x centre) above y = 0
        for i, hull, length, a_hull, damping in self._hulls:
            world = transform(hull, s.origin[i], s.angle[i])
            com = s.com[i]
            if do_water:
                sub = clip_below(world, 0.0)
                a, c = area_centroid(sub) if len(sub) else (0.0, None)
                if a > 0.0:
                    if sw.hydrostatics:
                        fb = self._rho_g * length * a
                        force[i, 1] += fb
                        torque[i] += (c[0] - com[0]) * fb
                    if sw.damping:
                        f = a / a_hull
                        force[i, 0] -= f * damping[0] * s.com_vel[i, 0]
                        force[i, 1] -= f * damping[1] * s.com_vel[i, 1]
                        torque[i] -= f * damping[2] * s.omega[i]
            if pressure != 0.0:
                # the part above y = 0 of a connected polygon spans [max(ymin, 0), ymax]
                ymax = world[:, 1].max()
                if ymax > 0.0:
                    above[i] = (max(world[:, 1].min(), 0.0), ymax,
                                0.5 * (world[:, 0].min() + world[:, 0].max()))
        for i, hull, length, a_hull, damping in self._hulls:
            if i in above:
                y_lo, ymax, xc = above[i]
                if self.wind_shielding:  # upwind: the smaller x centre when blowing to +x
                    cover = [(a, b) for j, (a, b, x) in above.items()
                             if j != i and np.sign(pressure) * (x - xc) < 0.0]
                    h, yc = exposed_height(y_lo, ymax, cover)
                else:
                    h, yc = ymax - y_lo, 0.5 * (y_lo + ymax)
                fx = pressure * length * h
                force[i, 0] += fx
                torque[i] -= (yc - s.com[i][1]) * fx
        if self.wave_amplitude != 0.0 and sw.waves:
            if self.wave_shared:       # Φ_FWA_i: body i's share m_i / Σ m of the torque
                torque += self.wave_torque(t) * (self._weight / self._weight.sum())
            else:
                torque[0] += self.wave_torque(t)
        if self.hydro is not None:
            self._add_hydro(t, s, aux, force, torque)
        return force, torque


def exposed_height(lo: float, hi: float, cover) -> tuple[float, float]:
    """The height and the centroid height of ``[lo, hi]`` less the union of the intervals
    ``cover`` (``[(a, b)]``): the part of a hull's exposed height that the hulls upwind of it
    leave to the wind (``wind.shielding``). With nothing exposed: ``(0, (lo + hi) / 2)``."""
    cuts = sorted({lo, hi} | {min(max(x, lo), hi) for ab in cover for x in ab})
    h = m = 0.0
    for a, b in zip(cuts, cuts[1:]):
        mid = 0.5 * (a + b)
        if not any(c0 < mid < c1 for c0, c1 in cover):
            h += b - a
            m += (b - a) * mid
    return h, (m / h if h > 0.0 else 0.5 * (lo + hi))


def _pack(loads: Loads):
    sw = loads.switches
    par = np.zeros(L.C_SIZE)
    par[L.C_GRAVITY] = float(sw.gravity)
    par[L.C_HYDRO] = float(sw.hydrostatics)
    par[L.C_DAMP] = float(sw.damping)
    par[L.C_WAVES] = float(sw.waves and loads.wave_amplitude != 0.0)
    par[L.C_WAVE_AMP] = loads.wave_amplitude
    par[L.C_WAVE_PERIOD] = loads.wave_period
    par[L.C_WAVE_SHARED] = float(loads.wave_shared)
    par[L.C_WIND_SHIELD] = float(loads.wind_shielding)
    par[L.C_RHO_G] = loads._rho_g
    par[L.C_Q_AIR] = loads._q_air
    values = np.zeros(1)
    wind = loads.wind
    if wind is not None and sw.wind:
        par[L.C_WIND] = 1.0
        par[L.C_WIND_MEAN] = wind.mean
        if wind.values is not None:
            values = np.ascontiguousarray(wind.values, dtype=float)
            par[L.C_WIND_DT] = wind.dt
            par[L.C_WIND_N] = len(values)
    return par, values
