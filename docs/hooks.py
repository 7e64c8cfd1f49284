"""MkDocs hooks of the skytwin site (``hooks:`` in ``mkdocs.yml``), run at build time.

Two jobs, so that the site can never drift from the code and the pages read the same on
GitHub as on the site:

- **Generated blocks.** Every ``<!-- name -->...<!-- /name -->`` block of a page whose
  name is :func:`skytwin.experiments.tables.pages.page_blocks`' ``methods`` is refilled from the
  registry (:data:`skytwin.methods.METHODS`), so the method table of ``concepts.md``
  lists exactly the registered methods of the code being documented. (The result
  tables are refreshed in the page sources by ``skytwin report --pages``: they come
  from evaluations, not from the code.)
- **Repository files in the site.** Pages link to a few files outside ``docs/`` the way
  GitHub resolves them (``../results/REPORT.md``, ``../results/figures/fig_fleet.png``);
  the files of :data:`MOUNTED` are added to the site under ``repo/`` and such links are
  rewritten to point there. Any other link that leaves ``docs/`` stays as it is, and the
  strict build fails on it.

Nothing here reaches the network.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path

from mkdocs.structure.files import File, Files

REPO = Path(__file__).resolve().parents[1]
MOUNT = "repo"
"""The site folder that holds the repository files of :data:`MOUNTED`."""
MOUNTED = {
    "results/REPORT.md": "",
    "results/figures": ".png",
    "results/mission_example": ".png",
}
"""Repository path -> the suffix of the files taken from it ('' for the file itself)."""

_LINK = re.compile(r"(\]\()([^)\s#]+)(#[^)\s]*)?(\))")


def _mounted_files() -> list[str]:
    """The repository-relative paths of the files the site carries under ``repo/``."""
    found = []
    for rel, suffix in MOUNTED.items():
        path = REPO / rel
        if path.is_file():
            found.append(rel)
        elif path.is_dir():
            found += sorted(p.relative_to(REPO).as_posix() for p in path.rglob(f"*{suffix}"))
    return found


def on_files(files: Files, config) -> Files:
    """Add the repository files of :data:`MOUNTED` to the site under ``repo/``."""
    for rel in _mounted_files():
        files.append(File.generated(config, f"{MOUNT}/{rel}", abs_src_path=str(REPO / rel)))
    return files


def _rewrite(markdown: str, page_dir: Path, page_uri_dir: str, docs_dir: Path) -> str:
    """Point links that leave ``docs/`` for a mounted file at its copy under ``repo/``."""
    mounted = set(_mounted_files())

    def sub(match: re.Match) -> str:
        target = match.group(2)
        if "://" in target or target.startswith(("/", "mailto:")):
            return match.group(0)
        resolved = (page_dir / target).resolve()
        if resolved.is_relative_to(docs_dir) or not resolved.is_relative_to(REPO):
            return match.group(0)
        rel = resolved.relative_to(REPO).as_posix()
        if rel not in mounted:
            return match.group(0)
        new = posixpath.relpath(f"{MOUNT}/{rel}", page_uri_dir or ".")
        return f"{match.group(1)}{new}{match.group(3) or ''}{match.group(4)}"

    return _LINK.sub(sub, markdown)


def on_page_markdown(markdown: str, page, config, files: Files) -> str:
    """Refill the ``methods`` block from the registry; rewrite links to mounted files."""
    if "<!-- methods -->" in markdown:
        from skytwin.experiments.tables.pages import fill_text
        from skytwin.experiments.tables.report import methods_table

        markdown, _ = fill_text(markdown, {"methods": methods_table()})
    docs_dir = Path(config["docs_dir"]).resolve()
    src = page.file.abs_src_path
    if src is None:
        return markdown
    return _rewrite(
        markdown, Path(src).resolve().parent, posixpath.dirname(page.file.src_uri), docs_dir
    )
