"""The tuned parser: name resolution, corrections, the answer grammar, the training corpus, and
the real model (SmolLM2-135M + the shipped LoRA adapter on llama.cpp) on sentences of each kind."""

from __future__ import annotations

import json

import re
from dataclasses import replace

import pytest

from chatsearch.parse.base import ParseContext
from chatsearch.parse.corpus import generate
from chatsearch.parse.resolve import Ambiguous, NotOnMap, Reference, Resolved, names_no_place, resolve
from chatsearch.parse.spans import spans, words
from chatsearch.parse.tuned import answer_fits, build_utterance, grammar_for, read_answer
from chatsearch.parse.utterance import SAME, Fact, apply_correction, number_not_place, said_before
from chatsearch.vocab import Observation

NAMES = ["city library", "claudia taylor johnson hall", "taylor hall", "mannerheimintie", "mannerheiminaukio",
         "st. mary's church", "7-eleven", "barley house", "lavaca street", "6th street", "6th street & lavaca street",
         "kiseleffin talo", "lasipalatsi", "helsingin tuomiokirkko", "pyhän kolminaisuuden kirkko", "motel 6",
         "world trade center helsinki", "pörssitalo"]
LMS = tuple([f"building {k}" for k in range(1, 15)] + NAMES)
#: well under the shipped adapter's measured accuracy, checked on every fourth record
#: (docs/parsing.md: 89.5 % on parse_external_dev.jsonl, 98.7 % on parse_dev.jsonl)
FLOORS = {"parse_external_dev.jsonl": 0.7, "parse_dev.jsonl": 0.9}


@pytest.mark.parametrize("phrase, landmark", [
    ("library", "city library"), ("johnson hall", "claudia taylor johnson hall"), ("taylor hall", "taylor hall"),
    ("mannerheimintie", "mannerheimintie"), ("st marys", "st. mary's church"), ("saint mary's", "st. mary's church"),
    ("seven eleven", "7-eleven"), ("7-eleven", "7-eleven"), ("barley house", "barley house"), ("lavaca", "lavaca street"),
    ("6th and lavaca", "6th street & lavaca street"), ("6th", "6th street"), ("kiseleff house", "kiseleffin talo"),
    ("glass palace", "lasipalatsi"), ("motel 6", "motel 6"), ("wtc", "world trade center helsinki"),
    ("porssitalo", "pörssitalo"), ("bldg 12", "building 12"), ("#5", "building 5"), ("b5", "building 5"),
    ("buidling 11", "building 11"), ("building no 1", "building 1"), ("twelve", "building 12"),
    ("one two", "building 12"), ("the 3 building", "building 3"), ("lasipalastsi", "lasipalatsi"),
])
def test_resolve_finds_the_place_people_mean(phrase, landmark):
    assert resolve(phrase, LMS) == Resolved(landmark)


def test_resolve_takes_two_letters_swapped_in_a_short_name():
    lms = ("building 1", "kiasma", "sanomatalo")
    assert resolve("kaisma", lms) == Resolved("kiasma")  # one transposition in six letters
    assert resolve("sanomatlao", lms) == Resolved("sanomatalo")
    assert isinstance(resolve("karma", lms), NotOnMap)


def test_resolve_takes_names_run_together_and_short_for_station():
    lms = ("building 1", "7-eleven", "fire station", "city library", "city hall")
    assert resolve("7eleven", lms) == Resolved("7-eleven")
    assert resolve("citylibrary", lms) == Resolved("city library")
    assert resolve("the fire stn", lms) == Resolved("fire station")
    assert isinstance(resolve("bikerack", lms), NotOnMap)
    esp = ("building 4", "pohjoisesplanadi", "eteläesplanadi", "espan lava")
    assert resolve("pohjois espa", esp) == Resolved("pohjoisesplanadi")  # both words cut short, run together
    assert resolve("etela espa", esp) == Resolved("eteläesplanadi")
    assert resolve("eteläespa", esp + ("eteläranta",)) == Resolved("eteläesplanadi")  # the nickname inside a word

    assert resolve("warehouse 4", esp) == Resolved("building 4")
    hki = ("building 3", "mannerheimintie", "aleksanterinkatu", "sofiankatu", "keskuskatu", "rauhankatu",
           "snellmaninkatu", "pohjoisesplanadi", "eteläesplanadi", "aleksanterinkatu & sofiankatu",
           "aleksanterinkatu & keskuskatu", "rauhankatu & snellmaninkatu")
    assert resolve("mansku", hki) == Resolved("mannerheimintie")  # what Helsinki people call it
    assert resolve("aleksi", hki) == Resolved("aleksanterinkatu")
    assert isinstance(resolve("espa", hki), Ambiguous)  # north or south esplanadi: ask
    assert resolve("aleksi & sofiankatu corner", hki) == Resolved("aleksanterinkatu & sofiankatu")
    assert resolve("aleksi keskuskatu corner", hki) == Resolved("aleksanterinkatu & keskuskatu")
    assert resolve("rauhankatu snellmaninkatu corner", hki) == Resolved("rauhankatu & snellmaninkatu")
    assert isinstance(resolve("corner simonkatu", hki), NotOnMap)  # a street the map does not have

def test_resolve_takes_a_part_of_a_place_a_short_word_and_a_name_in_digits():
    lms = ("building 2", "taylor hall", "taylor house", "market parking", "science library", "science building",
           "san jacinto blvd", "7-eleven", "city library")
    assert resolve("taylor hall foyer", lms) == Resolved("taylor hall")  # not "taylor house": the foyer is a part
    assert resolve("market parking level 3", lms) == Resolved("market parking")
    assert resolve("sci library", lms) == Resolved("science library")
    assert resolve("san jac", lms) == Resolved("san jacinto blvd")
    assert resolve("711", lms) == Resolved("7-eleven") and resolve("2", lms) == Resolved("building 2")
    assert isinstance(resolve("the foyer", lms), NotOnMap) and resolve("712", lms) == NotOnMap("building 712")


def test_resolve_takes_a_part_of_a_place_for_the_place():
    lms = ("building 1", "vanha kirkko", "west mall", "east mall", "ms maria", "koitto")
    assert resolve("vanha kirkko churchyard", lms) == Resolved("vanha kirkko")
    assert resolve("the west mall area", lms) == Resolved("west mall")
    assert resolve("building 1 area", lms) == Resolved("building 1")
    assert resolve("the ms maria boat", lms) == Resolved("ms maria")
    assert isinstance(resolve("the mall area", lms), Ambiguous)  # west or east: ask
    assert isinstance(resolve("that area", lms), Reference)
    assert isinstance(resolve("the car park area", lms), NotOnMap)
    named = ("arts area", "arts centre", "harbour area", "harbour", "test site")
    for name in ("arts area", "harbour area", "test site"):  # a name that ends in such a word is found first
        assert resolve(name, named) == Resolved(name)
    assert resolve("the harbour bit", named) == Resolved("harbour")


def test_resolve_asks_rather_than_guess_and_says_what_is_not_there():
    amb = resolve("mannerheim", LMS)
    assert isinstance(amb, Ambiguous) and set(amb.candidates) == {"mannerheimintie", "mannerheiminaukio"}
    assert isinstance(resolve("hall", LMS), Ambiguous)
    assert isinstance(resolve("kirkko", LMS), Ambiguous)
    assert resolve("the fence", LMS) == NotOnMap("the fence")
    assert resolve("building 21", LMS) == NotOnMap("building 21")  # a number the map does not have
    assert isinstance(resolve("it", LMS), Reference) and isinstance(resolve("the same building", LMS), Reference)


def test_spans_are_the_sentences_own_words():
    assert words("Near St. Mary's, by 7-Eleven!") == ["near", "st", "mary's", "by", "7-eleven"]
    sp = spans("the bag is near the city library")
    assert "city library" in sp and "bag is near" in sp and not any(s.startswith("the ") for s in sp)


def test_read_answer_and_grammar():
    kind, facts = read_answer(" observation | bag not near @ building 4 | red car behind @ library | bag behi",
                              ("bag", "red car"))
    assert kind == "observation"
    assert facts == [Fact("bag", "near", "building 4", True), Fact("red car", "behind", "library", False)]
    g = grammar_for("is it behind the library?", ("bag",))
    assert '"question"' in g and '"behind the library"' not in g.split("place ::=")[0] and '"library"' in g
    from llama_cpp import LlamaGrammar

    LlamaGrammar.from_string(g, verbose=False)  # llama.cpp accepts it


def test_answer_fits_exactly_the_grammars_strings():
    text, tg = "the bag is not near building 4, maybe behind the library", ("bag", "red car")
    for ok in (" observation", " observation | bag not near @ building 4 | red car behind @ library",
               " correction | bag same @ same", " question | bag in front of @ 4"):
        assert answer_fits(ok, text, tg), ok
    for bad in ("observation", " observation |", " observation | bag near @ the library",  # no article
                " observation | dog near @ building 4", " observation | bag nearby @ building 4",
                " observation | bag near @ building 5", " observation | bag near @ building 4\nmore",
                " statement", " observation | bag not not near @ 4", " observation | red car not @ 4"):
        assert not answer_fits(bad, text, tg), bad
    for e in generate(300, seed=5):  # every corpus answer is a string of its sentence's grammar
        assert answer_fits(" " + e.answer, e.sentence, e.targets), e


def test_utterances_fuse_only_observations_and_report_the_rest():
    ctx = ParseContext(LMS, ("bag",))
    u = build_utterance("", "observation", [Fact("bag", "north of", "14", False), Fact("bag", "near", "the fence", False),
                                            Fact("bag", "at", "mannerheim", False)], ctx)
    assert u.fusable() == [Observation("bag", "north of", "building 14")]
    assert u.unknown == ["the fence"] and u.ambiguous[0].phrase == "mannerheim"
    assert any("not on the map" in n for n in u.notes()) and any("which one" in n for n in u.notes())
    q = build_utterance("", "question", [Fact("bag", "behind", "2", False)], ctx)
    assert q.fusable() == [] and q.about == [Observation("bag", "behind", "building 2")]
    ref = build_utterance("", "observation", [Fact("bag", "near", "6", False), Fact("bag", "inside", "it", True)], ctx)
    assert ref.fusable() == [Observation("bag", "near", "building 6"), Observation("bag", "inside", "building 6", True)]


def test_a_direction_between_two_gives_both_facts_whatever_the_model_wrote():
    ctx = ParseContext(LMS, ("dog", "cat"))

    def fused(text, facts, **kw):
        return build_utterance(text, "observation", facts, ctx, **kw)

    u = fused("dog se of 8", [Fact("dog", "south of", "8", False)], doubt=[0.3])
    assert u.held == [Observation("dog", "south of", "building 8"), Observation("dog", "east of", "building 8")]
    u = fused("not NW of the 6, near 3", [Fact("dog", "north of", "6", True), Fact("dog", "west of", "6", True),
                                          Fact("dog", "near", "3", False)])
    assert u.fusable() == [Observation("dog", "north of", "building 6", True), Observation("dog", "west of", "building 6", True),
                           Observation("dog", "near", "building 3")]  # nothing doubled
    u = fused("dog ne of 8 and cat sw of 12", [Fact("dog", "north of", "8"), Fact("cat", "south of", "12")])
    assert set(u.fusable()) == {Observation("dog", "north of", "building 8"), Observation("dog", "east of", "building 8"),
                                Observation("cat", "south of", "building 12"), Observation("cat", "west of", "building 12")}
    # the pair belongs to one place: "1" is not the start of "12"
    u = fused("dog west of 1 and sw of 12", [Fact("dog", "west of", "1"), Fact("dog", "south of", "12"),
                                             Fact("dog", "west of", "12")])
    assert Observation("dog", "south of", "building 1") not in u.fusable()
    # the place's other half already said (for another target, or denied, or held): nothing added
    u = fused("dog ne of 8, cat north of 8", [Fact("dog", "north of", "8"), Fact("dog", "east of", "8"),
                                              Fact("cat", "north of", "8")])
    assert Observation("cat", "east of", "building 8") not in u.fusable()
    u = fused("dog se of 8, not east", [Fact("dog", "south of", "8"), Fact("dog", "east of", "8", True)])
    assert u.fusable() == [Observation("dog", "south of", "building 8"), Observation("dog", "east of", "building 8", True)]
    u = fused("dog se of building 8", [Fact("dog", "south of", "building 8"), Fact("dog", "east of", "8")], doubt=[0.01, 0.6])
    assert u.fusable() == [Observation("dog", "south of", "building 8")]  # the model's own doubtful half stays held
    assert fused("swings south of 4", [Fact("dog", "south of", "4")]).fusable() == [Observation("dog", "south of", "building 4")]


def test_facts_the_model_both_asserts_and_denies_are_held_back():
    ctx = ParseContext(LMS, ("dog",))
    u = build_utterance("x", "observation", [Fact("dog", "near", "7", False), Fact("dog", "near", "7", True),
                                             Fact("dog", "behind", "2", False)], ctx)
    assert u.fusable() == [Observation("dog", "behind", "building 2")]
    assert set(u.held) == {Observation("dog", "near", "building 7"), Observation("dog", "near", "building 7", True)}
    assert sum("near building 7" in n for n in u.notes()) == 1  # said once
    # "there's a dog near 4 but it's not ours": the model's "not same @ 4" denies its own "near 4"
    u = build_utterance("x", "observation", [Fact("dog", "near", "4", False), Fact("dog", SAME, "4", True)], ctx)
    assert u.fusable() == [] and u.held == [Observation("dog", "near", "building 4")]
    # one of them held for doubt: the other is not fused alone
    u = build_utterance("x", "observation", [Fact("dog", "at", "3", True), Fact("dog", "at", "3", False)], ctx,
                        doubt=[0.01, 0.5])
    assert u.fusable() == []
    u = build_utterance("x", "observation", [Fact("dog", "near", "4", False), Fact("dog", SAME, "5", True)], ctx)
    assert u.fusable() == [Observation("dog", "near", "building 4")]  # "near 4, not 5"


def test_what_the_line_says_not_of_is_not_asserted():
    ctx = ParseContext(LMS, ("child",))
    u = build_utterance("correction, that was south of 6 not north, over", "correction",
                        [Fact("child", "south of", "6"), Fact("child", "north of", "6")], ctx)
    assert u.corrections == [Fact("child", "south of", "building 6"), Fact("child", "north of", SAME, True)]
    before = [Observation("child", "north of", "building 6")]
    assert apply_correction(before, u.corrections) == [Observation("child", "south of", "building 6")]
    u = build_utterance("north-east of 12, not north-west", "observation",
                        [Fact("child", "north of", "12"), Fact("child", "east of", "12"), Fact("child", "west of", "12")], ctx)
    assert u.fusable() == [Observation("child", "north of", "building 12"), Observation("child", "east of", "building 12"),
                           Observation("child", "west of", "building 12", True)]
    # another place, or no other fact about the place: as the model wrote it
    facts = [Fact("child", "behind", "6"), Fact("child", "in front of", "7")]
    assert build_utterance("behind 6, not in front of 7", "observation", facts, ctx).fusable() == [
        Observation("child", "behind", "building 6"), Observation("child", "in front of", "building 7")]
    facts = [Fact("child", "north of", "6", True), Fact("child", "south of", "6")]
    assert build_utterance("not north of 6, south", "observation", facts, ctx).fusable() == [
        Observation("child", "north of", "building 6", True), Observation("child", "south of", "building 6")]


def test_two_streets_read_for_their_corner_are_the_corner():
    ctx = ParseContext(LMS, ("bag",))
    corner = Observation("bag", "at", "6th street & lavaca street")
    u = build_utterance("corner of 6th and lavaca", "observation",
                        [Fact("bag", "across from", "6th"), Fact("bag", "across from", "lavaca")], ctx)
    assert u.fusable() == [corner]
    u = build_utterance("on lavaca st, at the corner with 6th", "observation",
                        [Fact("bag", "at", "lavaca st"), Fact("bag", "next to", "6th")], ctx)
    assert u.fusable() == [Observation("bag", "at", "lavaca street"), corner]
    # no "corner" in the line, or streets that do not meet on this map: as the model wrote them
    facts = [Fact("bag", "near", "6th"), Fact("bag", "near", "lavaca")]
    assert build_utterance("near 6th and lavaca", "observation", facts, ctx).fusable() == [
        Observation("bag", "near", "6th street"), Observation("bag", "near", "lavaca street")]
    u = build_utterance("corner of mannerheimintie and 6th", "observation",
                        [Fact("bag", "at", "mannerheimintie"), Fact("bag", "at", "6th")], ctx)
    assert len(u.fusable()) == 2
    # on a real map, whose corners are named "corner of A and B"
    from chatsearch.world.regions import load_map

    m = load_map("helsinki-paasivuorenkatu")
    u = build_utterance("corner of paasivuorenkatu and saariniemenkatu", "observation",
                        [Fact("bag", "across from", "paasivuorenkatu"), Fact("bag", "across from", "saariniemenkatu")],
                        ParseContext.from_map(m, ("bag",)))
    assert u.fusable() == [Observation("bag", "at", "corner of Paasivuorenkatu and Saariniemenkatu")]


def test_people_and_call_signs_the_model_took_for_places_are_no_places():
    ctx = ParseContext(LMS, ("child",))
    u = build_utterance("found him at 3 with a police officer, over", "observation",
                        [Fact("child", "at", "3"), Fact("child", "near", "police officer")], ctx)
    assert u.fusable() == [Observation("child", "at", "building 3")] and u.unknown == []
    u = build_utterance("unit 12, last seen by the fence, over", "observation",
                        [Fact("child", "west of", "unit 12"), Fact("child", "by", "the fence")], ctx)
    assert u.unknown == ["the fence"]  # a place off the map is still said
    assert names_no_place("mall security") and names_no_place("her mother") and names_no_place("bravo 1")
    assert not names_no_place("the security office") and not names_no_place("guard house") and not names_no_place("the fence")


def test_what_the_line_saw_that_is_not_the_target_is_not_fused():
    ctx = ParseContext(LMS, ("dog",))
    u = build_utterance("a brown dog by 4 but it isn't ours, ours is grey", "observation",
                        [Fact("dog", "by", "4"), Fact("dog", "at", "grey")], ctx)
    assert u.kind == "other" and u.fusable() == [] and u.unknown == []
    u = build_utterance("some man hanging around 9, not our suspect", "observation",
                        [Fact("dog", "around", "9"), Fact("dog", "by", "our suspect", True)], ctx)
    assert u.kind == "other" and u.fusable() == []
    u = build_utterance("a dog by 4, not ours. ours might be behind 6", "observation",  # what comes after still counts
                        [Fact("dog", "by", "4"), Fact("dog", "behind", "6")], ctx)
    assert u.fusable() == [Observation("dog", "behind", "building 6")]
    u = build_utterance("our dog is behind 6, ours is by the gate too", "observation",
                        [Fact("dog", "behind", "6")], ctx)  # "ours is by ..." is a report
    assert u.fusable() == [Observation("dog", "behind", "building 6")]


def test_numbers_said_as_measures_times_and_ages_are_no_buildings():
    ctx = ParseContext(LMS, ("child",))
    u = build_utterance("she was near 3 about 12 mins ago", "observation",
                        [Fact("child", "near", "3"), Fact("child", "near", "12", True)], ctx)
    assert u.fusable() == [Observation("child", "near", "building 3")] and u.unknown == []
    u = build_utterance("shes 7, pink coat, last seen by 2", "observation",
                        [Fact("child", "at", "7"), Fact("child", "by", "2")], ctx)
    assert u.fusable() == [Observation("child", "by", "building 2")]
    u = build_utterance("by 12, 12 m from the door", "observation", [Fact("child", "by", "12")], ctx)
    assert u.fusable() == [Observation("child", "by", "building 12")]  # said once as a building: a building
    assert number_not_place("not 100% sure", "100") and not number_not_place("behind 10", "10")


def test_a_target_with_the_other_and_both_of_them_share_the_facts():
    ctx = ParseContext(LMS, ("bag", "person"))
    u = build_utterance("bag's with him, he is in front of 5", "observation",
                        [Fact("bag", "next to", "him"), Fact("person", "in front of", "5")], ctx)
    assert set(u.fusable()) == {Observation("person", "in front of", "building 5"),
                                Observation("bag", "in front of", "building 5")} and u.unknown == []
    u = build_utterance("found the guy and the bag, both behind 8", "observation", [Fact("bag", "behind", "8")], ctx)
    assert set(u.fusable()) == {Observation("bag", "behind", "building 8"),
                                Observation("person", "behind", "building 8")}
    u = build_utterance("both gone from 3, the bag last seen near 9", "observation", [Fact("bag", "near", "9")], ctx)
    assert u.fusable() == [Observation("bag", "near", "building 9")]  # the facts are the bag's
    u = build_utterance("the man is inside 2, bag still missing", "observation",
                        [Fact("person", "inside", "2"), Fact("bag", "inside", "2", True)], ctx)
    assert u.fusable() == [Observation("person", "inside", "building 2")]  # missing is not "not there"
    u = build_utterance("waiting in front of 5 by the steps", "observation",
                        [Fact("person", "in front of", "5"), Fact("person", "at", "5")], ctx)
    assert u.fusable() == [Observation("person", "in front of", "building 5")]  # at 5 says no more


def test_a_correction_does_not_deny_what_it_replaces_and_a_different_one_takes_it_back():
    before = (Observation("bag", "behind", "building 4"),)
    ctx = replace(ParseContext(LMS, ("bag",)), before=before)
    u = build_utterance("sorry, behind 6, not 4", "correction",
                        [Fact("bag", "behind", "6"), Fact("bag", "behind", "4", True)], ctx)
    assert u.fusable(list(before)) == [Observation("bag", "behind", "building 6")]
    u = build_utterance("forget it, that one was a different bag", "correction", [Fact("bag", "same", "same")], ctx)
    assert u.retract and u.fusable(list(before)) == []
    u = build_utterance("sorry, not behind it", "correction", [Fact("bag", "behind", "4", True)], ctx)
    assert u.fusable(list(before)) == [Observation("bag", "behind", "building 4", True)]  # alone: the denial stands


def test_directions_the_line_does_not_say_go_and_corners_of_a_map_are_two():
    ctx = ParseContext(LMS, ("bag",))
    u = build_utterance("the bag is just beneath building 9 on the screen", "observation",
                        [Fact("bag", "south of", "building 9"), Fact("bag", "east of", "building 9")], ctx)
    assert u.fusable() == [Observation("bag", "south of", "building 9")]
    u = build_utterance("bag at the upper right of 9", "observation", [Fact("bag", "north of", "9")], ctx)
    assert set(u.fusable()) == {Observation("bag", "north of", "building 9"), Observation("bag", "east of", "building 9")}
    u = build_utterance("bag se of 9", "observation", [Fact("bag", "south of", "9"), Fact("bag", "east of", "9")], ctx)
    assert len(u.fusable()) == 2  # a direction between two keeps both
    u = build_utterance("bag north of 9 and east of 10", "observation",
                        [Fact("bag", "north of", "9"), Fact("bag", "east of", "10")], ctx)
    assert len(u.fusable()) == 2


def test_a_number_said_as_a_time_after_a_place_is_not_part_of_it():
    ctx = ParseContext(LMS + ("campus green", "h&m", "depot 3"), ("dog",))
    u = build_utterance("dog on the campus green 20 min ago", "observation", [Fact("dog", "at", "campus green 20")], ctx)
    assert u.fusable() == [Observation("dog", "at", "campus green")] and u.unknown == []
    u = build_utterance("dog seen by the library 2230", "observation", [Fact("dog", "by", "library 2230")], ctx)
    assert u.fusable() == [Observation("dog", "by", "city library")]
    assert resolve("h and m", ctx.landmarks) == Resolved("h&m") and resolve("depot 3", ctx.landmarks) == Resolved("depot 3")
    assert resolve("buildings 8", ctx.landmarks) == Resolved("building 8")


def test_the_post_processing_leaves_alone_what_it_must_not_touch():
    camp = ("building 1", "building 2", "carnegie hall", "vanderbilt hall", "west mall", "dogwood street", "2nd avenue",
            "mannerheimintie", "barley house")
    for phrase in ("the van", "the dog", "the car", "the east wing", "the 2nd floor", "the top floor", "west stairwell"):
        assert isinstance(resolve(phrase, camp), NotOnMap), phrase  # no short cut or part word makes them places
    two = ParseContext(camp, ("bag", "person"))
    u = build_utterance("the bag is far from him now, he's inside 2", "observation",
                        [Fact("bag", "far from", "him"), Fact("person", "inside", "2")], two)
    assert u.fusable() == [Observation("person", "inside", "building 2")]  # far from him is not with him
    u = build_utterance("bag is inside 1, checked both floors", "observation", [Fact("bag", "inside", "1")], two)
    assert u.fusable() == [Observation("bag", "inside", "building 1")]
    u = build_utterance("the missing man is by 1, the bag is not by 1", "observation",
                        [Fact("person", "by", "1"), Fact("bag", "by", "1", True)], two)
    assert len(u.fusable()) == 2  # a denial the line says stands
    dog = ParseContext(LMS, ("dog",))
    u = build_utterance("a grey dog by 14 but not ours, ours is at 4", "observation",
                        [Fact("dog", "by", "14"), Fact("dog", "at", "4")], dog)
    assert u.fusable() == [Observation("dog", "at", "building 4")]  # "4" is not the 4 of "14"
    for line in ("our dog is behind 6, ours is the black lab", "dog is behind 6, the robot went to the wrong one",
                 "dog's inside 6, not our building btw"):
        u = build_utterance(line, "observation", [Fact("dog", "behind" if "behind" in line else "inside", "6")], dog)
        assert u.kind == "observation" and len(u.fusable()) == 1, line
    u = build_utterance("dog is noth of 9, a bit east of it too", "observation",
                        [Fact("dog", "north of", "9"), Fact("dog", "east of", "9")], dog)
    assert len(u.fusable()) == 2  # "noth" says north
    u = build_utterance("the dog is at the pub called barley house", "observation", [Fact("dog", "at", "barley house")], dog)
    assert u.fusable() == [Observation("dog", "at", "barley house")]
    before = (Observation("dog", "near", "building 4"), Observation("dog", "behind", "building 6"))
    u = build_utterance("sorry, it's behind 6, not near 4", "correction",
                        [Fact("dog", "behind", "6"), Fact("dog", "near", "4", True)], replace(dog, before=before))
    assert u.fusable(list(before)) == [Observation("dog", "behind", "building 6")]


def test_the_other_way_round_swaps_the_two_targets_of_the_line_before():
    before = (Observation("red car", "at", "lavaca street"), Observation("blue car", "behind", "building 4"))
    ctx = replace(ParseContext(LMS, ("red car", "blue car")), before=before)
    u = build_utterance("wait other way round", "other", [], ctx)
    assert u.kind == "correction" and u.fusable(list(before)) == [Observation("blue car", "at", "lavaca street"),
                                                                  Observation("red car", "behind", "building 4")]
    for asked in ("maybe it's the other way round?", "is it vice versa", "no idea, could be vice versa"):
        assert build_utterance(asked, "other", [], ctx).kind == "other", asked  # a question or a guess
    one = replace(ctx, before=before[:1])  # one target before: nothing to swap
    assert build_utterance("other way round", "other", [], one).kind == "other"
    u = build_utterance("other way round", "correction", [], one)
    assert u.fusable(list(before[:1])) == list(before[:1])  # not taken for "scratch that"
    assert build_utterance("ok", "other", [], ctx).kind == "other"


def test_what_the_model_is_unsure_of_is_held_back_and_said():
    ctx = ParseContext(LMS, ("bag",))
    facts = [Fact("bag", "near", "4", True), Fact("bag", "behind", "5", False)]
    sure = {"observation": 0.95, "question": 0.03, "command": 0.01, "correction": 0.005, "other": 0.005}
    u = build_utterance("", "observation", facts, ctx, doubt=[0.25, 0.01], kind_share=sure)
    assert u.fusable() == [Observation("bag", "behind", "building 5")]
    assert u.held == [Observation("bag", "near", "building 4", True)]
    assert any("is or is not near building 4" in n for n in u.notes())
    assert u.doubt == {"bag is not near building 4": 0.25, "bag is behind building 5": 0.01}
    assert u.kind_share == sure
    w = build_utterance("", "observation", facts, ctx, doubt=[0.0, 0.0], kind_share=sure)
    assert len(w.fusable()) == 2 and not w.held and not any("not sure" in n for n in w.notes())


def test_corrections_replace_what_they_correct():
    prev = [Observation("bag", "in front of", "johnson hall"), Observation("bag", "near", "building 7")]
    taylor = [Fact("bag", "same", "taylor hall"), Fact("bag", "same", "johnson hall", True)]
    assert apply_correction(prev, taylor) == [Observation("bag", "in front of", "taylor hall"), prev[1]]
    assert apply_correction(prev, [Fact("bag", "same", "building 5")]) == [prev[0], Observation("bag", "near", "building 5")]
    east = [Observation("bag", "east of", "building 9")]
    assert apply_correction(east, [Fact("bag", "west of", "same"), Fact("bag", "east of", "same", True)]) == \
        [Observation("bag", "west of", "building 9")]
    two = [Observation("red car", "at", "pine street"), Observation("blue car", "behind", "bank")]
    assert apply_correction(two, [Fact("blue car", "in front of", "bank")]) == \
        [two[0], Observation("blue car", "in front of", "bank")]
    assert apply_correction(prev, []) == []  # "scratch that"
    # "sorry, meant the blue car": the target changes, relation and place stay
    red = [Observation("red car", "in front of", "bank")]
    assert apply_correction(red, [Fact("blue car", "same", "same")]) == [Observation("blue car", "in front of", "bank")]
    assert apply_correction(two, [Fact("blue car", "same", "same")]) == [Observation("blue car", "at", "pine street"), two[1]]
    assert apply_correction([], [Fact("bag", "behind", "building 2")]) == [Observation("bag", "behind", "building 2")]
    # "sorry, outside": the fact corrected is now negated; "it IS in there" undoes a negation
    inside = [Observation("bag", "inside", "lasipalatsi")]
    assert apply_correction(inside, [Fact("bag", "inside", "same", True)]) == [Observation("bag", "inside", "lasipalatsi", True)]
    assert apply_correction(prev, [Fact("bag", "inside", "same", True)]) == [prev[0], Observation("bag", "inside", "building 7", True)]
    outside = [Observation("bag", "inside", "building 5", True)]
    assert apply_correction(outside, [Fact("bag", "inside", "same")]) == [Observation("bag", "inside", "building 5")]
    park = [Observation("suitcase", "near", "building 12"), Observation("suitcase", "near", "riverside park")]
    assert apply_correction(park, [Fact("suitcase", "same", "riverside park", True)]) == park[:1]  # "forget the park bit"
    # another relation keeps the polarity: "west, not east" of "not east of 9" is "not west of 9"
    assert apply_correction([Observation("bag", "east of", "building 9", True)], [Fact("bag", "west of", "same")]) == \
        [Observation("bag", "west of", "building 9", True)]


def test_corpus_answers_name_only_the_sentences_words():
    ex = generate(600, seed=3)
    assert generate(5, seed=3)[0] == ex[0]  # seeded
    cats = {e.category for e in ex}
    assert {"observation", "question", "command", "other", "correction", "inline-correction", "unknown", "crowd"} <= cats
    for e in ex:
        kind, facts = read_answer(" " + e.answer, e.targets)
        assert kind == e.answer.split(" | ")[0]
        assert len(facts) == e.answer.count(" | "), e
        sp = set(spans(e.sentence)) | {"same"}
        assert all(f.place in sp for f in facts), e
        if kind in ("command", "other"):
            assert not facts
        # English the corpus must not teach
        assert not re.search(r"\b(they's|they is|a individual|him is|her is|him isn't|her isn't)\b", e.sentence.lower()), e
        # one place is never both what the target is and what it is not
        polar = {(f.target, f.relation, f.place): f.negated for f in facts if f.place != "same" and f.relation != "same"}
        assert all(polar.get((f.target, f.relation, f.place), f.negated) == f.negated for f in facts), e


def test_corpus_says_outside_and_not_far_from_as_people_mean_them():
    ex = [e for e in generate(3000, seed=5) if e.category == "outside"]
    assert len(ex) > 50
    for e in ex:
        _, facts = read_answer(" " + e.answer, e.targets)
        said = [(f.relation, f.negated) for f in facts]  # "on miller st outside 28": at the street, not inside 28
        if re.search(r"\bnot (too |that |very |so )?far (away )?from\b", e.sentence.lower()):
            assert ("near", False) in said and ("far from", True) not in said, e
        elif re.search(r"\boutside\b", e.sentence.lower()):  # not inside there (another place may be inside)
            out = {f.place for f in facts if (f.relation, f.negated) == ("inside", True)}
            assert out and not any((f.relation, f.negated) == ("inside", False) and f.place in out for f in facts), e


def test_corpus_labels_reports_passed_on_lookalikes_and_gone_as_people_mean_them():
    from chatsearch.parse.corpus import ELIDED, PASSED_ON, RELATIVES
    ex = generate(6000, seed=7)
    passed = [e for e in ex if any(e.sentence.lower().startswith(p) for p in PASSED_ON)]
    assert len(passed) > 10 and all(e.answer.startswith("observation | ") for e in passed)  # still a report
    lookalike = [e for e in ex if e.category != "correction" and re.search(r"\b(not ours|wrong one|doesn't match|wrong colour|someone else's)\b", e.sentence.lower())]
    assert len(lookalike) > 10 and all(e.answer == "other" for e in lookalike)  # one of its kind, not ours
    relatives = [e for e in ex if e.category == "other" and any(e.sentence.lower().startswith(w) for w in RELATIVES)]
    assert relatives and all(e.answer == "other" for e in relatives)
    gone = [e for e in ex if re.search(r"\bgone from\b", e.sentence.lower())]
    assert gone
    for e in gone:
        _, facts = read_answer(" " + e.answer, e.targets)
        assert [(f.relation, f.negated) for f in facts] == [("at", True)], e
    elided = [e for e in ex if e.category == "contrast" and re.search(
        r"(" + "|".join(re.escape(w) for ws in ELIDED.values() for w in ws) + r")( i think)?[.!]*( over)?$", e.sentence.lower())
        and " not " in f" {e.sentence.lower()} " and not re.search(r"\b(or|nor|neither)\b", e.sentence.lower())]
    assert elided
    for e in elided:  # "not behind 1, it's in front": two facts about one place
        _, facts = read_answer(" " + e.answer, e.targets)
        assert len({f.place for f in facts}) == 1 and sorted(f.negated for f in facts) == [False, True], e

def test_the_model_reads_what_the_line_before_said():
    from chatsearch.parse.finetune import prompt_text

    before = said_before([Observation("person", "south of", "building 21"), ("bag", "inside", "kiasma", True)])
    assert before == "person south of building 21; bag not inside kiasma"
    assert prompt_text("south of 22, over", ["person"], before) == \
        "targets: person\nbefore: person south of building 21; bag not inside kiasma\nsouth of 22, over\n>>"
    assert prompt_text("south of 22", ["person"]) == "targets: person\nsouth of 22\n>>"


def test_only_an_adapter_trained_so_is_shown_the_line_before(tmp_path):
    from chatsearch.parse.tuned import adapter_reads_before

    new, old, run = tmp_path / "new.gguf", tmp_path / "old.gguf", tmp_path / "run"
    (tmp_path / "new.json").write_text(json.dumps({"prompt": "targets+before"}))
    (tmp_path / "old.json").write_text(json.dumps({"steps": 1125}))
    run.mkdir()
    (run / "train_meta.json").write_text(json.dumps({"prompt": "targets+before"}))
    assert adapter_reads_before(new) and not adapter_reads_before(old) and not adapter_reads_before(None)
    assert adapter_reads_before(run / "parser-lora.gguf")
    assert not adapter_reads_before(tmp_path / "none" / "x.gguf")


def test_corpus_lines_before_make_no_report_a_correction():
    """A correction that no word marks as one ("south of 22" after "south of 21") always has its
    line before; a report's line before never says its target with its relation, unless it
    denied what the report now says ("behind 8" after "not behind 7")."""
    ex = generate(3000, seed=7)
    assert sum(1 for e in ex if e.category == "correction" and e.before) > 60
    assert sum(1 for e in ex if e.category != "correction" and e.before) > 300
    for e in ex:
        kind, facts = read_answer(" " + e.answer, e.targets)
        before = {(f.target, f.relation, f.negated) for f in read_answer(" observation | " + " | ".join(
            _as_fact(x, e.targets) for x in e.before.split("; ")), e.targets)[1]} if e.before else set()
        if kind == "observation":
            for f in facts:
                assert (f.target, f.relation, False) not in before, e
                assert f.negated is False or (f.target, f.relation, True) not in before, e
        cues = ("sorry", "scratch", "ignore", "actually", "no", "not", "wait", "mean", "oops", "bad", "correction",
                "wrong", "make", "only", "after", "outside", "should", "forget", "drop", "previous", "i", "um", "*", "!!")
        if kind == "correction" and facts and all(f.relation != "same" and f.place != "same" for f in facts) \
                and not set(re.findall(r"[a-z]+|\*|!!", e.sentence.lower())) & set(cues):
            assert e.before, e


def _as_fact(said: str, targets) -> str:
    """"bag not inside kiasma" as an answer's fact ("bag not inside @ kiasma")."""
    from chatsearch.vocab import RELATIONS

    t = next(t for t in sorted(targets, key=len, reverse=True) if said.startswith(t + " "))
    rest = said[len(t) + 1:]
    neg = rest.startswith("not ")
    rest = rest.removeprefix("not ")
    rel = next(r for r in sorted(RELATIONS, key=len, reverse=True) if rest.startswith(r + " "))
    return f"{t} {'not ' if neg else ''}{rel} @ {rest[len(rel) + 1:]}"


# --- the real model ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def tuned():
    from chatsearch.parse.tuned import TunedParser

    return TunedParser()


@pytest.mark.llm
@pytest.mark.parametrize("sentence, kind, fused", [
    ("the bag's not in front of building 5", "observation", ["bag is not in front of building 5"]),
    ("I think it's behind the library", "observation", ["bag is behind city library"]),
    ("is it behind 2?", "question", []),
    ("robot, go to building 9", "command", []),
    ("a guard is standing near 7", "other", []),
    ("no sign of the bag anywhere near barley house", "observation", ["bag is not near barley house"]),
])
def test_tuned_parser_on_each_kind(tuned, sentence, kind, fused):
    u = tuned.parse_utterance(sentence, ParseContext(LMS, ("bag",)))
    assert u.kind == kind and [str(o) for o in u.fusable()] == fused, u.raw


@pytest.mark.llm
def test_decoding_without_the_grammar_first_gives_the_grammars_answers(tuned):
    lines = ["bag's behind 6 i think", "the red car is on lavaca while the blue one is behind taylor hall",
             "is it inside 3??", "no sign of it near barley house, maybe north of 14", "robot go to 9",
             "sorry, I meant 5", "it's by the fence next to the library"]
    for line in lines:
        ctx = ParseContext(LMS, ("red car", "blue car") if "car" in line else ("bag",))
        tuned.grammar_first = True
        fast = tuned.raw(line, ctx)
        tuned.grammar_first = False
        try:
            slow = tuned.raw(line, ctx)
        finally:
            tuned.grammar_first = True
        assert fast == slow and answer_fits(slow, line, ctx.targets), (line, fast, slow)


def test_decision_steps_read_tokens_that_split_a_character():
    from chatsearch.parse.tuned import decision_steps

    pieces = [b" observation", b" |", b" bag", b" not", b" behind", b" @", b" k", b"\xc3", b"\xa4", b"mp", b" |",
              b" bag", b" near", b" @", b" 4"]

    class Llm:
        def detokenize(self, ids):
            return b"".join(pieces[i] for i in ids)

    class Trace:  # what the model wrote, one token per step (the first step saw the prompt)
        llm = Llm()

        def written(self):
            return list(range(len(pieces)))

    answer = " observation | bag not behind @ kämp | bag near @ 4"
    assert decision_steps(answer, Trace(), ("bag",)) == [3, 12]
    # an answer cut short at a fact (the token budget) still reads the facts it kept
    assert decision_steps(" observation | bag not behind @ kämp", Trace(), ("bag",)) == [3]
    assert decision_steps(" observation | bag near @ 5", Trace(), ("bag",)) == [None]


@pytest.mark.llm
def test_the_trace_reads_what_the_model_weighed(tuned):
    from chatsearch.parse.tuned import decision_steps

    ctx = ParseContext(LMS, ("bag",))
    for text, negated in (("the bag is not in front of building 5", True), ("the bag is in front of building 5", False)):
        u = tuned.parse_utterance(text, ctx)
        assert u.kind_share["observation"] > 0.9
        (k,) = decision_steps(u.raw, tuned.trace, ctx.targets)
        p_not = tuned.trace.steps[k][2]
        assert (p_not > 0.9) if negated else (p_not < 0.1), (text, p_not)
        assert u.fusable() == [Observation("bag", "in front of", "building 5", negated)] and not u.held


@pytest.mark.llm
def test_tuned_parser_keeps_what_it_can_use(tuned):
    u = tuned.parse_utterance("It's north of 14, near the fence", ParseContext(LMS, ("bag",)))
    assert u.fusable() == [Observation("bag", "north of", "building 14")] and u.unknown, u.raw


@pytest.mark.llm
def test_tuned_parser_corrections_and_two_targets(tuned):
    ctx = ParseContext(LMS, ("bag",))
    u = tuned.parse_utterance("sorry, I meant 5", ctx)
    assert u.kind == "correction", u.raw
    assert u.fusable([Observation("bag", "near", "building 4")]) == [Observation("bag", "near", "building 5")]
    ctx2 = ParseContext(LMS, ("red car", "blue car"))
    u = tuned.parse_utterance("the red car is on lavaca street while the blue one is behind taylor hall", ctx2)
    assert set(map(str, u.fusable())) == {"red car is at lavaca street", "blue car is behind taylor hall"}, u.raw


@pytest.mark.llm
def test_cli_parse_with_landmarks_and_details(tmp_path, capsys):
    from chatsearch.cli import main

    assert main(["parse", "--json", "--landmarks", "building 1,building 2,city library", "is it behind the library?"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["kind"] == "question" and out["observations"] == []
    f = tmp_path / "b.jsonl"
    f.write_text("".join(json.dumps({"id": f"r{k}", "sentence": s, "targets": ["bag"], "landmarks": ["building 1",
                                                                                                  "city library"],
                                     "kind": kd, "expected": e}) + "\n" for k, (s, kd, e) in enumerate([
        ("bag near the library", "observation", [{"target": "bag", "relation": "near", "landmark": "city library",
                                                  "negated": False}]),
        ("did you check building 1?", "question", [])])))
    det = tmp_path / "d.jsonl"
    assert main(["parse-eval", str(f), "--json", "--details", str(det)]) == 0
    s = json.loads(capsys.readouterr().out)
    rows = [json.loads(x) for x in det.read_text().splitlines()]
    assert len(rows) == 2 and {"ok", "kind", "raw", "dangerous"} <= set(rows[0])
    assert s["accuracy"] == sum(r["ok"] for r in rows) / 2 and s["dangerous"] == sum(bool(r["dangerous"]) for r in rows)


@pytest.mark.llm
def test_cli_parse_dialogue_reads_each_line_with_the_one_before(capsys):
    from chatsearch.cli import main

    lines = ["the bag is south of building 2", "sorry, 3 not 2"]
    assert main(["parse", "--json", "--dialogue", "--landmarks", "building 1,building 2,building 3", *lines]) == 0
    first, second = (json.loads(x) for x in capsys.readouterr().out.splitlines())
    assert first["observations"] == [{"target": "bag", "relation": "south of", "landmark": "building 2", "negated": False}]
    assert second["kind"] == "correction", second["raw"]
    assert second["observations"] == [{"target": "bag", "relation": "south of", "landmark": "building 3", "negated": False}]


@pytest.mark.slow
def test_cli_landmarks_bad_input_one_line(tmp_path):
    import subprocess
    import sys

    bad = tmp_path / "x.json"
    bad.write_text("{not json")
    for arg in (str(bad), str(tmp_path / "missing.json"), ","):
        r = subprocess.run([sys.executable, "-m", "chatsearch", "parse", "--parser", "rules", "--landmarks", arg, "hi"],
                           capture_output=True, text=True)
        assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.llm
def test_accuracy_floors_on_the_development_sets(tuned):
    """Floors a few points under the shipped adapter's measured accuracy (docs/parsing.md): a
    worse adapter, resolver or grammar fails here."""
    from pathlib import Path

    from chatsearch.parse.evaluate import evaluate_parser, load_benchmark

    data = Path(__file__).parent / "data"
    for name, floor in FLOORS.items():
        recs = load_benchmark(data / name)
        rep = evaluate_parser(tuned, recs[::4])  # every fourth record: the suite stays quick
        assert rep.correct / rep.n >= floor, (name, rep.correct / rep.n, rep.failures[:5])


def test_a_correction_it_cannot_use_leaves_the_line_before_standing():
    ctx = ParseContext(LMS, ("bag",))
    prev = [Observation("bag", "near", "building 3")]
    u = build_utterance("sorry, I meant 99", "correction", [Fact("bag", "same", "building 99")], ctx)
    assert u.unknown == ["building 99"] and not u.retract and u.fusable(prev) == prev
    gone = build_utterance("scratch that", "correction", [], ctx)
    assert gone.retract and gone.fusable(prev) == []
    two = [Observation("person", "near", "building 3"), Observation("bag", "near", "building 3")]
    assert apply_correction(two, [Fact("person", "same", "building 4"), Fact("person", "same", "building 3", True)]) \
        == [Observation("person", "near", "building 4"), two[1]]
    assert apply_correction([Observation("bag", "near", "building 4")],
                            [Fact("bag", "behind", "building 11"), Fact("bag", "north of", "building 3")]) == \
        [Observation("bag", "behind", "building 11"), Observation("bag", "north of", "building 3")]


def test_judge_counts_what_a_line_itself_adds():
    from chatsearch.parse.evaluate import Record, judge
    from chatsearch.parse.utterance import Utterance

    ctx = ParseContext(LMS, ("bag",))
    near3, not3 = Observation("bag", "near", "building 3"), Observation("bag", "near", "building 3", True)
    obs = Record("r", "", ctx, [near3], None, "observation")
    assert judge(obs, Utterance(""), [not3, near3])[1]  # both polarities fused: the flip is counted
    assert judge(obs, Utterance(""), [near3, near3]) == (True, [])  # facts are a set
    q = Record("q", "", ctx, [near3], None, "question", previous="the bag is near 3")
    assert judge(q, Utterance("", kind="question"), [near3], [near3]) == (True, [])
    assert judge(Record("q2", "", ctx, [], None, "question"), Utterance("", kind="question"), [near3])[1]
    err = Record("e", "", ctx, None, "unknown_landmark")
    assert judge(err, Utterance("", unknown=["fence"]), [])[0] and not judge(err, Utterance("", unknown=["x"]), [near3])[0]


def test_resolve_numbers_before_pointers():
    assert resolve("building one", LMS) == Resolved("building 1")
    assert isinstance(resolve("those", LMS), Reference) and isinstance(resolve("that one", LMS), Reference)
    assert resolve("the two buildings", LMS) != Resolved("building 2")


@pytest.mark.slow
def test_the_shipped_adapter_was_trained_on_this_corpus():
    """`chatsearch train --arch parser` regenerates the corpus the shipped adapter saw."""
    from chatsearch.parse.corpus import corpus_digest
    from chatsearch.paths import models_dir

    meta = json.loads((models_dir() / "parser-lora.json").read_text())
    assert corpus_digest(meta["examples"], meta["seed"]) == meta["corpus_digest"]
