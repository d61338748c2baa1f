"""The comparison's verdicts and report: the agreement measures and tolerance tiers, the
HTML/Markdown report with its figures, and the animation.
"""
