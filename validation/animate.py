"""Seeing it: an animated GIF and a strip of frames of the system spreading.

Hull polygons in the world, the still-water line, the wind (arrow and speed)
and the wave state (the Eq. 24 wave-surface angle α(t) drawn as a tilted
line: the wave acts on the model only through the Eq. 25 torque), with a time
stamp. Poses come from a result table (MODEL.md §8 columns) and the model.
"""
from __future__ import annotations

import io

import numpy as np

from hmm_core.geometry import transform
from hmm_core.hydrostatics import body_poses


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


def _draw(ax, system, o, a, t, wind, limits):
    from matplotlib.patches import Polygon

    ax.clear()
    (x0, x1), (y0, y1) = limits
    ax.fill_between([x0, x1], [y0, y0], [0, 0], color="#cfe3f5", zorder=0)
    ax.axhline(0.0, color="#1f5fa8", lw=1.2, zorder=1)
    colors = ["#888888", "#d08c3a", "#5a9bd4", "#6bb36b", "#b65fb5", "#c9c24a"]
    for b in system.model.bodies:
        if b.hull is None:
            ax.plot(*o[b.index], "ko", ms=3, zorder=4)
            continue
        w = transform(b.hull, o[b.index], a[b.index])
        ax.add_patch(Polygon(w, closed=True, fc=colors[b.index % len(colors)], ec="k", lw=0.8,
                             alpha=0.9, zorder=3))
    alpha = _wave_angle(system, t)
    if alpha is not None:
        xs = np.array([x0 + 0.05 * (x1 - x0), x0 + 0.3 * (x1 - x0)])
        ax.plot(xs, (xs - xs.mean()) * np.tan(alpha) + 0.15 * y0, color="#1f5fa8", lw=2)
        ax.text(xs[0], 0.3 * y0, f"wave slope {np.degrees(alpha):+.2f}°", fontsize=8)
    if wind:
        L = 0.08 * (x1 - x0) * np.sign(wind)
        ax.annotate("", xy=(x1 - 0.15 * (x1 - x0) + L, 0.85 * y1),
                    xytext=(x1 - 0.15 * (x1 - x0), 0.85 * y1),
                    arrowprops=dict(arrowstyle="->", lw=2, color="#444"))
    ax.text(x1 - 0.3 * (x1 - x0), 0.72 * y1, f"wind {wind:+.1f} m/s", fontsize=8)
    ax.text(x0 + 0.02 * (x1 - x0), 0.88 * y1, f"t = {t:6.2f} s", fontsize=10, family="monospace")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _limits(system, o, a):
    pts = [transform(b.hull, o[r, b.index], a[r, b.index])
           for r in range(len(o)) for b in system.model.bodies if b.hull is not None]
    p = np.vstack(pts)
    xm, ym = p.min(axis=0), p.max(axis=0)
    xc = 0.5 * (xm[0] + ym[0])
    half = max(0.5 * (ym[0] - xm[0]), 4.0) + 1.0
    return (xc - half, xc + half), (min(xm[1], -2.0) - 0.5, max(ym[1], 3.0) + 1.0)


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
        fig, ax = plt.subplots(figsize=(8, 4))
        images = []
        for r in range(len(sub)):
            _draw(ax, system, o[r], a[r], float(sub["t"][r]), float(sub["wind_speed"][r]), lim)
            ax.set_title(system.scenario.name)
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=70)
            images.append(Image.open(io.BytesIO(buf.getvalue())).convert("P"))
        plt.close(fig)
        gif_path.parent.mkdir(parents=True, exist_ok=True)
        tmp = gif_path.with_suffix(".gif.tmp")
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                       duration=int(every * 1000 / 2), loop=0)
        tmp.replace(gif_path)
    if strip_path is not None:
        idx = np.linspace(0, len(sub) - 1, n_strip).round().astype(int)
        fig, axes = plt.subplots(n_strip, 1, figsize=(8, 2.6 * n_strip))
        for ax, r in zip(axes, idx):
            _draw(ax, system, o[r], a[r], float(sub["t"][r]), float(sub["wind_speed"][r]), lim)
        fig.suptitle(system.scenario.name)
        fig.tight_layout()
        strip_path.parent.mkdir(parents=True, exist_ok=True)
        tmp = strip_path.with_suffix(".png.tmp")
        fig.savefig(tmp, format="png", dpi=70)
        plt.close(fig)
        tmp.replace(strip_path)
