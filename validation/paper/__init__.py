"""The source paper's tables: the reproduction table (the paper's numbers against ours) and
the diagnosis of every item that does not hold.
"""
