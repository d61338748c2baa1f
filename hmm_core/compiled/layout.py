"""Data layouts of the compiled kernels: what each column of the packed arrays holds.

The compiled kernels (:mod:`hmm_core.compiled.kernels`, :mod:`hmm_core.compiled.batchkernel`) take a
model and a case as a few flat float arrays; this module names their columns. It imports nothing, so every module can
use it. The arrays are made by the objects they describe:
``Model.packed`` (``body``, ``topo``, ``hull``), ``Schedule.packed``
(``stages``), ``Loads.packed`` (``par``, wind ``values``).

Model, per body, the float table ``body`` (n, B_SIZE):

=========  ==================================================================
B_HX, B_HY hinge in the parent's frame (m)
B_CX, B_CY COM in the body frame (m)
B_J        9 entries: planar pseudo-inertia in the body frame, row major
           (rows/columns x, y, w; ``J[2, 2] = m``)
B_W        weight m g (N)
B_LEN      hull length out of plane (m), 0 without a hull
B_AREA     hull area (m²)
B_DMP      3 entries: damping c_x, c_y, c_θ
=========  ==================================================================

and the int vector ``topo`` (2n + 1,) = ``[parent (n) | hull offsets (n + 1)]``
into the vertex table ``hull`` (K, 2), body frame.

Case, the float vector ``par`` (C_SIZE,):

=====================  =====================================================
C_PROFILE              0 quintic, 1 cycloidal
C_GRAVITY … C_WIND     load switches (1.0 on)
C_WAVE_AMP, _PERIOD    Eq. 25 torque amplitude (N·m) and period (s)
C_WIND_MEAN, _DT, _N   mean wind (m/s), fluctuating series step (s) and length
                       (0: no fluctuating series)
C_RHO_G, C_Q_AIR       ρ_water g (N/m³), 0.625 ρ_air (kg/m³)
C_WAVE_SHARED          1.0: the Eq. 25 torque shared by the bodies by weight ("eq25-shared")
C_WIND_SHIELD          1.0: the wind on the silhouette, hulls shielding those downwind
=====================  =====================================================

and the stage table ``stages`` (S, 4): joint index, start (s), duration (s),
angle change (rad).
"""

B_HX, B_HY = 0, 1
B_CX, B_CY = 2, 3
B_J = 4
B_W = 13
B_LEN = 14
B_AREA = 15
B_DMP = 16
B_SIZE = 19

C_PROFILE = 0
C_GRAVITY, C_HYDRO, C_DAMP, C_WAVES, C_WIND = 1, 2, 3, 4, 5
C_WAVE_AMP, C_WAVE_PERIOD = 6, 7
C_WIND_MEAN, C_WIND_DT, C_WIND_N = 8, 9, 10
C_RHO_G, C_Q_AIR = 11, 12
C_WAVE_SHARED = 13
C_WIND_SHIELD = 14
C_SIZE = 15

PROFILE_CODE = {"quintic": 0, "cycloidal": 1}

#: status codes of a compiled run (0: running or finished; see hmm_core.compiled.batchkernel.run_rows_soa)
ST_OK, ST_BAD_STEP, ST_BAD_ROW = 0, 1, 2
