import io
import re

from rich.console import Console

from chatsearch.ui.mapview import MapView
from chatsearch.world.regions import load_map


def render(m, width, colour):
    buf = io.StringIO()
    con = Console(file=buf, width=width, force_terminal=colour, color_system="truecolor" if colour else None,
                  no_color=not colour, legacy_windows=False)
    con.print(MapView(m))
    return buf.getvalue()


def test_fits_width_and_numbers_every_building():
    m = load_map()
    for colour in (True, False):
        out = render(m, 160, colour)
        plain = re.sub(r"\x1b\[[0-9;]*m", "", out)
        lines = plain.splitlines()
        assert max(len(ln) for ln in lines) <= 160
        numbers = {int(n) for n in re.findall(r"\d+", "\n".join(lines[2:-3]))}
        assert numbers == set(range(1, len(m.buildings) + 1))


def test_no_colour_uses_glyphs_and_legend(two_blocks):
    out = render(two_blocks, 40, colour=False)
    assert "\x1b[" not in out
    assert "legend: # building (number = id) . road e entrance" in " ".join(out.split())  # may wrap
    body = out.splitlines()[1:-1]
    assert any("#" in ln for ln in body) and any("." in ln for ln in body) and any("e" in ln for ln in body)


def test_colour_uses_half_blocks(two_blocks):
    out = render(two_blocks, 40, colour=True)
    assert "▀" in out and "\x1b[" in out and "legend" in out


def test_narrow_terminal_stays_readable():
    m = load_map()
    out = render(m, 30, colour=False)
    assert max(len(ln) for ln in out.splitlines()) <= 30
    assert "#" in out
