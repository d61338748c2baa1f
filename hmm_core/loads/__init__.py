"""The loads: the common loads every engine applies (weight, buoyancy, damping, wind,
the Eq. 25 wave torque), the hydrostatic equilibrium, the wind series and the joint
schedule.
"""
