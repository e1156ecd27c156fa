"""Figures of single runs: rod snapshots with tip path or marker trails, the axis
(buckling) angle over time, and animations (paper Figs. 2 and 6).

All functions read a run's netCDF Dataset (full output: X) and never simulate.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation  # noqa: E402

VIEWS = {"side": (0, 2, "x (um)", "z (um)"), "top": (0, 1, "x (um)", "y (um)")}


def nearest_index(times, t):
    return int(np.argmin(np.abs(np.asarray(times) - t)))


def _limits(ds, view):
    i, j, _, _ = VIEWS[view]
    X = ds.X.values
    lo = np.minimum(X[..., i].min(), -0.5), np.minimum(X[..., j].min(), -0.2)
    hi = np.maximum(X[..., i].max(), 0.5), X[..., j].max()
    pad = 0.1 * max(hi[0] - lo[0], hi[1] - lo[1])
    return (lo[0] - pad, hi[0] + pad), (lo[1] - pad, hi[1] + pad)


def draw_rod(ax, ds, k, view="side", tip_path=True, trail_s=None, color="k", limits=None):
    """Draw the rod at output index k in a projection, with the tip path so far
    and (if the run has markers) the marker trails over the last trail_s seconds."""
    i, j, xl, yl = VIEWS[view]
    X = ds.X.values
    t = ds.time.values
    if tip_path:
        ax.plot(X[: k + 1, -1, i], X[: k + 1, -1, j], "-", color="tab:blue", lw=0.8)
    if trail_s is not None and "markers" in ds:
        Y = ds.markers.values
        k0 = nearest_index(t, t[k] - trail_s)
        for m in range(Y.shape[1]):
            ax.plot(Y[k0 : k + 1, m, i], Y[k0 : k + 1, m, j], "-", color="tab:red", lw=0.8)
            ax.plot(Y[k, m, i], Y[k, m, j], ".", color="tab:red", ms=3)
    ax.plot(X[k, :, i], X[k, :, j], "-", color=color, lw=1.5)
    ax.plot([X[k, 0, i]], [X[k, 0, j]], "s", color="0.3", ms=5)
    lims = limits or _limits(ds, view)
    ax.set_xlim(*lims[0])
    ax.set_ylim(*lims[1])
    ax.set_aspect("equal")
    ax.set_xlabel(xl)
    ax.set_ylabel(yl)
    ax.set_title(f"t = {t[k] * 1e3:.1f} ms", fontsize=9)


def draw_angle(ax, ds, label=None, shade=None, **kw):
    """Axis angle (degrees) against time (ms); shade = list of (t0, t1, label) intervals."""
    t = ds.time.values * 1e3
    ax.plot(t, ds.axis_angle.values, label=label, **kw)
    for t0, t1, lab in shade or []:
        ax.axvspan(t0 * 1e3, t1 * 1e3, color="0.9", zorder=0)
        ax.text(0.5 * (t0 + t1) * 1e3, 0.97, lab, ha="center", va="top", fontsize=8,
                transform=ax.get_xaxis_transform())
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("axis angle (degree)")
    ax.set_xlim(t[0], t[-1])


def save(fig, path: Path):
    """Write path.png and path.pdf (300 dpi)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path.with_suffix(".png"), dpi=200, bbox_inches="tight")
    fig.savefig(path.with_suffix(".pdf"), bbox_inches="tight")
    plt.close(fig)
    return path.with_suffix(".png")


def snapshot_figure(ds, times, title, shade=None, trail_s=None, view="side"):
    """A row of rod snapshots above the axis angle over time."""
    n = len(times)
    fig = plt.figure(figsize=(2.0 * n + 1, 6.5))
    gs = fig.add_gridspec(2, n, height_ratios=[2.2, 1])
    lims = _limits(ds, view)
    for c, tt in enumerate(times):
        ax = fig.add_subplot(gs[0, c])
        draw_rod(ax, ds, nearest_index(ds.time.values, tt), view=view, trail_s=trail_s,
                 tip_path=trail_s is None, limits=lims)
        if c:
            ax.set_ylabel("")
    ax = fig.add_subplot(gs[1, :])
    draw_angle(ax, ds, shade=shade, color="k")
    for tt in times:
        ax.axvline(tt * 1e3, color="tab:blue", lw=0.6, ls=":")
    fig.suptitle(title, fontsize=11)
    return fig


def animate(ds, path: Path, fps: int = 20, max_frames: int = 200, title: str = "") -> Path:
    """GIF of the rod seen from the side (x-z) and from above (x-y), with the tip path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    T = ds.sizes["time"]
    frames = np.unique(np.linspace(0, T - 1, min(T, max_frames)).astype(int))
    fig, axes = plt.subplots(1, 2, figsize=(8, 4.5))
    lims = {v: _limits(ds, v) for v in VIEWS}

    def update(k):
        for ax, v in zip(axes, ("side", "top")):
            ax.cla()
            draw_rod(ax, ds, k, view=v, tip_path=True, trail_s=0.005, limits=lims[v])
        fig.suptitle(f"{title}  t = {ds.time.values[k] * 1e3:.1f} ms", fontsize=10)
        return []

    anim = animation.FuncAnimation(fig, update, frames=frames, blit=False)
    anim.save(path, writer=animation.PillowWriter(fps=fps))
    plt.close(fig)
    return path
