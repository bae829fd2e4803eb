"""PNG figures via matplotlib (Agg): likelihood maps with building outlines, NLL histograms."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from chatsearch.world.types import Grid, Map



def _save(plt, fig, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` and free it."""
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path

def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_map(ax, m: Map, highlight: str | None = None, labels: bool = True) -> None:
    """Building outlines (numbered), roads and entrances on a matplotlib axis; ``highlight`` (a
    landmark id) in white: a building's outline, a street's centre line, a point's marker."""
    import shapely

    for r in m.roads:
        x, y = r.centerline.xy
        ax.plot(x, y, color="0.6", lw=max(0.4, r.width / 4), alpha=0.5, solid_capstyle="round")
    for b in m.buildings:
        polys = [b.footprint] if b.footprint.geom_type == "Polygon" else list(b.footprint.geoms)
        for poly in polys:
            for ring in [poly.exterior, *poly.interiors]:
                x, y = ring.xy
                ax.plot(x, y, color="white" if b.id == highlight else "0.85", lw=1.6 if b.id == highlight else 0.8)
        if labels:
            p = shapely.point_on_surface(b.footprint)
            ax.text(p.x, p.y, str(b.number), color="white", fontsize=7, ha="center", va="center")
        for ex, ey in b.entrances:
            ax.plot(ex, ey, "o", ms=3, color="#ffd700")
    if highlight and not any(b.id == highlight for b in m.buildings):
        for part in shapely.get_parts(m.landmark(highlight).geometry):
            if part.geom_type == "Point":
                ax.plot(part.x, part.y, "o", ms=7, mfc="none", mec="white", mew=1.6)
            else:
                ax.plot(*part.xy, color="white", lw=1.6)
    ax.set_xlim(m.bounds[0], m.bounds[2])
    ax.set_ylim(m.bounds[1], m.bounds[3])
    ax.set_aspect("equal")


def likelihood_png(m: Map, grid: Grid, heat: np.ndarray, path: str | Path, title: str,
                   highlight: str | None = None, vmax: float = 1.0) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 6), dpi=120)
    x0, y0, x1, y1 = grid.bounds
    im = ax.imshow(heat, origin="lower", extent=(x0, x1, y0, y1), cmap="inferno", vmin=0.0, vmax=vmax)
    draw_map(ax, m, highlight)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, north)")
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
    if m.attribution:
        fig.text(0.01, 0.005, m.attribution, fontsize=5, color="0.4")
    fig.tight_layout()
    return _save(plt, fig, path)


def nll_histograms_png(nll: dict[str, np.ndarray], path: str | Path, note: str = "") -> Path:
    """The paper's histogram figure: per-judgement NLL on [0, 2], one panel per model."""
    plt = _plt()
    names = list(nll)
    fig, axes = plt.subplots(1, len(names), figsize=(3.2 * len(names), 3.0), dpi=120, squeeze=False, sharey=True)
    bins = np.linspace(0.0, 2.0, 41)
    for ax, name in zip(axes[0], names):
        v = nll[name]
        ax.hist(np.clip(v, 0, 2), bins=bins, color="#4c72b0")
        ax.set_title(f"{name}: mean {v.mean():.3f}, sd {v.std(ddof=1):.3f}", fontsize=8)
        ax.set_xlabel("NLL (values above 2 in the last bin)")
    axes[0][0].set_ylabel("judgements")
    if note:
        fig.suptitle(note, fontsize=8)
    fig.tight_layout()
    return _save(plt, fig, path)


def grid_panel_png(m: Map, grid: Grid, rows: list[tuple[str, list[tuple[str, np.ndarray]]]], path: str | Path,
                   title: str, highlight: str | None = None, zoom: tuple[float, float, float, float] | None = None) -> Path:
    """A table of likelihood maps: one row per model, one column per relation."""
    plt = _plt()
    nr, nc = len(rows), max(len(r[1]) for r in rows)
    fig, axes = plt.subplots(nr, nc, figsize=(2.6 * nc, 2.7 * nr), dpi=120, squeeze=False)
    x0, y0, x1, y1 = grid.bounds
    for i, (row_name, cols) in enumerate(rows):
        for j, (col_name, h) in enumerate(cols):
            ax = axes[i][j]
            ax.imshow(h, origin="lower", extent=(x0, x1, y0, y1), cmap="inferno", vmin=0.0, vmax=1.0)
            draw_map(ax, m, highlight, labels=False)
            if zoom:
                ax.set_xlim(zoom[0], zoom[2]); ax.set_ylim(zoom[1], zoom[3])
            ax.set_xticks([]); ax.set_yticks([])
            if i == 0:
                ax.set_title(col_name, fontsize=9)
            if j == 0:
                ax.set_ylabel(row_name, fontsize=9)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return _save(plt, fig, path)


def success_png(curves: dict[str, tuple[np.ndarray, np.ndarray]], path: str | Path, title: str) -> Path:
    """Success rate vs step limit, one line per mode (the paper's figure)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    for mode, (x, y) in curves.items():
        ax.plot(x, y, label=mode)
    ax.set_xlabel("step limit")
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return _save(plt, fig, path)
