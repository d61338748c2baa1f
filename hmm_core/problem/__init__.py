"""The problem: the input files (TOML), the model, the scenario, the System that joins
them, the hull geometry, input checks, errors and plausibility notes, the shipped files.
"""
