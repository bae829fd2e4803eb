"""The registry of parsers and grounders, the bounded caches and the fingerprints."""

from __future__ import annotations

import json

import numpy as np
import pytest

from chatsearch import registry
from chatsearch.cache import MapLRU
from chatsearch.errors import ChatsearchError
from chatsearch.ground.base import GrounderUnavailable, UnknownGrounder
from chatsearch.parse.base import UnknownParser


def test_names_and_unknown_names():
    assert {"llm", "llm-frontend", "rules"} <= set(registry.names("parser"))
    assert {"chance", "expert", "fplgn", "clgn", "fplgn_stage3only"} <= set(registry.names("grounder"))
    with pytest.raises(UnknownGrounder, match="use one of: chance, clgn, expert"):
        registry.create("grounder", "magic")
    with pytest.raises(UnknownParser, match="unknown parser 'magic'"):
        registry.create("parser", "magic")


def test_an_option_a_factory_does_not_take_is_an_error_not_ignored():
    with pytest.raises(registry.InvalidOption, match="grounder 'expert' takes no option 'views'; it takes: params_file"):
        registry.create("grounder", "expert", views=4)
    assert registry.supported("parser", "rules", n_threads=1) == {}
    assert registry.supported("parser", "llm", n_threads=1) == {"n_threads": 1}


def test_entry_points_plug_in_and_built_ins_win(monkeypatch):
    class EP:
        def __init__(self, name, value):
            self.name, self.value = name, value

    def fake(group):
        return [EP("mine", "chatsearch.ground.chance:make"), EP("expert", "nowhere:nothing")] if group == "chatsearch.grounders" else []

    monkeypatch.setattr(registry, "entry_points", fake)
    registry._table.cache_clear()
    try:
        assert "mine" in registry.names("grounder")
        assert registry.create("grounder", "mine", seed=1).name == "chance"
        assert registry.create("grounder", "expert").name == "expert"  # the built-in, not the plug-in
    finally:
        registry._table.cache_clear()


def test_missing_expert_parameters_are_an_error(tmp_path, monkeypatch):
    monkeypatch.setenv("CHATSEARCH_MODELS", str(tmp_path))
    with pytest.raises(GrounderUnavailable, match="no fitted expert parameters; make them with `chatsearch train"):
        registry.create("grounder", "expert")


def test_fingerprint_follows_the_parameters(tmp_path):
    a = registry.create("grounder", "expert")
    fa = registry.fingerprint(a)
    assert fa["name"] == "expert" and len(fa["code"]) == 16
    from chatsearch.paths import models_dir

    data = json.loads((models_dir() / "expert_params.json").read_text())
    data["relations"]["near"][next(iter(data["relations"]["near"]))] += 0.5
    (tmp_path / "p.json").write_text(json.dumps(data))
    b = registry.create("grounder", "expert", params_file=str(tmp_path / "p.json"))
    assert registry.fingerprint(b)["params"] != fa["params"]
    assert registry.fingerprint(registry.create("grounder", "expert"))["params"] == fa["params"]


def test_file_digest(tmp_path):
    p = tmp_path / "f"
    p.write_bytes(b"abc")
    d = registry.file_digest(p)
    p.write_bytes(b"abd")
    assert registry.file_digest(p) != d and registry.file_digest(tmp_path / "none") is None


def test_map_lru_is_bounded_and_keyed_by_the_map_object():
    class M:
        pass

    c, calls = MapLRU(2), []

    def make(v):
        calls.append(v)
        return v

    m1, m2 = M(), M()
    assert c.get(m1, "a", lambda: make(1)) == 1 and c.get(m1, "a", lambda: make(9)) == 1
    assert c.get(m2, "a", lambda: make(2)) == 2  # another map, another entry
    c.get(m1, "b", lambda: make(3))
    assert len(c) == 2  # the least recently used entry (m1, "a") went
    assert c.get(m2, "a", lambda: make(8)) == 2
    assert c.get(m1, "a", lambda: make(4)) == 4 and calls == [1, 2, 3, 4]
    with pytest.raises(ValueError):
        MapLRU(0)


def test_map_lru_keeps_to_its_byte_budget():
    import numpy as np

    class M:
        pass

    m = M()
    c = MapLRU(100, max_bytes=3 * 800)  # three arrays of 100 float64
    for k in range(5):
        c.get(m, k, lambda: np.zeros(100))
    assert len(c) == 3 and c.nbytes == 2400 and (m, 1) not in c and (m, 4) in c
    c.put(m, 4, np.zeros(10))  # replacing an entry counts only the new value
    assert c.nbytes == 2 * 800 + 80
    c.put(m, "big", np.zeros(1000))  # larger than the budget alone: kept, everything older goes
    assert len(c) == 1 and (m, "big") in c
    c.clear()
    assert len(c) == 0 and c.nbytes == 0


def test_expert_cache_is_bounded(two_blocks):
    from chatsearch.ground.expert import ExpertGrounder
    from chatsearch.vocab import Observation
    from chatsearch.world.types import Grid

    g = ExpertGrounder()
    g._features = MapLRU(1)
    grid = Grid.for_map(two_blocks, 2.0)
    ids = [b.id for b in two_blocks.buildings]
    first = g.likelihood(Observation("bag", "near", ids[0]), two_blocks, grid)
    g.likelihood(Observation("bag", "near", ids[1]), two_blocks, grid)
    assert len(g._features) == 1
    np.testing.assert_array_equal(first, g.likelihood(Observation("bag", "near", ids[0]), two_blocks, grid))


def test_invalid_option_is_a_user_error():
    assert issubclass(registry.InvalidOption, ChatsearchError)
