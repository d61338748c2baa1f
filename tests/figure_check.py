"""What of a drawn matplotlib figure is cut off or collides (tests/test_report.py and
tests/test_browser.py check the report's figures with it)."""


def figure_problems(fig) -> list[str]:
    """What of a drawn figure is cut off or collides: legend entries outside the figure,
    anything drawn beyond its edges, a panel's unit label or tick labels reaching into the
    panel to its left, a title into the panel above."""
    renderer = fig.canvas.get_renderer()
    W, H = fig.bbox.width, fig.bbox.height
    bad = []
    for lg in fig.legends:
        for t in lg.get_texts() + [h for h in lg.legend_handles]:
            b = t.get_window_extent(renderer)
            if b.x0 < 0 or b.x1 > W or b.y0 < 0 or b.y1 > H:
                bad.append(f"legend entry {getattr(t, 'get_text', lambda: t)()} at {b}")
    tb = fig.get_tightbbox(renderer).transformed(fig.dpi_scale_trans)
    if tb.x0 < -0.5 or tb.y0 < -0.5 or tb.x1 > W + 0.5 or tb.y1 > H + 0.5:
        bad.append(f"drawn beyond the figure: {tb} in {W} x {H}")
    axes = [a for a in fig.axes if a.axison]
    legend_bottom = min((lg.get_window_extent(renderer).y0 for lg in fig.legends), default=H)
    for ax in axes:
        box = ax.get_window_extent(renderer)
        left = [o.get_window_extent(renderer) for o in axes
                if o is not ax and o.get_window_extent(renderer).x1 <= box.x0
                and abs(o.get_window_extent(renderer).y0 - box.y0) < 1]
        ylab = ax.yaxis.get_tightbbox(renderer)           # tick labels and unit label
        for o in left:
            if ylab.x0 < o.x1:
                bad.append(f"{ax.get_title()}: y labels reach x = {ylab.x0:.0f} < {o.x1:.0f}")
        title = ax.title.get_window_extent(renderer)
        if title.y1 > legend_bottom:
            bad.append(f"{ax.get_title()}: title under the legend")
        above = [o.get_window_extent(renderer) for o in axes if o is not ax
                 and abs(o.get_window_extent(renderer).x0 - box.x0) < 1
                 and o.get_window_extent(renderer).y0 >= box.y1]
        for o in above:
            if title.y1 > o.y0:
                bad.append(f"{ax.get_title()}: title reaches into the panel above")
    return bad
