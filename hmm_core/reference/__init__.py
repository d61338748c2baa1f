"""The plain reference solver, written from the paper: the 4×4 homogeneous matrices,
Eq. 23 in numpy, and the common RK4 every engine that does not step itself uses, with its
results (``Result``).
"""
