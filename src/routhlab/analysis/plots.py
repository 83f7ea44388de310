"""Atlas figures: verdict map over two parameters, bifurcation diagram along one, ensemble
deviation histograms."""

from __future__ import annotations

import json

import numpy as np

from ..paper import LABELS, PAPER_POINT
from ..stability.linear import VERDICTS
from .sweep import grid_of

COLOURS = {-1: "#ffffff", 0: "#999999", 1: "#d62728", 2: "#2ca02c", 3: "#98df8a", 4: "#1f77b4", 5: "#ff7f0e"}


def _mpl():
    from ..extras import pyplot
    return pyplot("plotting")


def plot_atlas(ds, label: str = "x1", mark: dict | None = None, path=None):
    """Verdict of equilibrium ``label`` over the first two swept parameters (``mark``: a point to mark)."""
    plt = _mpl()
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch
    axes, V = grid_of(ds, "verdict_by_label")
    names = list(axes)
    if len(names) < 2:
        raise ValueError("plot_atlas: needs a sweep over two parameters (use plot_bifurcation for one)")
    li = LABELS.index(label)
    A = V[..., li]
    while A.ndim > 2:
        A = A[..., 0]
    codes = sorted(COLOURS)
    cmap = ListedColormap([COLOURS[c] for c in codes])
    fig, ax = plt.subplots(figsize=(6, 4.5))
    X, Y = axes[names[0]], axes[names[1]]
    ax.pcolormesh(Y, X, A, cmap=cmap, vmin=-1.5, vmax=len(codes) - 1.5, shading="nearest")
    ax.set_xlabel(names[1])
    ax.set_ylabel(names[0])
    if mark:
        ax.plot([mark.get(names[1])], [mark.get(names[0])], "k*", ms=14, label="paper")
    present = sorted(set(np.unique(A).tolist()))
    ax.legend(handles=[Patch(color=COLOURS[c], label=VERDICTS[c] if c >= 0 else "absent") for c in present],
              fontsize=7, loc="best")
    ax.set_title(f"stability atlas of {label}")
    fig.tight_layout()
    if path:
        save_png(fig, path)
    return fig


def plot_bifurcation(ds, quantity: str = "max_real_part", path=None):
    """Each equilibrium's ``quantity`` along the first swept parameter, coloured by verdict."""
    plt = _mpl()
    axes, Q = grid_of(ds, quantity)
    _, V = grid_of(ds, "verdict")
    name = list(axes)[0]
    x = axes[name]
    while Q.ndim > 2:
        Q, V = Q[:, 0], V[:, 0]
    fig, ax = plt.subplots(figsize=(6, 4))
    for c in sorted(COLOURS):
        if c < 0:
            continue
        m = V == c
        if m.any():
            xi = np.broadcast_to(x[:, None], m.shape)[m]
            ax.plot(xi, Q[m], ".", color=COLOURS[c], label=VERDICTS[c])
    ax.set_xlabel(name)
    ax.set_ylabel(quantity)
    ax.legend(fontsize=7)
    fig.tight_layout()
    if path:
        save_png(fig, path)
    return fig


def plot_ensemble(ds, path=None):
    """Histograms of the members' maximum deviation and FTLE (all grid points)."""
    plt = _mpl()
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
    dev = ds["max_deviation"].values.ravel()
    ftle = ds["ftle"].values.ravel()
    dev, ftle = dev[np.isfinite(dev) & (dev > 0)], ftle[np.isfinite(ftle)]
    if dev.size:
        ax[0].hist(np.log10(dev), bins=40)
    ax[0].set_xlabel("log10 max deviation")
    if ftle.size:
        ax[1].hist(ftle, bins=40)
    ax[1].set_xlabel("FTLE")
    fig.tight_layout()
    if path:
        save_png(fig, path)
    return fig


def plot_any(ds, path, label="x1"):
    """The figure an atlas calls for; hinged-pair atlases mark the paper's parameter point."""
    kind = ds.attrs.get("routhlab_kind", "")
    if kind == "atlas-ensemble":
        return plot_ensemble(ds, path)
    d = json.loads(ds.attrs["sweep"])
    if len(d["params"]) >= 2:
        names = [p[0] for p in d["params"]]
        mark = None
        if d["spec"]["builder"] == "hinged_pair" and all(n in PAPER_POINT for n in names[:2]):
            mark = {n: PAPER_POINT[n] for n in names[:2]}
        return plot_atlas(ds, label, mark=mark, path=path)
    return plot_bifurcation(ds, path=path)


def save_png(fig, path, dpi: int = 100) -> None:
    """``fig`` written to ``path`` as PNG all at once (no half-written file on a crash), with the
    permissions of a plain open() (not mkstemp's 0600)."""
    import io
    from pathlib import Path

    from ..integrity import write_atomic
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    write_atomic(Path(path), buf.getvalue())
