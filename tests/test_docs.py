"""The documentation site (mkdocs.yml, docs/): it builds with `mkdocs build --strict`, its links to
the repository's files work in the site as on GitHub, and its command-line page is the parser's."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _script(name: str):
    from script_loader import load_script

    return load_script(name)


def test_the_cli_page_is_the_parsers_own():
    cli_reference = _script("cli_reference")
    page = (ROOT / "docs" / "cli.md").read_text()
    made_with = re.search(r"with Python (\d+\.\d+)", page.splitlines()[0]).group(1)
    if made_with != f"{sys.version_info[0]}.{sys.version_info[1]}":
        pytest.skip(f"docs/cli.md was generated with Python {made_with}, whose argparse lays help out otherwise")
    assert page == cli_reference.render(), "docs/cli.md is stale: run python scripts/cli_reference.py"
    from sgbench.cli import build_parser

    commands = cli_reference._subcommands(build_parser())
    assert {"evaluate", "leaderboard", "validity", "robustness"} <= set(commands)
    for name in commands:  # every command has its section, every option of `leaderboard` is there
        assert f"\n## sgbench {name}\n" in page
    assert "--html" in page.split("## sgbench leaderboard\n", 1)[1].split("\n## ", 1)[0]


def test_a_docs_link_into_the_repository_is_rewritten_for_the_site_and_a_broken_one_is_not():
    hooks = _script("mkdocs_hooks")
    assert hooks._rewrite("../leaderboard/v2/README.md", "docs/protocols.md") == "leaderboard/v2/README.md"
    assert hooks._rewrite("../leaderboard/v2/README.md#notes", "docs/protocols.md") == "leaderboard/v2/README.md#notes"
    assert hooks._rewrite("../../baselines/dagger.toml", "leaderboard/v2/README.md") == "../../baselines/dagger.toml"
    assert hooks._rewrite("docs/plugins.md", "CONTRIBUTING.md") == "plugins.md"  # a root file's link to a page
    assert hooks._rewrite("encoders.md#add-your-own-graph-encoder", "docs/plugins.md") == "encoders.md#add-your-own-graph-encoder"
    assert hooks._rewrite("../nothing-here.md", "docs/index.md") == "../nothing-here.md"  # left for strict mode
    assert hooks._rewrite("https://example.org/x", "docs/index.md") == "https://example.org/x"
    added = hooks._repo_files()
    assert "leaderboard/v2/README.md" in added and "baselines/dagger.toml" in added
    assert not any("/records/" in p or p.startswith("baselines/checkpoints/") for p in added)


def test_every_page_is_in_the_nav_and_every_example_has_one_text():
    from doc_examples import DOC_FILES, example_block

    nav = (ROOT / "mkdocs.yml").read_text()
    for page in sorted((ROOT / "docs").glob("*.md")):
        assert f": {page.name}\n" in nav, f"docs/{page.name} is not in mkdocs.yml's nav"
    markers = {m for path in DOC_FILES for m in re.findall(r"<!-- example: [\w-]+", path.read_text())}
    assert {"<!-- example: custom-encoder", "<!-- example: python-api", "<!-- example: gym-graph-option"} <= markers
    for marker in markers:  # every file that carries an example carries the same text of it
        text = next(p.read_text() for p in DOC_FILES if marker in p.read_text())
        kind = re.search(re.escape(marker) + r".*?```(\w+)", text, re.S).group(1)
        example_block(marker, kind)


def test_the_site_builds_in_strict_mode(tmp_path):
    pytest.importorskip("mkdocs", reason="MkDocs is a test extra (pip install -e '.[test]')")
    pytest.importorskip("material", reason="MkDocs Material is a test extra (pip install -e '.[test]')")
    site = tmp_path / "site"
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1", DISABLE_MKDOCS_2_WARNING="true")
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    api = (site / "api" / "index.html").read_text()
    assert "EvalConfig" in api and "seed_aware" in api and "plot_board" in api  # mkdocstrings read the docstrings
    protocols = (site / "protocols" / "index.html").read_text()
    assert 'href="../leaderboard/v2/"' in protocols  # the repository's board, inside the site
    assert (site / "leaderboard" / "v2" / "index.html").exists()
    assert (site / "leaderboard" / "v2" / "pole-state-v2-test.png").exists()


def test_the_readme_is_short_and_undated():
    """A newcomer's README: under about 250 lines, the two commands first, nothing dated."""
    import re

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    assert text.split("```bash\n", 1)[1].startswith("make demo") and "make test" in text.split("```", 3)[1]
    assert not re.search(r"\b20\d\d-\d\d-\d\d\b", text), "a date in the README: history goes in CHANGELOG.md"
