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


@pytest.mark.slow
def test_console_script_and_module_agree(tmp_path):
    p = tmp_path / "bad.osm"
    p.write_text("<osm><node id=")
    for cmd in (["chatsearch"], [sys.executable, "-m", "chatsearch"]):
        exe = cmd if cmd[0] != "chatsearch" else [str(__import__("pathlib").Path(sys.executable).parent / "chatsearch")]
        r = subprocess.run(exe + ["maps", "show", str(p)], capture_output=True, text=True)
        assert r.returncode == 2 and "not a readable OSM file" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.slow
def test_a_large_map_is_refused_with_how_to_cut_it_and_the_cut_searches(tmp_path, capsys):
    from conftest import ROOT

    from chatsearch.world.regions import load_map

    pbf = str(ROOT / "data/osm/Helsinki.osm.pbf")
    script = tmp_path / "lines.txt"
    script.write_text("the bag is near building 2\n")
    args = ["--grounder", "expert", "--parser", "rules", "--script", str(script), "--log", str(tmp_path / "s.jsonl")]
    assert main(["chat", "--map", pbf, *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "at most 600 m a side" in err[0] and f"chatsearch maps cut {pbf}" in err[0]
    out = tmp_path / "cut.geojson"
    assert main(["maps", "cut", pbf, "--around", "building 40", "--size", "200", "--out", str(out)]) == 0
    m = load_map(str(out))
    assert m.width == pytest.approx(200) and m.height == pytest.approx(200) and len(m.buildings) >= 1
    assert main(["chat", "--map", str(out), "--steps", "1", *args]) == 0
    assert "understood: target bag, relation 'near', landmark building 2" in capsys.readouterr().out


@pytest.mark.parametrize("extra, msg", [(["--at", "1,2,3"], "give the centre as X,Y"),
                                        ([], "with --at X,Y (metres) or --around BUILDING"),
                                        (["--at", "5,5", "--size", "0"], "--size 0"),
                                        (["--around", "building 999"], "no landmark 'building 999'")])
def test_maps_cut_bad_input(tmp_path, capsys, extra, msg):
    assert main(["maps", "cut", "helsinki-paasivuorenkatu", "--out", str(tmp_path / "x.geojson"), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and msg in err[0] and not (tmp_path / "x.geojson").exists()
