"""The compiled solver (numba): the packed layouts, the batch kernel (engine ``hmm``'s
solve and RK4, one case or many), the batches, and the small formulas and 3×3 solves the
adapters share.
"""
