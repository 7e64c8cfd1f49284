"""Every command x every class of bad input: exit code 2, one line on stderr, no traceback,
and nothing written or lost (issue 14's table)."""

import pytest
from typer.testing import CliRunner

from skytwin.jobs.cli import app
from skytwin.methods import MODELS_DIR

RUNNER = CliRunner()
COMMANDS = {
    "train": ["train", "--method", "dt-td3-ego-safe", "--steps", "50"],
    "evaluate": ["evaluate", "--method", "scripted", "--seeds", "0:1", "--workers", "1"],
    "mission": ["mission", "--method", "scripted"],
    "figure": ["figure", "sa_convergence"],
    "reproduce": ["reproduce", "--only", "sa_convergence"],
    "scene-export": ["scene", "export", "--seed", "0", "--out", "{tmp}/new.json"],
    "scene-import": ["scene", "import-geojson", "--out", "{tmp}/new.json", "{tmp}/ok.geojson"],
    "scene-show": ["scene", "show", "--out", "{tmp}/new.png"],
    "view": ["view"],
}
CONFIG_COMMANDS = [cmd for cmd in COMMANDS if cmd not in ("scene-show", "view")]
CONFIG_CASES = {  # class -> (extra arguments, message)
    "missing config": (["--config", "{tmp}/missing.toml"], "cannot read it"),
    "config not TOML": (["--config", "{tmp}/bad.toml"], "not valid TOML"),
    "unknown config key": (["--config", "{tmp}/unknown.toml"], "unknown config key"),
    "override not a number": (["--set", "uav.v_max_mps=fast"], "is not a number"),
    "override unknown key": (["--set", "nope.x=1"], "unknown config section"),
    "override without =": (["--set", "uav.v_max_mps"], "expected section.field=value"),
    "override out of range": (["--set", "uav.v_max_mps=-3"], "out of range"),
    "unknown radio model": (
        ["--set", "radio.model=okumura"],
        "radio.model = 'okumura' is unknown; allowed: paper, 3gpp-uma-av, 3gpp-umi-av, 3gpp-rma-av",
    ),
}
OUT_OPTION = {
    "train": "--out",
    "mission": "--out",
    "figure": "--out",
    "reproduce": "--out",
    "scene-export": "--out",
}
TABLE = [
    *[(cmd, case, *CONFIG_CASES[case]) for cmd in CONFIG_COMMANDS for case in CONFIG_CASES],
    *[(cmd, "output is a file", [OUT_OPTION[cmd], "{tmp}/afile"], "file") for cmd in OUT_OPTION],
    ("evaluate", "output is a folder", ["--json", "{tmp}"], "is a folder"),
    ("evaluate", "output under a file", ["--json", "{tmp}/afile/x.json"], "existing file"),
    ("mission", "output not creatable", ["--out", "/proc/skytwin/nope"], "cannot create"),
    ("evaluate", "bad seeds", ["--seeds", "5:2"], "A:B"),
    ("evaluate", "seeds not numbers", ["--seeds", "a:b"], "A:B"),
    ("train", "unknown method", ["--method", "sac"], "unknown method 'sac'"),
    ("evaluate", "unknown method", ["--method", "sac"], "unknown method 'sac'"),
    ("mission", "unknown method", ["--method", "sac"], "unknown method 'sac'"),
    ("figure", "unknown method", ["--methods", "sac"], "unknown method 'sac'"),
    ("reproduce", "unknown method", ["--methods", "sac"], "unknown method 'sac'"),
    ("train", "not a learned method", ["--method", "scripted"], "needs no training"),
    ("evaluate", "unknown shield", ["--shield", "wall"], "--shield 'wall'"),
    ("evaluate", "unknown backend", ["--backend", "spark"], "backend = 'spark'"),
    ("figure", "unknown backend", ["--backend", "spark"], "backend = 'spark'"),
    ("mission", "unknown shield", ["--shield", "wall"], "--shield 'wall'"),
    ("evaluate", "corrupt policy", ["--method", "dt-td3", "--policy", "{tmp}/bad.pt"], "corrupt"),
    ("mission", "corrupt policy", ["--method", "dt-td3", "--policy", "{tmp}/bad.pt"], "corrupt"),
    ("evaluate", "missing policy", ["--method", "dt-td3", "--policy", "{tmp}/no.pt"], "no such"),
    ("train", "corrupt checkpoint", ["--out", "{tmp}/broken", "--resume"], "corrupt"),
    ("train", "resume nothing", ["--out", "{tmp}/empty", "--resume"], "no such file"),
    ("train", "resume another method", ["--method", "td3-ego-safe", "--out", "{run}", "--resume"],
     "belongs to method 'dt-td3-ego-safe'"),
    ("train", "resume another seed", ["--out", "{run}", "--resume", "--seed", "9"],
     "seed: 0 -> 9"),
    ("train", "resume another config", ["--out", "{run}", "--resume", "--set",
     "uav.v_max_mps=30"], "config.uav.v_max_mps: 40.0 -> 30"),
    ("figure", "unknown figure", [], "unknown"),
    ("scene-export", "impossible city", ["--buildings", "400"], "buildings"),
    ("scene-show", "missing scene", ["{tmp}/none.json"], "no such file or shipped scene"),
    ("scene-show", "unknown schema version", ["{tmp}/v9.json"], "unknown schema version 9"),
    ("scene-show", "GU inside a building", ["{tmp}/gu_in.json"], "GU 0 at"),
    ("scene-import", "missing file", ["{tmp}/none.geojson"], "no such file"),
    ("scene-import", "not JSON", ["{tmp}/bad.toml"], "not readable JSON"),
    ("scene-import", "unknown crs", ["--crs", "utm"], "crs 'utm'"),
    ("scene-import", "empty window", ["--origin", "9000", "9000"],
     "no building inside the window"),
    ("scene-import", "output is a file", ["--out", "{tmp}/afile"], "file"),
    ("mission", "bad scene file", ["--scene", "{tmp}/v9.json"], "unknown schema version 9"),
    ("mission", "learned policy, other area", ["--method", "dt-td3-ego-mix", "--scene",
     "{tmp}/small.json"], "was trained on a 1000 x 1000"),
    ("evaluate", "GU seeds without scenes", ["--gu-seeds", "0:3"], "needs --scenes"),
    ("evaluate", "missing scene", ["--scenes", "{tmp}/none.json"], "no such file"),
    ("evaluate", "bad GU seeds", ["--scenes", "{tmp}/small.json", "--gu-seeds", "3:1"],
     "--gu-seeds '3:1'"),
    ("figure", "scene for another figure", ["--scene", "{tmp}/small.json"],
     "trajectory figure only"),
    ("mission", "fleet of none", ["--uavs", "0"], "--uavs 0"),
    ("evaluate", "fleet too large", ["--uavs", "17"], "--uavs 17"),
    ("mission", "fleet starts outside", ["--uavs", "9", "--set", "fleet.start_spacing_m=200"],
     "outside the area"),
    # issue 24's defects
    ("mission", "seed in another split", ["--seed", "-1000000"], "0 <= seed < 1000000"),
    ("evaluate", "policy for a planner", ["--method", "planner-oracle", "--policy", "x.pt"],
     "flies no policy file"),
    ("mission", "policy for a scripted method", ["--policy", "x.pt"], "flies no policy file"),
    ("evaluate", "policy is a folder", ["--method", "dt-td3", "--policy", "{tmp}/empty"],
     "is a folder"),
    ("mission", "an output file is a folder", ["--out", "{tmp}/outdir"], "is a folder"),
    ("train", "no update", ["--out", "{tmp}/noupdate"], "would take no update"),
    ("train", "resume at the run's step", ["--out", "{run}", "--resume", "--steps", "120"],
     "already at step 120"),
    ("train", "resume into a missing folder", ["--out", "{tmp}/gone", "--resume"], "no such file"),
    ("evaluate", "unknown suite", ["--suite", "papr"], "did you mean 'paper'"),
    ("mission", "suite and config", ["--suite", "paper", "--config", "{tmp}/bad.toml"],
     "give one"),
    ("train", "unknown suite", ["--suite", "hard"], "unknown suite 'hard'"),
    ("scene-import", "empty collection", ["{tmp}/empty.geojson"], "holds no feature"),
    ("scene-import", "only null geometry", ["{tmp}/null.geojson"], "has a geometry"),
    ("scene-import", "NaN coordinate", ["{tmp}/nan.geojson"], "not finite"),
    ("scene-import", "negative height", ["{tmp}/neg.geojson"], "height = -5"),
    ("scene-import", "unknown geometry", ["{tmp}/line.geojson"], "geometry type 'LineString'"),
    # issue 39: a policy file flies only as the method it records; a GeoJSON crs member
    ("evaluate", "policy of another method", ["--method", "dt-td3-ego-mix", "--policy",
     f"{MODELS_DIR}/dt-ddpg-ego-safe.pt"],
     "records method 'dt-ddpg-ego-safe', not 'dt-td3-ego-mix': fly it with --method"),
    ("evaluate", "policy of the DT method", ["--method", "td3", "--policy",
     f"{MODELS_DIR}/dt-td3.pt"], "records method 'dt-td3', not 'td3'"),
    ("mission", "policy of another method", ["--method", "td3", "--policy",
     f"{MODELS_DIR}/dt-td3.pt"], "records method 'dt-td3', not 'td3'"),
    ("evaluate", "a run of another method", ["--method", "td3-ego-safe", "--policy",
     "{run}/policy.pt"], "records method 'dt-td3-ego-safe', not 'td3-ego-safe'"),
    ("scene-import", "unknown crs member", ["{tmp}/crs_unknown.geojson"],
     "crs 'EPSG:999999' of the GeoJSON is unknown"),
    ("scene-import", "unreadable crs member", ["{tmp}/crs_link.geojson"],
     'crs member {"type": "link"'),
    ("scene-import", "metric against a crs member", ["{tmp}/crs_3857.geojson", "--crs", "metric"],
     "crs 'metric' contradicts the GeoJSON's crs member 'urn:ogc:def:crs:EPSG::3857'"),
    # issue 25: the mission viewer
    ("view", "not a mission folder", ["{tmp}/empty"],
     "/empty' is not a mission folder: no replay.npz"),
    ("view", "no such folder", ["{tmp}/none"], "no such folder; expected a mission folder"),
    ("view", "a file, not a folder", ["{tmp}/afile"], "is a file; expected a mission folder"),
    ("view", "corrupt replay", ["{tmp}/badrun"], "is not a readable replay"),
    ("view", "output is a folder", ["{tmp}/badrun", "--out", "{tmp}/empty"], "is a folder"),
    ("view", "output under a file", ["{tmp}/badrun", "--out", "{tmp}/afile/x.html"],
     "existing file"),
    # issue 39
    *[(cmd, "empty output", [OUT_OPTION[cmd], ""], "--out '': an empty path names no file")
      for cmd in OUT_OPTION],
    ("evaluate", "empty json path", ["--json", ""], "--json '': an empty path names no file"),
    ("evaluate", "empty json path, runs", ["--method", "dt-td3-ego-res", "--runs", "all",
     "--json", ""], "--json '': an empty path names no file"),
    ("train", "time cap of zero", ["--max-minutes", "0"],
     "--max-minutes 0: the wall-time cap must be > 0 minutes"),
    ("train", "negative time cap", ["--max-minutes", "-2"], "--max-minutes -2: "),
    ("train", "time cap not a number", ["--max-minutes", "nan"], "--max-minutes nan: "),
    ("train", "validation interval of zero", ["--eval-every-minutes", "0"],
     "--eval-every-minutes 0.0: the time between validations must be a finite number"),
    ("train", "resume with the time cap spent", ["--out", "{run}", "--resume", "--steps", "200",
     "--max-minutes", "0.0001"], "has already trained"),
    # issue 37: the [energy] section and the battery
    ("evaluate", "energy value out of range", ["--set", "energy.weight_n=-20"],
     "EnergyConfig.weight_n = -20 is out of range; allowed (0.0, 100000.0]"),
    ("mission", "energy value not a number", ["--set", "energy.rotor_solidity=high"],
     "EnergyConfig.rotor_solidity = 'high' is not a number; allowed (0.0, 1.0]"),
    ("train", "energy value out of range", ["--set", "energy.comm_power_w=-1"],
     "EnergyConfig.comm_power_w = -1 is out of range; allowed [0.0, 10000.0]"),
    ("evaluate", "energy key unknown", ["--set", "energy.mass_kg=2"],
     "unknown config key 'energy.mass_kg'"),
    ("evaluate", "battery out of range", ["--set", "uav.battery_wh=0"],
     "UavConfig.battery_wh = 0 is out of range; allowed (0.0, 100000.0]"),
    ("mission", "battery reserve out of range", ["--set", "uav.battery_reserve_fraction=1.5"],
     "UavConfig.battery_reserve_fraction = 1.5 is out of range; allowed [0.0, 0.99]"),
    # issue 36: training on N envs at once
    ("train", "no envs", ["--envs", "0"], "--envs 0: the number of envs must be an integer >= 1"),
    ("train", "utd of zero", ["--utd", "0"], "--utd 0.0: updates per env step must be a finite"),
    ("train", "negative utd", ["--utd", "-0.5"], "--utd -0.5: "),
    ("train", "utd not finite", ["--utd", "inf"], "--utd inf: "),
    ("train", "utd and train freq", ["--utd", "0.5", "--train-freq", "4"],
     "--utd 0.5 and --train-freq 4: both set the update rate; give one"),
    ("train", "batch of zero", ["--batch-size", "0"],
     "--batch-size 0: the mini-batch must be >= 1"),
    ("train", "envs for a taught method", ["--method", "dt-td3-ego-near", "--envs", "4",
     "--learning-starts", "10"], "--envs 4: dt-td3-ego-near is taught by the 'glide' rule"),
    ("train", "envs for residual actions", ["--method", "dt-td3-ego-res", "--envs", "4",
     "--learning-starts", "10"], "--envs 4: dt-td3-ego-res: residual = 'glide-safe'"),
    ("train", "envs for the veto state", ["--method", "dt-td3-veto", "--envs", "2",
     "--learning-starts", "10"], "--envs 2: dt-td3-veto: state = 'maps-veto' is not batched"),
    ("train", "envs under noisy sensing", ["--envs", "2", "--learning-starts", "10", "--set",
     "sensing.model=isac"], "--envs 2: dt-td3-ego-safe: sensing.model = 'isac' is not batched"),
    ("train", "resume at another envs", ["--out", "{run}", "--resume", "--steps", "200",
     "--envs", "3"], "--envs 3: the run in"),
]  # fmt: skip


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bad")
    (tmp / "bad.toml").write_text("[uav\n")
    (tmp / "unknown.toml").write_text("[uav]\nspeed = 3\n")
    (tmp / "afile").write_text("keep me\n")
    (tmp / "bad.pt").write_bytes(b"PK\x03\x04 not a zip")
    (tmp / "broken").mkdir()
    (tmp / "broken" / "checkpoint.pt").write_bytes(b"\x80\x02truncated")
    (tmp / "empty").mkdir()
    (tmp / "outdir" / "trajectory_2d.png").mkdir(parents=True)
    (tmp / "badrun").mkdir()
    (tmp / "badrun" / "replay.npz").write_bytes(b"PK\x03\x04 not an archive")
    _scene_files(tmp)
    run = tmp / "run"
    args = ["train", "--method", "dt-td3-ego-safe", "--steps", "120", "--out", str(run)]
    result = RUNNER.invoke(app, [*args, "--learning-starts", "60", "--checkpoint-every", "1"])
    assert result.exit_code == 0, result.output
    return tmp, run


def _scene_files(tmp):
    import json

    from skytwin.config import Config
    from skytwin.scenes.file import export_generated, save_scene_file

    doc = export_generated(Config(), 1).to_json()
    (tmp / "v9.json").write_text(json.dumps(doc | {"version": 9}))
    x0, y0, x1, y1 = doc["buildings"][0]["box_m"]
    doc["users"][0]["position_m"] = [(x0 + x1) / 2, (y0 + y1) / 2]
    (tmp / "gu_in.json").write_text(json.dumps(doc))
    small = Config().override({"area.size_x_m": 800.0, "area.size_y_m": 800.0})
    save_scene_file(export_generated(small, 1), tmp / "small.json")
    ring = [[100, 100], [200, 100], [200, 180], [100, 100]]
    feature = {"type": "Feature", "properties": {"height": 30},
               "geometry": {"type": "Polygon", "coordinates": [ring]}}  # fmt: skip
    (tmp / "ok.geojson").write_text(
        json.dumps({"type": "FeatureCollection", "features": [feature]})
    )
    bad = {
        "empty": [],
        "null": [{"type": "Feature", "geometry": None, "properties": {}}],
        "nan": [feature | {"geometry": {"type": "Polygon", "coordinates": [[[100, 100],
                [float("nan"), 100], [200, 180], [100, 100]]]}}],
        "neg": [feature | {"properties": {"height": -5}}],
        "line": [feature | {"geometry": {"type": "LineString", "coordinates": [[0, 0], [1, 1]]}}],
    }  # fmt: skip
    for name, features in bad.items():
        doc = {"type": "FeatureCollection", "features": features}
        (tmp / f"{name}.geojson").write_text(json.dumps(doc))
    crs = {
        "crs_unknown": {"type": "name", "properties": {"name": "EPSG:999999"}},
        "crs_link": {"type": "link", "properties": {"href": "crs.wkt"}},
        "crs_3857": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::3857"}},
    }
    for name, member in crs.items():
        doc = {"type": "FeatureCollection", "features": [feature], "crs": member}
        (tmp / f"{name}.geojson").write_text(json.dumps(doc))


def _args(cmd: str, extra: list[str], tmp, run) -> list[str]:
    base = list(COMMANDS[cmd])
    if cmd == "figure" and extra == []:
        base[1] = "no_such_figure"
    if cmd == "scene-import" and extra and not extra[0].startswith("--"):
        base.pop()  # the case's input file replaces the command's
    for option in ("--method", "--out"):  # the case's value replaces the command's
        if option in extra and option in base:
            i = base.index(option)
            del base[i : i + 2]
    return [a.format(tmp=tmp, run=run) for a in base + extra]


@pytest.mark.parametrize(("cmd", "case", "extra", "message"), TABLE,
                         ids=[f"{r[0]}-{r[1]}" for r in TABLE])  # fmt: skip
def test_bad_input_exits_2_with_one_line(files, cmd, case, extra, message):
    tmp, run = files
    before = sorted(p.name for p in tmp.iterdir())
    result = RUNNER.invoke(app, _args(cmd, extra, tmp, run))
    assert result.exit_code == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert message in lines[0]
    assert "Traceback" not in result.stdout + result.stderr
    assert result.stdout == ""  # no work was done before the error
    assert sorted(p.name for p in tmp.iterdir()) == before
    assert (tmp / "afile").read_text() == "keep me\n"


def test_table_covers_every_command_and_class():
    covered = {(cmd, case) for cmd, case, *_ in TABLE}
    assert {cmd for cmd, _ in covered} == set(COMMANDS)
    assert all((cmd, case) in covered for cmd in CONFIG_COMMANDS for case in CONFIG_CASES)
    assert len(TABLE) >= 60
