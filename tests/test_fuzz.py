"""Fuzzing the loaders and the CLI (hypothesis): every input loads or is refused cleanly.

Generated ``--set`` items, config files, GeoJSON documents and mutated scenario files go
to the loaders; each either loads or raises the loader's own error (``ConfigError``,
``SceneFileError``: a ``ValueError`` with one line), never anything else; a sample goes
through the command line, where a refusal is exit code 2 with one ``error:`` line and no
traceback. Inputs tried per run: :data:`EXAMPLES` per loader test (4 tests) plus
:data:`CLI_EXAMPLES` command lines, 340 in all.
"""

import json
import math
import string

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from skytwin.config import Config, ConfigError, from_dict, parse_overrides, to_dict
from skytwin.jobs.cli import app
from skytwin.scenes.file import SceneFileError, export_generated, load_scene_file

EXAMPLES = 80
CLI_EXAMPLES = 20
SETTINGS = settings(max_examples=EXAMPLES, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])  # fmt: skip
TREE = to_dict(Config())
KEYS = [f"{s}.{k}" for s, fields in TREE.items() for k in fields]
WORD = st.text(string.ascii_letters + string.digits + "_.", min_size=1, max_size=12)
RAW = st.one_of(
    st.integers(-10**6, 10**6).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["true", "false", "nan", "inf", "[1, 2]", "[10, 10, 20]", '"clamp"',
                     '"end"', "veto", "{a = 1}", "", "[", "1e400", "-0.0"]),
    st.text(max_size=10),
)  # fmt: skip


@SETTINGS
@given(st.lists(st.tuples(st.one_of(st.sampled_from(KEYS), WORD), RAW), max_size=4))
def test_set_items_load_or_raise_config_error(items):
    texts = [f"{k}={v}" for k, v in items]
    try:
        cfg = Config().override(parse_overrides(texts))
    except ConfigError as err:
        assert "\n" not in str(err).strip()
        return
    assert isinstance(cfg, Config)


JSONISH = st.recursive(
    st.none() | st.booleans() | st.integers(-1000, 1000) | st.floats(-1e4, 1e4) | WORD,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(WORD, inner, max_size=4),
    max_leaves=12,
)


@SETTINGS
@given(st.dictionaries(st.sampled_from(sorted(TREE)), st.dictionaries(WORD, JSONISH, max_size=3),
                       max_size=3))  # fmt: skip
def test_config_tables_load_or_raise_config_error(tree):
    try:
        from_dict(tree)
    except ConfigError as err:
        assert str(err)


COORD = st.floats(-200.0, 1200.0) | st.sampled_from([math.nan, math.inf, 1e12])
RING = st.lists(st.lists(COORD, min_size=2, max_size=3), min_size=0, max_size=6)
GEOMETRY = st.one_of(
    st.none(),
    st.fixed_dictionaries({"type": st.just("Polygon"), "coordinates": st.lists(RING, max_size=2)}),
    st.fixed_dictionaries({"type": st.just("Point"), "coordinates": st.lists(COORD, max_size=3)}),
    st.fixed_dictionaries({"type": st.sampled_from(["LineString", "MultiPolygon", "Nope"]),
                           "coordinates": JSONISH}),
    JSONISH,
)  # fmt: skip
PROPS = st.one_of(st.none(), st.dictionaries(
    st.sampled_from(["height", "building:levels", "role", "z_m", "id"]),
    st.one_of(st.floats(-50, 300), st.integers(-5, 60), WORD, st.none()), max_size=3))  # fmt: skip
FEATURE = st.fixed_dictionaries({"type": st.just("Feature"), "geometry": GEOMETRY,
                                 "properties": PROPS})  # fmt: skip


@SETTINGS
@given(st.lists(FEATURE, max_size=4))
def test_geojson_imports_or_raises_scene_file_error(features):
    from skytwin.scenes.geojson import ImportOptions, import_features

    try:
        import_features(features, Config(), ImportOptions(), {"kind": "geojson"})
    except SceneFileError as err:  # a ValueError subclass, one line
        assert "\n" not in str(err).strip()


BASE = export_generated(Config(), 3).to_json()
FIELDS = ["schema", "version", "area", "bs_m", "uav_start_m", "buildings", "users", "data_mbit"]


@SETTINGS
@given(st.lists(st.tuples(st.sampled_from(FIELDS), JSONISH), min_size=1, max_size=3))
def test_mutated_scene_files_load_or_raise_scene_file_error(tmp_path_factory, changes):
    doc = json.loads(json.dumps(BASE)) | dict(changes)
    path = tmp_path_factory.mktemp("fuzz") / "scene.json"
    path.write_text(json.dumps(doc))
    try:
        load_scene_file(path, Config())
    except SceneFileError as err:
        assert str(err)


@settings(max_examples=CLI_EXAMPLES, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])  # fmt: skip
@given(st.lists(st.tuples(st.one_of(st.sampled_from(KEYS), WORD), RAW), min_size=1, max_size=2))
def test_cli_set_values_run_or_exit_2_with_one_line(tmp_path_factory, items):
    out = tmp_path_factory.mktemp("cli") / "scene.json"
    args = ["scene", "export", "--seed", "0", "--out", str(out)]
    for k, v in items:
        args += ["--set", f"{k}={v}"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code in (0, 2), (args, result.output, repr(result.exception))
    if result.exit_code == 2:
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), (args, result.stderr)
        assert not out.exists()
