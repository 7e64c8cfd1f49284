"""OpenStreetMap buildings in: an ``.osm.pbf`` (or ``.osm``) file read with pyosmium.

Every closed way or multipolygon relation tagged ``building`` (other than ``no``)
becomes a GeoJSON-like feature in lon/lat with its tags as properties, and the
features go through :func:`skytwin.scenes.geojson.import_features` (heights from
``height`` or ``building:levels``, the window, GUs, BS and start). The optional extra
``skytwin[osm]`` installs pyosmium. OSM data is (c) OpenStreetMap contributors under the
ODbL; every scenario made from it carries :data:`ATTRIBUTION` in its ``source``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from skytwin.scenes.file import SceneFileError

ATTRIBUTION = (
    "Map data (c) OpenStreetMap contributors, ODbL 1.0, https://www.openstreetmap.org/copyright"
)
TAGS = ("building", "height", "building:levels", "name")


def read_osm_buildings(path: str | Path) -> list[dict[str, Any]]:
    """The building features of an OSM file (GeoJSON-like dicts in lon/lat).

    Raises:
        SceneFileError: pyosmium is missing, or the file is missing or unreadable.
    """
    try:
        import osmium
    except ImportError:
        raise SceneFileError(
            "reading OSM files needs pyosmium: pip install 'skytwin[osm]'"
        ) from None
    path = Path(path)
    if not path.is_file():
        raise SceneFileError(f"OSM file {str(path)!r}: no such file")
    factory = osmium.geom.GeoJSONFactory()
    features: list[dict[str, Any]] = []

    class _Buildings(osmium.SimpleHandler):
        def area(self, a: Any) -> None:
            if a.tags.get("building", "no") == "no":
                return
            try:
                geometry = json.loads(factory.create_multipolygon(a))
            except RuntimeError:  # an unclosed or broken ring in the extract
                return
            kind = "way" if a.from_way() else "relation"
            props = {k: a.tags[k] for k in TAGS if k in a.tags}
            features.append(
                {
                    "type": "Feature",
                    "id": f"{kind}/{a.orig_id()}",
                    "geometry": geometry,
                    "properties": props,
                }
            )

    try:
        _Buildings().apply_file(str(path), locations=True)
    except RuntimeError as err:
        raise SceneFileError(f"OSM file {str(path)!r}: not readable ({err})") from None
    return features
