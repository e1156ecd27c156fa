"""The sweep figure (paper Figs. 3-4 style): every run as a marker in (x, omega),
red circles overwhirling, blue crosses twirling (grey: undecided, black: diverged or
failed), the fitted power law omega_c = c x^m as a dashed line, and the exponent with
its 95 % interval in the legend; log-log axes. A hopf sweep's cube (omega_HB, computed
from the linear stability of the steady state) is drawn as a line of filled diamonds with
its fit dotted, alone or over the time-domain runs of the same study (``hopf=``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline.sweeps.classify import DIVERGED, FAILED, OVERWHIRLING, TWIRLING, UNDECIDED

STYLE = {
    OVERWHIRLING: dict(marker="o", mfc="none", mec="tab:red", ls="none", label="overwhirling"),
    TWIRLING: dict(marker="x", color="tab:blue", ls="none", label="twirling"),
    UNDECIDED: dict(marker="s", mfc="none", mec="0.5", ls="none", label="undecided"),
    DIVERGED: dict(marker="^", mfc="none", mec="k", ls="none", label="diverged/failed"),
    FAILED: dict(marker="^", mfc="none", mec="k", ls="none", label="diverged/failed"),
}


def sweep_figure(ds, path: str | Path) -> Path:
    """One sweep's figure, written to path (PNG; a PDF beside it)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, ax = plt.subplots(figsize=(5.0, 4.0))
    draw_sweep(ax, ds)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=150)
    if path.suffix == ".png":
        fig.savefig(path.with_suffix(".pdf"))
    plt.close(fig)
    tmp.replace(path)
    return path


def series_selections(ds, series: list[str]) -> list[dict]:
    """Every combination of the series axes' values as a selection dict ([{}] for none)."""
    if not series:
        return [dict()]
    grid = np.array(np.meshgrid(*[ds[s].values for s in series], indexing="ij"))
    return [dict(zip(series, c, strict=False)) for c in grid.reshape(len(series), -1).T]


def _fit_of(ds, x: str, sel: dict):
    """(m, c, m_lo, m_hi) of the cube's fit over x at the selection."""
    from pipeline.sweeps.cube import fit_values

    return fit_values(ds, x, sel, ("m", "c", "m_lo", "m_hi"))


def draw_hopf(ax, hds, x: str | None = None, label_prefix: str = "omega_HB") -> str:
    """omega_HB of a hopf sweep's cube against axis x: filled diamonds joined per series,
    the fitted power law dotted with m and its 95 % interval; returns the abscissa."""
    axes = json.loads(hds.attrs["axes"])
    xs = list(axes)
    x = x if x in xs else max(xs, key=lambda a: (hds.sizes[a], -xs.index(a)))
    series = [a for a in xs if a != x]
    name = next(v for v in hds.data_vars if v.endswith("_hb"))
    fm = f"fit_m_{x}"
    for i, sel in enumerate(series_selections(hds, series)):
        y = hds[name].sel(sel) if sel else hds[name]
        tag = ", ".join(f"{k} = {v:.4g}" for k, v in sel.items())
        ax.plot(hds[x].values, y.values, "D-", color=f"C{(i + 4) % 10}", ms=5, lw=0.8,
                label=f"{label_prefix}{' (' + tag + ')' if tag else ''}")
        if fm in hds:
            m, c, lo, hi = _fit_of(hds, x, sel)
            if np.isfinite(m):
                xx = np.geomspace(float(hds[x].min()) * 0.9, float(hds[x].max()) * 1.1, 50)
                iv = f" [{lo:.3f}, {hi:.3f}]" if np.isfinite(lo) and hi > lo else ""
                ax.plot(xx, c * xx**m, ":", color=f"C{(i + 4) % 10}",
                        label=f"{label_prefix} fit: m = {m:.3f}{iv}")
    return x


def _log_axes(ax, ds, x: str, yname: str, yunit: str) -> None:
    """Log-log axes with ticks at the swept values and plain-number labels."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    # ticks at the swept values, plain numbers (log minor labels collide)
    ax.xaxis.set_major_locator(FixedLocator(np.unique(ds[x].values)))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}" if str(v)[0] in "2357" else ""))
    ax.tick_params(axis="y", which="minor", labelsize=7)
    ax.set_xlabel(f"{x} [{ds[x].attrs.get('units', '')}]")
    ax.set_ylabel(f"{yname} [{yunit}]")
    ax.legend(fontsize=7, loc="best")


def draw_sweep(ax, ds, title: str | None = None, xaxis: str | None = None, hopf=None) -> None:
    """Draw a sweep cube on ax: runs as markers, critical values, fitted power laws.

    xaxis: the axis on the abscissa (default: the non-critical axis with the most values);
    the other axes give one fitted line each. hopf: the cube of the same study's hopf
    sweep, drawn on top (draw_hopf). A hopf cube alone is drawn by draw_hopf."""
    if ds.attrs.get("sweep_mode") == "hopf":
        x = draw_hopf(ax, ds, xaxis)
        if title is None:
            fm = ds.get(f"fit_m_{x}")
            paper = fm.attrs.get("paper_m") if fm is not None else None
            title = ds.attrs["sweep_name"] + (f": paper m = {paper:g}" if paper is not None else "")
        ax.set_title(title, fontsize=10)
        name = next(v for v in ds.data_vars if v.endswith("_hb"))
        _log_axes(ax, ds, x, name, ds[name].attrs.get("units", ""))
        return
    crit = ds.attrs.get("critical_key", "")
    axes = json.loads(ds.attrs["axes"])  # alias -> scene key
    cname = None
    for v in ds.data_vars:
        if v.endswith("_c") and ds[v].attrs.get("scene_key") == crit:
            cname = v
    yname = cname[:-2] if cname else None
    xs = [a for a in axes if a != yname]
    if not xs or yname is None:
        ax.text(0.5, 0.5, "nothing to plot (no x axis or no critical value)", ha="center")
        return
    # default abscissa: the axis with the most values (the others give the series)
    x = xaxis if xaxis in xs else max(xs, key=lambda a: (ds.sizes[a], -xs.index(a)))
    series = [a for a in xs if a != x]
    if ds.attrs["sweep_mode"] == "bisect":
        yvals = ds[yname]
    else:
        yvals = ds[yname].broadcast_like(ds["label"])
    lab = ds["label"]
    xv = ds[x].broadcast_like(lab)
    seen = set()
    for code, style in STYLE.items():
        sel = (lab == code).values
        if not sel.any():
            continue
        st = dict(style)
        if st["label"] in seen:
            st.pop("label")
        seen.add(style["label"])
        ax.plot(xv.values[sel], yvals.values[sel], ms=6, **st)
    # fitted lines (one per combination of the series axes)
    fm = f"fit_m_{x}"
    crit = ds[cname]
    if fm in ds:
        xx = np.geomspace(float(ds[x].min()) * 0.9, float(ds[x].max()) * 1.1, 50)
        for i, sel in enumerate(series_selections(ds, series)):
            m, c, lo, hi = _fit_of(ds, x, sel)
            cs = crit.sel(sel) if sel else crit
            tag = ", ".join(f"{k} = {v:.4g}" for k, v in sel.items())
            ax.plot(ds[x].values, cs.values, "k*", ms=7, label=f"{yname}_c" if i == 0 else None)
            if np.isfinite(m):
                iv = f" [{lo:.2f}, {hi:.2f}]" if np.isfinite(lo) else ""
                ax.plot(
                    xx,
                    c * xx**m,
                    "--",
                    color=f"C{i % 10}",
                    label=f"fit{' (' + tag + ')' if tag else ''}: m = {m:.3f}{iv}",
                )
        paper = ds[fm].attrs.get("paper_m")
        if title is None and paper is not None:
            title = f"{ds.attrs['sweep_name']}: paper m = {paper:g}"
    if hopf is not None:
        draw_hopf(ax, hopf, x)
    if title:
        ax.set_title(title, fontsize=10)
    _log_axes(ax, ds, x, yname, ds[cname].attrs.get("units", ""))
