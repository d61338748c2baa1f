"""What every tool writes and reads back: output folders (atomic files, manifests, the lock,
checks of a previous run's folder), progress lines, and a run's results read back
(``load_results``).
"""
