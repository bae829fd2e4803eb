"""GeoJSON save/load of a ``Map`` in the local metric frame (docs/architecture.md, formats).

A FeatureCollection with foreign members ``name``, ``bounds``, ``frame`` and ``attribution``;
features carry ``properties.kind`` = ``building`` (``id``, optional ``name``, ``osm_id``,
``aliases``), ``entrance`` (``building``: the id it belongs to), ``road`` (``highway``, ``name``,
``width``) or ``place`` (``id``, ``name``, ``tags``, optional ``osm_ids``; a Point or MultiPoint).
Streets and intersections are derived from the roads, so they are not stored. Coordinates are
written as Python floats, so a save/load round trip is exact; files without aliases or places load.
"""

from __future__ import annotations

import json
from pathlib import Path

import shapely
from shapely.geometry import LineString, MultiPolygon, Polygon, mapping, shape

from chatsearch.errors import ChatsearchError, MapFileError
from chatsearch.world.types import Building, Map, Place, Road

FRAME = "local metric: x east, y north, metres"


def map_to_geojson(m: Map) -> dict:
    feats = []
    for b in m.buildings:
        props = {"kind": "building", "id": b.id}
        if b.name:
            props["name"] = b.name
        if b.osm_id:
            props["osm_id"] = b.osm_id
        if b.aliases:
            props["aliases"] = list(b.aliases)
        feats.append({"type": "Feature", "properties": props, "geometry": mapping(b.footprint)})
    for e in m.entrances:
        feats.append({"type": "Feature", "properties": {"kind": "entrance", "building": e.building},
                      "geometry": {"type": "Point", "coordinates": [e.x, e.y]}})
    for r in m.roads:
        props = {"kind": "road", "highway": r.highway, "width": r.width}
        if r.name:
            props["name"] = r.name
        feats.append({"type": "Feature", "properties": props, "geometry": mapping(r.centerline)})
    for p in m.places:
        props = {"kind": "place", "id": p.id, "name": p.name, "tags": dict(p.tags)}
        if p.osm_ids:
            props["osm_ids"] = list(p.osm_ids)
        feats.append({"type": "Feature", "properties": props, "geometry": mapping(p.geometry)})
    out = {"type": "FeatureCollection", "name": m.name, "bounds": list(m.bounds), "frame": FRAME}
    if m.attribution:
        out["attribution"] = m.attribution
    out["features"] = feats
    return out


def _jsonable(obj):
    """mapping() gives nested tuples; JSON wants lists (for a stable, diffable file)."""
    if isinstance(obj, (list, tuple)):
        return [_jsonable(o) for o in obj]
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    return obj


def save_geojson(m: Map, path: str | Path, indent: int | None = None) -> None:
    path = Path(path)
    text = json.dumps(_jsonable(map_to_geojson(m)), indent=indent, ensure_ascii=False)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text + "\n", encoding="utf-8")
    tmp.replace(path)  # never leave a half-written map behind


def geojson_to_map(data: dict, source: str = "<geojson>") -> Map:
    """Build a ``Map`` from parsed GeoJSON; raises ``MapFileError`` saying what is wrong."""
    def bad(msg: str) -> MapFileError:
        return MapFileError(f"{source}: {msg}")

    if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
        raise bad("not a GeoJSON FeatureCollection (top-level \"type\" must be \"FeatureCollection\")")
    feats = data.get("features")
    if not isinstance(feats, list):
        raise bad("\"features\" must be a list")
    blds: list[dict] = []
    ents: dict[str, list[tuple[float, float]]] = {}
    roads: list[Road] = []
    places: list[Place] = []
    for k, f in enumerate(feats):
        try:
            props = f.get("properties") or {}
            kind = props.get("kind")
            geom = shape(f["geometry"])
        except (AttributeError, KeyError, TypeError, ValueError, shapely.errors.GEOSException) as e:
            raise bad(f"feature {k} has no valid geometry ({e})") from None
        if kind == "building":
            if not isinstance(geom, (Polygon, MultiPolygon)):
                raise bad(f"feature {k}: a building needs a Polygon or MultiPolygon, got {geom.geom_type}")
            aliases = props.get("aliases", [])
            if not isinstance(aliases, list):
                raise bad(f"feature {k}: a building's aliases must be a list of names, got {aliases!r}")
            blds.append({"id": props.get("id"), "footprint": geom, "name": props.get("name"),
                         "osm_id": props.get("osm_id"), "aliases": tuple(aliases)})
        elif kind == "entrance":
            if geom.geom_type != "Point":
                raise bad(f"feature {k}: an entrance needs a Point, got {geom.geom_type}")
            ents.setdefault(props.get("building"), []).append((geom.x, geom.y))
        elif kind == "road":
            if not isinstance(geom, LineString):
                raise bad(f"feature {k}: a road needs a LineString, got {geom.geom_type}")
            try:
                roads.append(Road(geom, props.get("highway", "residential"), props.get("name"),
                                  float(props.get("width", -1.0))))
            except (ChatsearchError, TypeError, ValueError) as e:
                raise bad(f"feature {k}: {e}") from None
        elif kind == "place":
            tags, oids = props.get("tags", {}), props.get("osm_ids", [])
            if not isinstance(tags, dict) or not isinstance(oids, list):
                raise bad(f"feature {k}: a place's tags must be an object and its osm_ids a list")
            try:
                places.append(Place(props.get("id"), props.get("name") or props.get("id"), geom, tags, tuple(oids)))
            except ChatsearchError as e:
                raise bad(f"feature {k}: {e}") from None
        else:
            raise bad(f"feature {k}: properties.kind must be building, entrance, road or place, got {kind!r}")
    if not blds:
        raise bad("no buildings (no feature with properties.kind = \"building\"); "
                  "a search map needs buildings as landmarks")
    ids = {b["id"] for b in blds}
    orphans = sorted(set(ents) - ids, key=str)
    if orphans:
        raise bad(f"entrances refer to unknown building(s) {', '.join(map(str, orphans))}")
    try:
        buildings = tuple(Building(b["id"], b["footprint"], b["name"], tuple(ents.get(b["id"], ())), b["osm_id"],
                                   b["aliases"]) for b in blds)
        bounds = data.get("bounds")
        if bounds is None:
            allb = shapely.total_bounds([b.footprint for b in buildings] + [r.centerline for r in roads])
            bounds = tuple(float(v) for v in allb)
        name = data.get("name") or Path(source).stem
        return Map(name, tuple(bounds), buildings, tuple(roads), data.get("attribution"), tuple(places))
    except (ChatsearchError, TypeError, ValueError) as e:
        raise bad(str(e)) from None


def load_geojson(path: str | Path) -> Map:
    path = Path(path)
    if not path.is_file():
        raise MapFileError(f"{path}: no such file; give the path of a .geojson map")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise MapFileError(f"{path}: not a text file; give a UTF-8 GeoJSON map") from None
    except json.JSONDecodeError as e:
        raise MapFileError(f"{path}: malformed JSON at line {e.lineno}, column {e.colno}: {e.msg}") from None
    except OSError as e:
        raise MapFileError(f"{path}: cannot read ({e.strerror})") from None
    return geojson_to_map(data, str(path))
