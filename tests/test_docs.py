"""The documentation site builds offline in strict mode, and says what the code holds.

``mkdocs build --strict`` (``mkdocs.yml``: ``validation`` turns broken links, missing
anchors and pages left out of the nav into warnings, strict turns warnings into a
failed build; mkdocstrings fails on a reference it cannot resolve) runs once per test
session into a temporary folder. The built method table must list every method of the
registry (it is generated from it at build time by ``docs/hooks.py``), and the result
pages must hold every generated block of ``skytwin.experiments.tables.report``. The config
must not reach the network: no web fonts, no plugin beyond search and mkdocstrings.
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    env = os.environ | {"NO_MKDOCS_2_WARNING": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{proc.stdout}\n{proc.stderr}"
    return out


def _config() -> dict:
    class Loader(yaml.SafeLoader):
        pass

    # mkdocs.yml may use mkdocs' !ENV / !relative tags; read them as plain values.
    Loader.add_multi_constructor("!", lambda loader, suffix, node: None)
    return yaml.load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"), Loader=Loader)


def test_the_config_is_strict_and_offline():
    cfg = _config()
    assert cfg["strict"] is True
    assert cfg["theme"]["font"] is False  # no Google Fonts at build or view time
    names = {p if isinstance(p, str) else next(iter(p)) for p in cfg["plugins"]}
    assert names <= {"search", "mkdocstrings"}, names  # no social cards, no privacy fetches
    assert "inventories" not in str(cfg["plugins"])  # no objects.inv fetched from elsewhere
    for key in ("extra_css", "extra_javascript"):
        assert not any("://" in str(x) for x in cfg.get(key, []))
    links = cfg["validation"]["links"]
    assert {links[k] for k in ("not_found", "anchors", "unrecognized_links")} == {"warn"}
    assert cfg["validation"]["nav"]["omitted_files"] == "warn"


def test_the_site_builds_and_lists_every_registered_method(site):
    from skytwin.methods import METHODS

    page = (site / "concepts" / "index.html").read_text(encoding="utf-8")
    missing = [name for name in METHODS if f"<td><code>{name}</code></td>" not in page]
    assert not missing, f"the method table of concepts.md lacks {missing}"
    reference = (site / "reference" / "methods" / "index.html").read_text(encoding="utf-8")
    assert 'id="skytwin.methods.Method"' in reference  # the API reference from the docstrings
    assert (site / "repo" / "results" / "REPORT" / "index.html").is_file()
    assert (site / "repo" / "results" / "mission_example" / "trajectory_2d.png").is_file()


def _blocks(text: str) -> dict[str, str]:
    return dict(re.findall(r"<!-- ([\w-]+) -->\n(.*?)\n<!-- /\1 -->", text, flags=re.S))


def test_the_result_pages_hold_every_generated_block(site):
    from skytwin.experiments.tables.pages import readme_blocks

    source = _blocks((ROOT / "docs" / "results.md").read_text(encoding="utf-8"))
    names = [*readme_blocks(), "summary"]
    missing = [n for n in names if n not in source]
    assert not missing, f"docs/results.md lacks the generated blocks {missing}"
    for name in names:
        assert source[name].startswith("|"), f"block {name} of docs/results.md is no table"
    built = (site / "results" / "index.html").read_text(encoding="utf-8")
    assert all(f"<!-- {n} -->" in built for n in names)
    readme = _blocks((ROOT / "README.md").read_text(encoding="utf-8"))
    assert readme.get("summary", "").startswith("| method |")
    assert readme["summary"] == source["summary"]


def test_every_generated_block_equals_what_the_generator_writes_now():
    """No page holds a stale table: filling the blocks again changes no page."""
    from skytwin.experiments.tables.pages import fill_text, page_blocks, pages

    blocks = page_blocks()
    stale = {}
    for path in pages(ROOT):
        text = path.read_text(encoding="utf-8")
        filled, done = fill_text(text, blocks)
        if filled != text:
            now = _blocks(filled)
            stale[str(path.relative_to(ROOT))] = [n for n in done if _blocks(text).get(n) != now[n]]
    assert not stale, f"stale generated blocks (skytwin report --pages): {stale}"


def test_one_call_fills_the_readme_and_every_docs_page(tmp_path):
    from skytwin.experiments.tables.pages import fill_pages

    (tmp_path / "docs" / "howto").mkdir(parents=True)
    (tmp_path / "README.md").write_text("a\n<!-- summary -->\nold\n<!-- /summary -->\n")
    (tmp_path / "docs" / "results.md").write_text("<!-- t -->\n<!-- /t -->\n<!-- x -->y")
    (tmp_path / "docs" / "howto" / "plain.md").write_text("no block\n")
    done = fill_pages(tmp_path, {"summary": "| s |", "t": "| t |"})
    assert done == {"README.md": ["summary"], "docs/results.md": ["t"]}
    assert (tmp_path / "README.md").read_text() == "a\n<!-- summary -->\n| s |\n<!-- /summary -->\n"
    results = (tmp_path / "docs" / "results.md").read_text()
    assert results == "<!-- t -->\n| t |\n<!-- /t -->\n<!-- x -->y"
    assert (tmp_path / "docs" / "howto" / "plain.md").read_text() == "no block\n"
