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
    names, in the same table and paired tests; a wrong file is one line before any scoring."""
    monkeypatch.setenv("CHATSEARCH_MODELS", str(tmp_path / "empty"))  # nothing shipped: only the added ones
    weights, params = small_models / "fplgn.safetensors", small_models / "expert_params.json"
    npz = tmp_path / "nll.npz"
    assert main(["evaluate", "--json", "--small", "--data-dir", str(small_data), "--views", "1", "--reference",
                 "--add", f"mine={weights}", "--add", f"refitted={params}", "--nll", str(npz)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"mine", "refitted", "chance"} <= set(out["models"]) and "fplgn" in out["missing"]
    assert out["views"]["mine"] == 1 and "mine_vs_refitted" in out["tests"]
    assert out["models"]["refitted"]["mean_nll"] < out["models"]["chance"]["mean_nll"]
    z = np.load(npz)  # --nll: every judgement's NLL per model and the floor's, with the judgement
    assert len(z["nll/mine"]) == out["n"] == len(z["relation"]) and z["nll/refitted"].mean() == pytest.approx(
        out["models"]["refitted"]["mean_nll"])
    ref = [k for k in z.files if k.startswith("reference/")]
    assert len(ref) == 1 and z[ref[0]].mean() < z["nll/chance"].mean()
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).parents[1] / "scripts" / "gap_closed.py"
    run = subprocess.run([sys.executable, str(script), str(npz), "--model", "refitted", "--base", "chance",
                          "--versus", "mine", "--boot", "50"], capture_output=True, text=True)
    assert run.returncode == 0 and "share of the gap closed" in run.stdout and "refitted against mine" in run.stdout
    closed = float(run.stdout.split("share of the gap closed: ")[1].split("%")[0]) / 100
    f = z[ref[0]].mean()
    assert closed == pytest.approx((z["nll/chance"].mean() - z["nll/refitted"].mean()) / (z["nll/chance"].mean() - f),
                                   abs=1e-3)
    for spec, msg in [("nofile", "give NAME=FILE"), (f"chance={params}", "is taken"),
                      (f"x={tmp_path / 'no.json'}", "is not a file"), (f"x={small_data / 'crowd_test.csv'}", "neither")]:
        assert main(["evaluate", "--small", "--data-dir", str(small_data), "--add", spec]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and msg in err[0]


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
