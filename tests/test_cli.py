import json
import subprocess
import sys

import pytest

from chatsearch.cli import main
from chatsearch.world.regions import DEFAULT_MAP, list_regions

from conftest import DATA


def test_maps_list_json(capsys):
    assert main(["maps", "list", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n"] == len(list_regions()) >= 35 and out["default"] == DEFAULT_MAP
    row = next(r for r in out["maps"] if r["name"] == DEFAULT_MAP)
    assert row["default"] and row["buildings"] >= 5 and 190 <= row["width_m"] <= 210


def test_maps_list_table(capsys):
    assert main(["maps", "list"]) == 0
    out = capsys.readouterr().out
    assert DEFAULT_MAP in out and "(default)" in out and "bundled regions" in out


def test_maps_show_default_and_file(capsys):
    assert main(["maps", "show", "--width", "60"]) == 0
    out = capsys.readouterr().out
    assert DEFAULT_MAP in out and "legend" in out and "OpenStreetMap" in out
    assert main(["maps", "show", str(DATA / "tiny.osm")]) == 0
    assert "tiny: " in capsys.readouterr().out


@pytest.mark.parametrize("args, msg", [
    (["maps", "show", "nowhere-street"], "unknown map 'nowhere-street'"),
    (["maps", "show", "missing.geojson"], "missing.geojson: no such file"),
    (["maps", "show", str(DATA / "no_buildings.osm")], "no buildings"),
    (["maps", "show", "--width", "3"], "too narrow"),
])
def test_bad_input_one_line_exit_2(capsys, args, msg):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert msg in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_malformed_geojson_file(tmp_path, capsys):
    p = tmp_path / "bad.geojson"
    p.write_text('{"type": "FeatureCollection", "features": [')
    assert main(["maps", "show", str(p)]) == 2
    assert "malformed JSON" in capsys.readouterr().err


def test_usage_error_is_one_line():
    r = subprocess.run([sys.executable, "-m", "chatsearch", "maps", "show", "--width", "x"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "invalid int value" in r.stderr


def test_console_script_and_module_agree(tmp_path):
    p = tmp_path / "bad.osm"
    p.write_text("<osm><node id=")
    for cmd in (["chatsearch"], [sys.executable, "-m", "chatsearch"]):
        exe = cmd if cmd[0] != "chatsearch" else [str(__import__("pathlib").Path(sys.executable).parent / "chatsearch")]
        r = subprocess.run(exe + ["maps", "show", str(p)], capture_output=True, text=True)
        assert r.returncode == 2 and "not a readable OSM file" in r.stderr and "Traceback" not in r.stderr
