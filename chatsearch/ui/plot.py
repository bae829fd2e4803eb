"""Small terminal line plots (rich Text): one glyph per series on a character grid."""

from __future__ import annotations

import numpy as np
from rich.text import Text

GLYPHS = "*o+x#@%&"


def line_plot(series: dict[str, tuple[np.ndarray, np.ndarray]], width: int = 60, height: int = 12,
              y_label: str = "", x_label: str = "") -> Text:
    xs = np.concatenate([s[0] for s in series.values()])
    x0, x1 = float(xs.min()), float(xs.max()) or 1.0
    grid = [[" "] * width for _ in range(height)]
    for k, (name, (x, y)) in enumerate(series.items()):
        g = GLYPHS[k % len(GLYPHS)]
        for xi, yi in zip(x, y):
            c = int(round((xi - x0) / max(x1 - x0, 1e-9) * (width - 1)))
            r = height - 1 - int(round(float(np.clip(yi, 0, 1)) * (height - 1)))
            grid[r][c] = g
    out = Text()
    for r, row in enumerate(grid):
        label = f"{1 - r / (height - 1):4.2f} |" if r % 3 == 0 else "     |"
        out.append(label + "".join(row) + "\n")
    out.append("     +" + "-" * width + "\n")
    out.append(f"      {x0:<10.0f}{x_label:^{max(0, width - 20)}}{x1:>10.0f}\n")
    out.append("      " + "   ".join(f"{GLYPHS[k % len(GLYPHS)]} {n}" for k, n in enumerate(series)))
    if y_label:
        out.append(f"   ({y_label})")
    return out
