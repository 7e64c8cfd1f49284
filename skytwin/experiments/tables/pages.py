"""The generated blocks of the README and the docs pages, and the filling of them.

What: every ``<!-- name -->...<!-- /name -->`` block of ``README.md`` and ``docs/**/*.md``
by name (:func:`page_blocks`: the result tables of ``report``, the fair trial's of
``claims``, the hard suites', the noisy twin's and the study's), and the writing of them
(:func:`fill_pages`, ``skytwin report --pages``). Why apart: the tables are made by the
modules that know them; this module only gathers them, so none of those imports another
to reach the pages.
"""

from __future__ import annotations

import re
from pathlib import Path

from skytwin.experiments.tables import channels, claims, hard, noisy, study
from skytwin.experiments.tables.report import (
    DENSE_DIR,
    EVALUATION_DIR,
    FIGURES_DIR,
    SCENES_DIR,
    STRICT_DIR,
    ablation_table,
    evaluation_table,
    fleet_table,
    methods_table,
    paired_table,
    summary_table,
)
from skytwin.paths import source_root


def page_blocks() -> dict[str, str]:
    """Every generated block of the README and the docs pages, by marker name."""
    return readme_blocks() | {"summary": summary_table(), "methods": methods_table()}


def readme_blocks() -> dict[str, str]:
    """The result tables, by their ``<!-- name -->`` markers (``docs/results.md``)."""
    return {
        "eval-table": evaluation_table(),
        "pairs": paired_table(),
        "ablation": ablation_table(),
        "ablation-dense": ablation_table(DENSE_DIR),
        "ablation-strict": ablation_table(STRICT_DIR),
        "ablation-strict-dense": ablation_table(STRICT_DIR / "dense"),
        "scene-helsinki": evaluation_table(SCENES_DIR / "helsinki"),
        "scene-helsinki-traced": "\n".join(channels.lines(SCENES_DIR / "helsinki")),
        "fleet": fleet_table(),
        "fleet-dense": fleet_table(FIGURES_DIR / "fleet-dense" / "fig_fleet.csv"),
        **_claims_blocks(),
    } | _suite_blocks()


def _claims_blocks() -> dict[str, str]:
    """The fair trial's tables (:mod:`skytwin.experiments.tables.claims`)."""
    return {"claims": claims.table(), "one-change": claims.one_change_table()}


def _suite_blocks() -> dict[str, str]:
    """The hard suites' tables (``skytwin.experiments.tables.hard``), where evaluated."""
    hard_dir = EVALUATION_DIR / "regulated-heavy"
    blocks = {}
    if hard_dir.is_dir():
        blocks["hard-table"] = evaluation_table(hard_dir)
        blocks["hard-ablation"] = ablation_table(hard_dir)
        blocks["hard-pairs"] = "\n".join(hard.paired_lines(hard_dir))
        blocks["hard-runs"] = "\n".join(hard.run_lines(hard_dir))
        blocks["hard-noise"] = "\n".join(hard.noise_lines(hard_dir))
    if (EVALUATION_DIR / "helsinki-heavy").is_dir():
        blocks["hard-helsinki"] = evaluation_table(EVALUATION_DIR / "helsinki-heavy")
        blocks["hard-helsinki-traced"] = "\n".join(
            channels.lines(EVALUATION_DIR / "helsinki-heavy")
        )
    return blocks | noisy.blocks() | study.blocks() | _race_blocks()


def _race_blocks() -> dict[str, str]:
    """The race's tables (:mod:`skytwin.experiments.race`), per suite raced."""
    from skytwin.experiments import race

    return {f"race-{suite}": race.table(suite) for suite in race.SUITES}


def fill_text(text: str, blocks: dict[str, str]) -> tuple[str, list[str]]:
    """``text`` with each ``<!-- name -->...<!-- /name -->`` block replaced; the names done."""
    done = []
    for name, table in blocks.items():
        pattern = rf"<!-- {re.escape(name)} -->.*?<!-- /{re.escape(name)} -->"
        block = f"<!-- {name} -->\n{table}\n<!-- /{name} -->"
        text, n = re.subn(pattern, lambda _, block=block: block, text, flags=re.S)
        done += [name] * bool(n)
    return text, done


def fill_markdown(path: Path, blocks: dict[str, str]) -> list[str]:
    """Replace each ``<!-- name -->...<!-- /name -->`` block of ``path``; the names done."""
    text, done = fill_text(path.read_text(encoding="utf-8"), blocks)
    path.write_text(text, encoding="utf-8")
    return done


def pages(root: Path) -> list[Path]:
    """The Markdown files that may hold generated blocks: the README and ``docs/**/*.md``."""
    return [root / "README.md", *sorted((root / "docs").rglob("*.md"))]


def fill_pages(root: Path | None = None, blocks: dict[str, str] | None = None) -> dict:
    """Refresh every generated block of the README and the docs pages under ``root``.

    ``root`` defaults to the source checkout, ``blocks`` to :func:`page_blocks`. A file
    is rewritten only where a block changed. Returns the blocks filled, by file.
    """
    root = root or source_root() or Path.cwd()
    blocks, filled = (page_blocks() if blocks is None else blocks), {}
    for path in pages(root):
        if not path.is_file():
            continue
        before = path.read_text(encoding="utf-8")
        text, done = fill_text(before, blocks)
        if text != before:
            path.write_text(text, encoding="utf-8")
        if done:
            filled[str(path.relative_to(root))] = done
    return filled
