"""MkDocs hooks of the documentation site (mkdocs.yml: ``hooks``).

The pages in ``docs/`` link to the repository's own files as GitHub shows them: the committed
boards (``../leaderboard/v2/README.md``), the baseline configs (``../baselines/dagger.toml``), the
task specs, the root files (``../CONTRIBUTING.md``). For the site to keep those links, and for
``mkdocs build --strict`` to still fail on a broken one:

- :func:`on_files` adds those files to the site at their repository paths (``leaderboard/...``,
  minus the per-episode records; ``baselines/*.toml``; ``tasks/``; the root files), so the site
  root mirrors the repository root and the boards' own relative links resolve as they do on GitHub;
- :func:`on_page_markdown` resolves every page's relative link in the repository and rewrites it
  into the link between the two files in the site (``docs/`` is the site's root; an added file
  keeps its repository path; a folder means its README); a link to nothing is left as written,
  and MkDocs's strict validation fails on it.

The links of the added repository files (the boards, written by ``sgbench leaderboard``) are
theirs: read on GitHub, they resolve there (a board's link to a folder, an anchor of the README a
NOTES.md is spliced into). :func:`on_config` therefore reports MkDocs's link warnings about those
files as information; a warning about a page of ``docs/`` still fails the strict build.
"""

from __future__ import annotations

import logging
import posixpath
import re
from pathlib import Path

from mkdocs.structure.files import File, Files, InclusionLevel

ROOT = Path(__file__).resolve().parents[1]
INCLUDED = ("leaderboard", "baselines", "tasks")
"""Repository folders whose files join the site (at their repository paths)."""
LEFT_OUT = ("leaderboard/v1/records/", "leaderboard/v2/records/", "leaderboard/robustness/records/",
            "baselines/checkpoints/")
"""Not part of the site: per-episode records and checkpoints (binary data; the repository has them)."""
SUFFIXES = {".md", ".png", ".svg", ".csv", ".toml", ".json", ".html"}
ROOT_FILES = ("CITATION.cff", "LICENSE", "CONTRIBUTING.md", "CHANGELOG.md", "README.md")
LINK = re.compile(r"(?<!!)(\]\()([^)\s]+)(\))|(!\[[^\]]*\]\()([^)\s]+)(\))")


class _RepositoryFileLinks(logging.Filter):
    """MkDocs's link warnings about an added repository file (not a page of ``docs/``) as INFO."""

    def __init__(self, added: set[str]):
        super().__init__()
        self.added = added

    def filter(self, record: logging.LogRecord) -> bool:
        match = re.match(r"Doc file '([^']+)'", str(record.msg))
        if record.levelno == logging.WARNING and match and match.group(1) in self.added:
            record.levelno, record.levelname = logging.INFO, "INFO"
        return True


_FILTER = _RepositoryFileLinks(set())


def on_config(config):
    _FILTER.added.clear()
    _FILTER.added.update(_repo_files())
    logger = logging.getLogger("mkdocs.structure.pages")
    if _FILTER not in logger.filters:
        logger.addFilter(_FILTER)
    return config


def _repo_files() -> list[str]:
    paths = []
    for folder in INCLUDED:
        for path in sorted((ROOT / folder).rglob("*")):
            rel = path.relative_to(ROOT).as_posix()
            if path.is_file() and path.suffix in SUFFIXES and not rel.startswith(LEFT_OUT) \
                    and not any(part.startswith(".") for part in path.relative_to(ROOT).parts):
                paths.append(rel)
    return paths + [name for name in ROOT_FILES if (ROOT / name).is_file() and name != "README.md"]


def on_files(files: Files, config) -> Files:
    for rel in _repo_files():
        if files.get_file_from_path(rel) is None:
            file = File(rel, src_dir=str(ROOT), dest_dir=config["site_dir"],
                        use_directory_urls=config["use_directory_urls"], inclusion=InclusionLevel.NOT_IN_NAV)
            if not file.is_documentation_page():
                file.inclusion = InclusionLevel.INCLUDED
            files.append(file)
    return files


def _site_path(repo_path: str) -> str:
    """Where a repository file lies in the site: ``docs/x.md`` -> ``x.md``; an added file at its own path."""
    return repo_path[len("docs/"):] if repo_path.startswith("docs/") else repo_path


def _rewrite(link: str, page_repo_path: str) -> str:
    """A page's relative link, resolved in the repository, as a link between the two files in the site."""
    if re.match(r"^[a-z][a-z0-9+.-]*:|^#|^/", link):
        return link
    target, _, anchor = link.partition("#")
    resolved = posixpath.normpath(posixpath.join(posixpath.dirname(page_repo_path), target))
    if resolved.startswith("../") or not (ROOT / resolved).exists():
        return link  # outside the repository, or broken: left for MkDocs's strict validation to report
    if (ROOT / resolved).is_dir():  # a folder: its README where it has one
        if not (ROOT / resolved / "README.md").exists():
            return link
        resolved = posixpath.join(resolved, "README.md")
    new = posixpath.relpath(_site_path(resolved), posixpath.dirname(_site_path(page_repo_path)) or ".")
    return new + (f"#{anchor}" if anchor else "")


def on_page_markdown(markdown: str, page, config, files) -> str:
    repo_path = Path(page.file.abs_src_path).resolve().relative_to(ROOT).as_posix()

    def sub(match: re.Match) -> str:
        if match.group(1):
            return match.group(1) + _rewrite(match.group(2), repo_path) + match.group(3)
        return match.group(4) + _rewrite(match.group(5), repo_path) + match.group(6)

    out, fenced = [], False
    for line in markdown.split("\n"):
        if line.lstrip().startswith("```"):
            fenced = not fenced
        out.append(line if fenced else LINK.sub(sub, line))
    return "\n".join(out)
