"""The user docs' code examples, wherever they are: README.md and the site's pages (docs/*.md).

An example is the first fenced block of a language after its marker (e.g. ``<!-- example:
custom-encoder``); every file that holds the marker must hold the same block, so the copy that a
test runs is the one every reader sees."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC_FILES = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))


def example_blocks(marker: str, lang: str = "python") -> dict[str, str]:
    """{file name: block} of every doc file that holds ``marker``."""
    found = {}
    for path in DOC_FILES:
        text = path.read_text()
        if marker in text:
            match = re.search(re.escape(marker) + r".*?```" + lang + r"\n(.*?)```", text, re.S)
            assert match, f"{path.relative_to(ROOT)} has {marker!r} but no {lang} block after it"
            found[str(path.relative_to(ROOT))] = match.group(1)
    return found


def example_block(marker: str, lang: str = "python") -> str:
    """The block after ``marker``: the same in every doc file that has it, and in one at least."""
    found = example_blocks(marker, lang)
    assert found, f"no doc file (README.md, docs/*.md) has a {lang} block after {marker!r}"
    first = next(iter(found.values()))
    differ = [name for name, block in found.items() if block != first]
    assert not differ, f"the example after {marker!r} differs between {', '.join(found)}: keep one text"
    return first
