"""Seeing it: an animated GIF and a strip of frames of the system spreading.

Hull polygons in the world (one colour per body, named in a legend), bodies
without a hull drawn as links from their hinge to their children's hinges (a
diamond for a leaf), the hinges, the still-water line, the wind (arrow and
speed) and the wave state (the Eq. 24 wave-surface angle α(t) drawn as a tilted
line: the wave acts on the model only through the Eq. 25 torque), with a time
stamp. Poses come from a result table (sway, heave, roll, q2…qn) and the model.
"""
from __future__ import annotations

import io

import numpy as np

from hmm_core.problem.geometry import transform
from hmm_core.loads.hydrostatics import body_poses
from validation.output.files import write_atomic


def poses(system, frame):
    """World frame origins ``(r, n, 2)`` and angles ``(r, n)`` for every row of a result table."""
    m = system.model
    y0 = system.initial_base_state
    com0 = system.base_com(y0)
    c1 = m.bodies[0].com
    out_o, out_a = [], []
    qcols = [f"q{i + 1}" for i in range(1, m.n)]
    for _, row in frame.iterrows():
        th = y0[2] + np.radians(row["roll"])
        com = com0 + (row["sway"], row["heave"])
        c, s = np.cos(th), np.sin(th)
        origin = com - (c * c1[0] - s * c1[1], s * c1[0] + c * c1[1])
        q = np.concatenate(([0.0], np.radians(row[qcols].to_numpy(dtype=float))))
        o, a = body_poses(m, (origin[0], origin[1], th), q)
        out_o.append(o)
        out_a.append(a)
    return np.array(out_o), np.array(out_a)


def _wave_angle(system, t):
    w = system.scenario.waves
    if w is None or w.height == 0:
        return None
    lam = system.model.environment.g * w.period ** 2 / (2 * np.pi)
    return np.pi * w.height / lam * np.cos(2 * np.pi * t / w.period)


#: body colours, by position in the model file (the base first)
COLORS = ("#9a9a9a", "#d08c3a", "#5a9bd4", "#6bb36b", "#b65fb5", "#c9c24a", "#e07070", "#4fb0a8",
          "#8a7fd0", "#a0a060")
LINK = "#2b2b2b"


def _children(model):
    out = {b.index: [] for b in model.bodies}
    for b in model.bodies[1:]:
        out[b.parent].append(b.index)
    return out


def _link_points(model, o, b, kids):
    """The polyline of a body without a hull: its hinge (frame origin) to each child's hinge."""
    return [(o[b.index], o[c]) for c in kids[b.index]]


def _draw(ax, system, o, a, t, wind, limits, legend=True):
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Polygon

    m = system.model
    kids = _children(m)
    ax.clear()
    (x0, x1), (y0, y1) = limits
    ax.fill_between([x0, x1], [y0, y0], [0, 0], color="#cfe3f5", zorder=0)
    ax.axhline(0.0, color="#1f5fa8", lw=1.2, zorder=1)
    handles = []
    for b in m.bodies:
        col = COLORS[b.index % len(COLORS)]
        if b.hull is not None:
            w = transform(b.hull, o[b.index], a[b.index])
            ax.add_patch(Polygon(w, closed=True, fc=col, ec="k", lw=0.8, alpha=0.9, zorder=3))
            handles.append(Patch(fc=col, ec="k", lw=0.8, label=b.name))
            continue
        segs = _link_points(m, o, b, kids)
        massless = b.mass == 0
        for p, q in segs:
            ax.plot([p[0], q[0]], [p[1], q[1]], color=LINK if massless else col, lw=3.2,
                    solid_capstyle="round", zorder=5)
        if not segs or not massless:       # a leaf, or a body with mass but no hull
            com = transform(b.com[None, :], o[b.index], a[b.index])[0]
            ax.plot(*(o[b.index] if massless else com), marker="D", ms=6, color=LINK if massless
                    else col, mec="k", zorder=6)
        label = b.name + (" (massless link)" if massless else " (no hull)")
        handles.append(Line2D([], [], color=LINK if massless else col, lw=3.2,
                              marker=None if segs else "D", label=label))
    for b in m.bodies[1:]:                  # the hinges
        ax.plot(*o[b.index], "o", ms=4, mfc="white", mec="k", mew=0.8, zorder=7)
    alpha = _wave_angle(system, t)
    if alpha is not None:
        xs = np.array([x0 + 0.05 * (x1 - x0), x0 + 0.3 * (x1 - x0)])
        ax.plot(xs, (xs - xs.mean()) * np.tan(alpha) + 0.15 * y0, color="#1f5fa8", lw=2)
        ax.text(x0 + 0.02 * (x1 - x0), y0 + 0.06 * (y1 - y0),
                f"wave slope {np.degrees(alpha):+.2f}°", fontsize=8)
    # the wind in the top right corner, in axes fractions (the same place whatever the
    # domain): its label, then beside it an arrow pointing the way the wind blows
    ax.text(0.80, 0.93, f"wind {wind:+.1f} m/s", fontsize=8, ha="right", va="center",
            transform=ax.transAxes)
    if wind:
        tail, head = (0.83, 0.96) if wind > 0 else (0.96, 0.83)
        ax.annotate("", xy=(head, 0.93), xytext=(tail, 0.93), xycoords="axes fraction",
                    arrowprops=dict(arrowstyle="->", lw=2, color="#444", shrinkA=0, shrinkB=0))
    ax.text(0.02, 0.93, f"t = {t:6.2f} s", fontsize=10, family="monospace", va="center",
            transform=ax.transAxes)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if len(m.bodies) > 1:
        handles.append(Line2D([], [], ls="none", marker="o", ms=4, mfc="white", mec="k",
                              label="hinge"))
    if legend:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
                  frameon=False, title="bodies", title_fontsize=8)
    return handles


def _limits(system, o, a):
    m = system.model
    pts = [transform(b.hull, o[r, b.index], a[r, b.index])
           for r in range(len(o)) for b in m.bodies if b.hull is not None]
    pts.append(o.reshape(-1, 2))            # hinges and link ends
    p = np.vstack(pts)
    xm, ym = p.min(axis=0), p.max(axis=0)
    xc = 0.5 * (xm[0] + ym[0])
    half = max(0.5 * (ym[0] - xm[0]), 4.0) + 1.0
    return (xc - half, xc + half), (min(xm[1], -2.0) - 0.5, max(ym[1], 3.0) + 1.0)


#: resolution of the strip of frames (frames.png): three frames of 4 in and the legend make
#: it 1400 px wide
STRIP_DPI = 100


def animate(system, frame, gif_path=None, strip_path=None, every: float = 0.25, n_strip: int = 6):
    """Write a GIF (one frame every ``every`` s) and/or a strip of ``n_strip`` frames (PNG)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    step = max(1, int(round(every / system.scenario.output_dt)))
    sub = frame.iloc[::step].reset_index(drop=True)
    o, a = poses(system, sub)
    lim = _limits(system, o, a)
    if gif_path is not None:
        fig, ax = plt.subplots(figsize=(8.8, 4))
        fig.subplots_adjust(left=0.08, right=0.78, top=0.9, bottom=0.13)
        images = []
        for r in range(len(sub)):
            _draw(ax, system, o[r], a[r], float(sub["t"][r]), float(sub["wind_speed"][r]), lim)
            ax.set_title(system.scenario.name)
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=70)
            images.append(Image.open(io.BytesIO(buf.getvalue())).convert("P"))
        plt.close(fig)
        gif = io.BytesIO()
        images[0].save(gif, format="GIF", save_all=True, append_images=images[1:],
                       duration=int(every * 1000 / 2), loop=0)
        write_atomic(gif_path, lambda fh: fh.write(gif.getvalue()), mode="wb")
    if strip_path is not None:
        idx = np.unique(np.linspace(0, len(sub) - 1, n_strip).round().astype(int))
        n_strip = len(idx)              # a short run has fewer distinct frames
        ncol = min(3, n_strip)
        nrow = -(-n_strip // ncol)
        (x0, x1), (y0, y1) = lim
        w = 4.0                         # inches per frame: 400 px at STRIP_DPI
        h = w * (y1 - y0) / (x1 - x0) + 0.55
        fig, axes = plt.subplots(nrow, ncol, figsize=(w * ncol + 2.0, h * nrow + 0.4),
                                 squeeze=False)
        handles = []
        for k, ax in enumerate(axes.flat):
            if k >= n_strip:
                ax.axis("off")
                continue
            r = idx[k]
            handles = _draw(ax, system, o[r], a[r], float(sub["t"][r]),
                            float(sub["wind_speed"][r]), lim, legend=False)
        fig.legend(handles=handles, loc="upper right", fontsize=8, frameon=False,
                   title="bodies", title_fontsize=8)
        fig.suptitle(system.scenario.name)
        W, H = w * ncol + 2.0, h * nrow + 0.4
        fig.subplots_adjust(left=0.5 / W, right=1 - 2.0 / W, top=1 - 0.4 / H, bottom=0.45 / H,
                            wspace=0.25, hspace=0.3)
        png = io.BytesIO()
        fig.savefig(png, format="png", dpi=STRIP_DPI)
        plt.close(fig)
        write_atomic(strip_path, lambda fh: fh.write(png.getvalue()), mode="wb")
