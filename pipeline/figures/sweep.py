"""The sweep figure (paper Figs. 3-4 style): every run as a marker in (x, omega),
red circles overwhirling, blue crosses twirling (grey: undecided, black: diverged or
failed), the fitted power law omega_c = c x^m as a dashed line, and the exponent with
its 95 % interval in the legend; log-log axes."""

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


def draw_sweep(ax, ds, title: str | None = None, xaxis: str | None = None) -> None:
    """Draw a sweep cube on ax: runs as markers, critical values, fitted power laws.

    xaxis: the axis on the abscissa (default: the non-critical axis with the most values);
    the other axes give one fitted line each."""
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
        combos = (
            [dict()]
            if not series
            else [
                dict(zip(series, c, strict=False))
                for c in np.array(np.meshgrid(*[ds[s].values for s in series], indexing="ij"))
                .reshape(len(series), -1)
                .T
            ]
        )
        xx = np.geomspace(float(ds[x].min()) * 0.9, float(ds[x].max()) * 1.1, 50)
        for i, sel in enumerate(combos):
            m = float(ds[fm].sel(sel)) if sel else float(ds[fm])
            c = float(ds[f"fit_c_{x}"].sel(sel)) if sel else float(ds[f"fit_c_{x}"])
            lo = float(ds[f"fit_m_lo_{x}"].sel(sel)) if sel else float(ds[f"fit_m_lo_{x}"])
            hi = float(ds[f"fit_m_hi_{x}"].sel(sel)) if sel else float(ds[f"fit_m_hi_{x}"])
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
    if title:
        ax.set_title(title, fontsize=10)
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
    ax.set_ylabel(f"{yname} [{ds[cname].attrs.get('units', '')}]")
    ax.legend(fontsize=7, loc="best")
