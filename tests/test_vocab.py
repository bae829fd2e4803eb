import pytest

from chatsearch.errors import InvalidInput
from chatsearch.vocab import (DEFAULT_TARGETS, RELATIONS, SYNONYMS, Observation, canonical_relation,
                              is_building_id)


def test_fourteen_canonical_relations():
    assert len(RELATIONS) == 14 and len(set(RELATIONS)) == 14
    assert RELATIONS[0] == "at" and "across from" in RELATIONS and "west of" in RELATIONS


def test_synonyms_from_design():
    assert canonical_relation("close to") == ("near", False)
    assert canonical_relation("Beside") == ("next to", False)
    assert canonical_relation("adjacent  to") == ("next to", False)
    assert canonical_relation("outside") == ("inside", True)
    assert canonical_relation("across the street from") == ("across from", False)
    assert canonical_relation("not far from") == ("near", False)
    assert canonical_relation("away from") == ("far from", False)
    assert all(rel in RELATIONS for rel, _ in SYNONYMS.values())


def test_unknown_relation_lists_valid_ones():
    with pytest.raises(InvalidInput, match="use one of: at, by, near"):
        canonical_relation("underneath")


def test_observation_valid_and_frozen():
    o = Observation("bag", "in front of", "building 5", negated=True)
    assert str(o) == "bag is not in front of building 5"
    assert Observation.from_dict(o.to_dict()) == o
    with pytest.raises(AttributeError):
        o.negated = False  # type: ignore[misc]
    assert DEFAULT_TARGETS == ("bag",)


@pytest.mark.parametrize("kwargs, msg", [
    (dict(target="", relation="near", landmark="building 1"), "target must be a non-empty"),
    (dict(target="bag", relation="close to", landmark="building 1"), "not canonical"),
    (dict(target="bag", relation="near", landmark="  "), "landmark must be a non-empty"),
    (dict(target="bag", relation="near", landmark="building 1", negated="yes"), "negated must be True or False"),
])
def test_observation_rejects_bad_fields(kwargs, msg):
    with pytest.raises(InvalidInput, match=msg):
        Observation(**kwargs)


def test_observation_from_dict_missing_key():
    with pytest.raises(InvalidInput, match="needs target, relation, landmark"):
        Observation.from_dict({"target": "bag"})


def test_building_ids():
    assert is_building_id("building 12")
    assert not is_building_id("Building 12") and not is_building_id("building 0") and not is_building_id("b12")
