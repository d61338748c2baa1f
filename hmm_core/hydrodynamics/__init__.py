"""The base hull's BEM hydrodynamics: the database (Capytaine's dataset), the
``[hydrodynamics]`` option, the radiation fit and the Cummins terms in the time domain.
"""
