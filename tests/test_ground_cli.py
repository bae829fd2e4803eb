"""`chatsearch data | train --arch expert | evaluate | ground` end to end on a tiny configuration."""

import json

import numpy as np
import pytest

from chatsearch.cli import main

pytestmark = [pytest.mark.slow, pytest.mark.torch]


@pytest.fixture(scope="module")
def small_data(tmp_path_factory):
    d = tmp_path_factory.mktemp("data")
    assert main(["data", "--small", "--data-dir", str(d)]) == 0
    return d


def test_data_summary(small_data, capsys):
    assert main(["data", "--small", "--data-dir", str(small_data)]) == 0
    out = capsys.readouterr().out
    assert "SIMULATED crowd" in out and "stage 1" in out and "stage 2" in out
    assert "on 6 procedural maps\n" in out  # the smoke configuration leaves the training regions out


@pytest.fixture(scope="module")
def small_models(small_data, tmp_path_factory):
    """An expert fitted on the tiny simulated crowd, in a models directory of its own."""
    d = tmp_path_factory.mktemp("models")
    assert main(["train", "--arch", "expert", "--small", "--data-dir", str(small_data), "--out", str(d),
                 "--restarts", "1"]) == 0
    assert main(["train", "--arch", "fplgn", "--small", "--data-dir", str(small_data), "--out", str(d),
                 "--epochs", "1", "--device", "cpu", "--runs", str(d / "runs")]) == 0
    assert (d / "runs" / "fplgn.stage3.best.safetensors").exists()
    return d


def test_train_writes_to_the_runs_directory_and_leaves_the_shipped_weights(small_data, tmp_path, monkeypatch):
    from chatsearch.paths import models_dir
    from chatsearch.registry import file_digest

    shipped = models_dir() / "expert_params.json"
    before = file_digest(shipped)
    monkeypatch.setenv("CHATSEARCH_RUNS", str(tmp_path / "runs"))
    assert main(["train", "--arch", "expert", "--small", "--data-dir", str(small_data), "--restarts", "1"]) == 0
    assert (tmp_path / "runs" / "expert_params.json").is_file() and file_digest(shipped) == before
    monkeypatch.setenv("CHATSEARCH_MODELS", str(tmp_path / "installed"))
    (tmp_path / "installed").mkdir()
    assert main(["train", "--arch", "expert", "--small", "--data-dir", str(small_data), "--restarts", "1",
                 "--install"]) == 0
    assert (tmp_path / "installed" / "expert_params.json").read_text() == \
        (tmp_path / "runs" / "expert_params.json").read_text()


def test_train_fplgn_writes_weights_with_metadata(small_models):
    from chatsearch.ground.fplgn import load_weights

    net, meta = load_weights(small_models / "fplgn.safetensors", "fplgn")
    assert meta["arch"] == "fplgn" and meta["stages"] == [1, 2, 3] and meta["seed"] == 0
    assert meta["data_digest"] and [h["stage"] for h in meta["history"]] == [1, 2, 3]
    assert meta["command"].startswith("chatsearch ") and meta["train_config"]["stage"]["3"]["lr"] == 5e-5


def test_train_fplgn_stage_3_on_a_crowd_file_of_ones_own(small_data, small_models, tmp_path, capsys, monkeypatch):
    """`train --arch fplgn --crowd FILE --crowd-test FILE`: stage 3 only, from the given weights,
    on the file's judgements; the held-out file scores the trained weights, the start and the
    expert."""
    from chatsearch.ground.fplgn import load_weights

    monkeypatch.setenv("CHATSEARCH_MODELS", str(small_models))
    out = tmp_path / "out"
    crowd, test = small_data / "crowd_train.csv", small_data / "crowd_test.csv"
    assert main(["train", "--arch", "fplgn", "--crowd", str(crowd), "--crowd-test", str(test), "--small",
                 "--epochs", "1", "--device", "cpu", "--out", str(out), "--runs", str(tmp_path / "runs")]) == 0
    net, meta = load_weights(out / "fplgn.safetensors", "fplgn")
    assert meta["stages"] == [3] and meta["crowd_file"] == str(crowd) and meta["crowd_digest"]
    assert meta["init"] == str(small_models / "fplgn.safetensors")  # the installed weights: the start
    scores = json.loads((out / "fplgn.crowd-test.json").read_text())
    assert set(scores["models"]) == {"fplgn (trained)", f"fplgn (start: {meta['init']})", "expert (shipped)"}
    assert scores["n"] == sum(1 for _ in test.open()) - 1
    assert "mean NLL" in capsys.readouterr().out


def test_train_on_a_bad_crowd_file_is_one_line_before_any_work(small_data, tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    rows = (small_data / "crowd_train.csv").read_text().splitlines()
    bad.write_text("\n".join(rows[:3] + [rows[3].replace(rows[3].split(",")[0], "no-such-region", 1)]) + "\n")
    assert main(["train", "--arch", "fplgn", "--crowd", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "row 4" in err[0] and "Traceback" not in err[0]
    one = tmp_path / "one.csv"  # one region: no region left to validate on
    region = rows[1].split(",")[0]
    one.write_text("\n".join([rows[0]] + [r for r in rows[1:] if r.split(",")[0] == region][:50]) + "\n")
    assert main(["train", "--arch", "fplgn", "--crowd", str(one), "--small", "--out", str(tmp_path / "o")]) == 2
    assert "at least 2 regions" in capsys.readouterr().err
    assert not (tmp_path / "o" / "fplgn.safetensors").exists()


def test_train_expert_writes_parameters(small_models):
    saved = json.loads((small_models / "expert_params.json").read_text())
    assert set(saved["relations"]) >= {"near", "in front of", "west of"} and saved["judgements"] > 0
    assert saved["command"].startswith("chatsearch train --arch expert") and "data_digest" in saved


def test_evaluate_json_and_png(small_data, small_models, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("CHATSEARCH_MODELS", str(small_models))
    assert main(["evaluate", "--json", "--small", "--data-dir", str(small_data), "--png", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"n", "models", "tests"} <= set(out) and out["n"] > 0
    assert "expert" in out["models"] and "chance" in out["models"]
    assert out["models"]["expert"]["mean_nll"] < out["models"]["chance"]["mean_nll"]
    assert out["tests"]["expert_vs_chance"]["p"] < 0.05
    assert "fplgn" in out["models"] and "fplgn_vs_expert" in out["tests"]
    assert "clgn" in out["missing"] and "clgn" not in out["models"]  # missing, not faked
    assert out["views"]["fplgn"] == 4
    assert (tmp_path / "nll_histograms.png").stat().st_size > 5000


def test_evaluate_adds_trained_files_beside_the_shipped_grounders(small_data, small_models, tmp_path, capsys,
                                                                   monkeypatch):
    """--add NAME=FILE scores a trained network and fitted expert parameters under their own
    names, in the same table and paired tests; --nll writes every judgement's NLL with its
    location; a wrong spec or path is one line before any scoring."""
    monkeypatch.setenv("CHATSEARCH_MODELS", str(tmp_path / "empty"))  # nothing shipped: only the added ones
    weights, params = small_models / "fplgn.safetensors", small_models / "expert_params.json"
    npz = tmp_path / "out" / "nll.npz"
    assert main(["evaluate", "--json", "--small", "--data-dir", str(small_data), "--views", "1", "--reference",
                 "--add", f"mine={weights}", "--add", f"refitted={params}", "--nll", str(npz)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"mine", "refitted", "chance"} <= set(out["models"]) and "fplgn" in out["missing"]
    assert out["views"]["mine"] == 1 and "mine_vs_refitted" in out["tests"]
    assert out["added"] == {"mine": str(weights), "refitted": str(params)}
    assert out["models"]["refitted"]["mean_nll"] < out["models"]["chance"]["mean_nll"]
    z = np.load(npz)
    assert len(z["nll/mine"]) == out["n"] == len(z["relation"]) == len(z["location"])
    assert z["nll/refitted"].mean() == pytest.approx(out["models"]["refitted"]["mean_nll"])
    ref = [k for k in z.files if k.startswith("reference/")]
    assert len(ref) == 1 and z[ref[0]].mean() < z["nll/chance"].mean()
    per_loc = np.bincount(z["location"])  # a location: the workers who judged one point, landmark, relation
    assert per_loc.min() == per_loc.max() > 1
    for i in np.unique(z["location"])[:20]:
        sel = z["location"] == i
        assert len({(r, l, rel, round(float(x), 2), round(float(y), 2)) for r, l, rel, x, y in
                    zip(z["region"][sel], z["landmark"][sel], z["relation"][sel], z["x"][sel], z["y"][sel])}) == 1
    for spec, msg in [("nofile", "give NAME=FILE"), (f"chance={params}", "is taken"),
                      (f"a_vs_b={params}", "is taken"), (f"x={tmp_path / 'no.json'}", "is not a file"),
                      (f"x={small_data / 'crowd_test.csv'}", "neither weights")]:
        assert main(["evaluate", "--small", "--data-dir", str(small_data), "--add", spec]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and msg in err[0] and spec in err[0]
    bad = tmp_path / "bad.json"
    bad.write_bytes(b"\xff\xfe not json")
    assert main(["evaluate", "--small", "--data-dir", str(small_data), "--add", f"x={bad}"]) == 2
    assert "corrupt expert parameters" in capsys.readouterr().err
    assert main(["evaluate", "--small", "--data-dir", str(small_data), "--nll", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert main(["evaluate", "--crowd", str(small_data / "crowd_test.csv"), "--reference"]) == 2
    assert "--reference" in capsys.readouterr().err


def _gap_closed(*args):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).parents[1] / "scripts" / "gap_closed.py"
    return subprocess.run([sys.executable, str(script), *map(str, args)], capture_output=True, text=True)


def test_gap_closed_reads_the_per_judgement_nll(tmp_path):
    """scripts/gap_closed.py on a file made to have known answers: the base 0.4, the floor 0.2,
    the model 0.3 (half the gap closed), then 0.25 (three quarters)."""
    rng = np.random.default_rng(0)
    n_loc, workers = 400, 3
    loc = np.repeat(np.arange(n_loc), workers)
    noise, other_noise = np.tile([-0.05, 0.0, 0.05], n_loc), np.tile([0.05, -0.05, 0.0], n_loc)  # means 0
    common = dict(region=np.array(["r"] * len(loc)), landmark=np.array([f"b{i % 8}" for i in loc]),
                  relation=np.array(["near" if i % 2 else "behind" for i in loc]), location=loc)
    f = tmp_path / "half.npz"
    np.savez(f, **{"nll/base": 0.4 + noise, "nll/model": 0.3 + other_noise, "nll/other": 0.35 + noise,
                   "reference/oracle": 0.2 + noise}, **common)
    run = _gap_closed(f, "--model", "model", "--base", "base", "--versus", "other", "--boot", "50", "--per-relation")
    assert run.returncode == 0, run.stderr
    assert "share of the gap closed: 50.0%" in run.stdout and "model against other: -0.0500 nats" in run.stdout
    assert "| near | 600 | 0.300 | 0.400 | 0.350 | 0.200 | 50% |" in run.stdout
    p_half = float(run.stdout.split("per location, ")[0].rsplit("p = ", 1)[1].split(" per judgement")[0])
    g = tmp_path / "more.npz"
    np.savez(g, **{"nll/base": 0.4 + noise, "nll/model": 0.25 + rng.normal(0, 0.05, len(loc)),
                   "nll/under": 0.1 + noise, "reference/oracle": 0.2 + noise}, **common)
    run = _gap_closed(g, "--model", "model", "--base", "base", "--boot", "50")
    assert run.returncode == 0 and "share of the gap closed: 7" in run.stdout
    p_more = float(run.stdout.split("one-sided p = ")[1].split(" per judgement")[0])
    assert p_more < 1e-10 < p_half  # exactly half closed is not "more than half"
    for args, msg in [(("--model", "nope", "--base", "base"), "no model 'nope'"),
                      (("--model", "model", "--base", "under"), "not above the floor"),
                      (("--model", "model", "--base", "base", "--share", "2"), "--share 2"),
                      (("--model", "model", "--base", "base", "--versus", "model"), "--versus names")]:
        run = _gap_closed(g, *args)
        assert run.returncode == 2 and msg in run.stderr and "Traceback" not in run.stderr
        assert len(run.stderr.strip().splitlines()) == 1
    np.savez(tmp_path / "noref.npz", **{"nll/base": noise, "nll/model": noise}, **common)
    run = _gap_closed(tmp_path / "noref.npz", "--model", "model", "--base", "base")
    assert run.returncode == 2 and "no reference" in run.stderr
    (tmp_path / "junk.npz").write_text("junk")
    run = _gap_closed(tmp_path / "junk.npz", "--model", "model", "--base", "base")
    assert run.returncode == 2 and "not readable" in run.stderr and "Traceback" not in run.stderr


def test_evaluate_views(small_data, small_models, capsys, monkeypatch):
    """--views 1 scores the plain network: a different figure from the default 4 views."""
    monkeypatch.setenv("CHATSEARCH_MODELS", str(small_models))
    runs = {}
    for v in ("1", "4"):
        assert main(["evaluate", "--json", "--small", "--data-dir", str(small_data), "--views", v]) == 0
        runs[v] = json.loads(capsys.readouterr().out)
    assert runs["1"]["views"]["fplgn"] == 1 and runs["4"]["views"]["fplgn"] == 4
    assert runs["1"]["models"]["expert"] == runs["4"]["models"]["expert"]
    assert runs["1"]["models"]["fplgn"]["mean_nll"] != runs["4"]["models"]["fplgn"]["mean_nll"]


def test_evaluate_table(small_data, small_models, capsys, monkeypatch):
    monkeypatch.setenv("CHATSEARCH_MODELS", str(small_models))
    assert main(["evaluate", "--small", "--data-dir", str(small_data)]) == 0
    out = capsys.readouterr().out
    assert "mean NLL" in out and "missing" in out and "expert vs chance" in out


def test_ground_heatmap_and_png(tmp_path, capsys):
    png = tmp_path / "near.png"
    assert main(["ground", "--landmark", "building 3", "--relation", "close to", "--cell", "4", "--png", str(png)]) == 0
    out = capsys.readouterr().out
    assert "p(bag is near building 3) by expert" in out and "legend" in out
    assert png.stat().st_size > 10000
    assert main(["ground", "--landmark", "building 3", "--relation", "outside", "--cell", "4"]) == 0
    assert "bag is not inside building 3" in capsys.readouterr().out


@pytest.mark.parametrize("args, msg", [
    (["ground", "--landmark", "building 3", "--relation", "underneath"], "unknown relation 'underneath'"),
    (["ground", "--landmark", "building 99", "--relation", "near"], "no landmark 'building 99'"),
    (["ground", "--landmark", "building 3", "--relation", "near", "--grounder", "magic"], "unknown grounder"),
    (["evaluate", "--crowd", "missing.csv"], "no such file"),
    (["train", "--arch", "fplgn", "--init", "missing.safetensors", "--small"], "no weights file"),
])
def test_ground_bad_input(capsys, args, msg):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert msg in err and len(err.strip().splitlines()) == 1


def test_malformed_crowd_csv_names_row(tmp_path, capsys):
    p = tmp_path / "c.csv"
    p.write_text("region,landmark,x,y,relation,worker,label\nhelsinki-paasivuorenkatu,building 1,1,1,near,w,7\n")
    assert main(["evaluate", "--crowd", str(p)]) == 2
    assert "row 2: label must be 0 or 1" in capsys.readouterr().err


def test_unwritable_png_is_one_line(capsys, tmp_path):
    assert main(["ground", "--landmark", "building 1", "--relation", "near", "--cell", "5",
                 "--png", str(tmp_path / "missing-dir" / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "No such file or directory" in err and len(err.strip().splitlines()) == 1
