"""Typed errors. The library raises these with the fix in the message; only ``cli.py`` catches
them, prints one line and exits 2."""

from __future__ import annotations

import difflib


class ChatsearchError(Exception):
    """Base class for every error that is the user's input, not a bug."""


class InvalidInput(ChatsearchError, ValueError):
    """A value given to a dataclass or function is malformed; the message says how to fix it."""


class MapFileError(ChatsearchError):
    """A map file is missing, unreadable, malformed, or has no buildings."""


class UnknownMap(ChatsearchError):
    """A map name that is neither a bundled region nor a file."""

    def __init__(self, name: str, known: list[str]):
        self.name, self.known = name, known
        close = difflib.get_close_matches(name, known, n=3, cutoff=0.5)
        hint = f" Did you mean {', '.join(close)}?" if close else ""
        super().__init__(
            f"unknown map {name!r}.{hint} Run `chatsearch maps list` for the {len(known)} bundled "
            "regions, or pass a .geojson/.osm/.osm.pbf file."
        )


class UnknownLandmark(ChatsearchError):
    """A landmark that is not on the map. Carries the closest known names."""

    def __init__(self, name: str, closest: list[str]):
        self.name, self.closest = name, closest
        hint = f" Closest on this map: {', '.join(closest)}." if closest else ""
        super().__init__(f"no landmark {name!r} on this map.{hint}")


class NotABuilding(UnknownLandmark):
    """A name that is on the map but is a street, intersection or place, where a building is needed."""

    def __init__(self, name: str, kind: str, landmark_id: str):
        self.name, self.kind, self.landmark_id, self.closest = name, kind, landmark_id, []
        what = "" if landmark_id.lower() == " ".join(name.lower().split()) else f" ({landmark_id})"
        ChatsearchError.__init__(self, f"{name}{what} is a{'n' if kind[0] in 'aeiou' else ''} {kind}, not a building; "
                                       "only buildings can be used here: give building N or a building's name")


class AmbiguousLandmark(UnknownLandmark):
    """A name that several landmarks on the map answer to. Carries their ids in ``closest``."""

    def __init__(self, name: str, candidates: list[str]):
        self.name, self.closest = name, candidates
        ChatsearchError.__init__(self, f"{name!r} names {len(candidates)} landmarks on this map: "
                                       f"{', '.join(candidates)}; say which one")


class Interrupted(ChatsearchError):
    """Work in the background (a grounder's ``learn``) stopped because its caller asked it to."""


class RelationNotApplicable(ChatsearchError):
    """A relation that means nothing for this kind of landmark ("inside" a street), or that needs
    something the landmark lacks (a street beside a place for "across from")."""


class KindNotSupported(NotABuilding):
    """A grounder that takes buildings only was given another kind of landmark."""

    def __init__(self, grounder: str, name: str, kind: str, landmark_id: str, instead: str = "expert"):
        self.name, self.kind, self.landmark_id, self.closest, self.grounder = name, kind, landmark_id, [], grounder
        what = "" if landmark_id.lower() == " ".join(name.lower().split()) else f" ({landmark_id})"
        ChatsearchError.__init__(self, f"{grounder} grounds buildings only; {name}{what} is "
                                       f"a{'n' if kind[0] in 'aeiou' else ''} {kind}: use --grounder {instead}")
