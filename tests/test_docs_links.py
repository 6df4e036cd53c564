"""Every relative link of the README and of docs/ points at a file and heading that exist.

Links are inline ``[text](target)`` / ``![alt](target)`` and reference definitions ``[id]: target``
outside fenced code and inline code spans; ``http(s)``/``mailto`` links are not followed. A target
is resolved from the linking file's folder (``#anchor`` alone means the file itself); an anchor into
a Markdown file must be the GitHub slug of one of its headings (lowercase; letters, digits, ``-``
and ``_`` kept, other punctuation dropped, each space a ``-``; repeats get ``-1``, ``-2``, ...).
Generated run reports under ``docs/results/**/report.md`` are logs and are not checked.
"""

from __future__ import annotations

import os
import re
import unicodedata
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parents[1]
FENCE = re.compile(r"^ {0,3}(```|~~~).*?^ {0,3}\1[^\n]*$", re.M | re.S)
CODE_SPAN = re.compile(r"(`+)(?!`).*?(?<!`)\1(?!`)", re.S)
INLINE = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]*)>?(?:\s+[\"'(][^)]*)?\)")
REFERENCE = re.compile(r"^ {0,3}\[(?!\^)[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$", re.M)
HEADING = re.compile(r"^ {0,3}(#{1,6})[ \t]+(.*?)(?:[ \t]+#+)?[ \t]*$", re.M)
HTML_ID = re.compile(r"<a\s[^>]*?(?:name|id)\s*=\s*[\"']([^\"']+)[\"']", re.I)
EXTERNAL = re.compile(r"^[a-z][a-z0-9+.-]*:", re.I)  # http:, https:, mailto:, ...


@dataclass(frozen=True)
class Link:
    source: str  # "docs/design.md:12"
    target: str  # as written


def doc_files() -> list[Path]:
    files = [ROOT / "README.md"]
    for path in sorted((ROOT / "docs").rglob("*.md")):
        rel = path.relative_to(ROOT).as_posix()
        if not (rel.startswith("docs/results/") and path.name == "report.md"):
            files.append(path)
    return files


def _blank(match: re.Match) -> str:
    """The match replaced by spaces, newlines kept, so that offsets and line numbers stay."""
    return re.sub(r"[^\n]", " ", match.group(0))


def prose(text: str) -> str:
    """``text`` with fenced code blocks and inline code spans blanked out."""
    return CODE_SPAN.sub(_blank, FENCE.sub(_blank, text))


def links(path: Path) -> list[Link]:
    text = prose(path.read_text(encoding="utf-8"))
    rel = path.relative_to(ROOT).as_posix()
    found = []
    for pattern in (INLINE, REFERENCE):
        for m in pattern.finditer(text):
            target = m.group(1)
            if target and not EXTERNAL.match(target):
                found.append(Link(f"{rel}:{text.count(chr(10), 0, m.start()) + 1}", target))
    return found


def _heading_text(raw: str) -> str:
    """The rendered text of a heading: links, emphasis, code marks and HTML tags dropped."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", raw)
    text = re.sub(r"<[^>]+>", "", text)
    text = re.sub(r"(\*+|`+|(?<!\w)_+|_+(?!\w))", "", text)
    return text


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lowercase, punctuation but ``-``/``_`` dropped, spaces ``-``."""
    kept = "".join(
        ch for ch in _heading_text(heading).strip().lower()
        if ch in " -_" or unicodedata.category(ch)[0] in "LMN"
    )  # fmt: skip
    return kept.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every anchor GitHub gives ``path``: one per heading (repeats numbered), plus HTML ids."""
    text = path.read_text(encoding="utf-8")
    seen: dict[str, int] = {}
    out = set(HTML_ID.findall(text))
    for m in HEADING.finditer(FENCE.sub(_blank, text)):
        base = slug(m.group(2))
        count = seen.get(base, 0)
        seen[base] = count + 1
        out.add(base if count == 0 else f"{base}-{count}")
    return out


def problem(source_file: Path, link: Link) -> str | None:
    """Why ``link`` (written in ``source_file``) is broken, or ``None`` if it resolves."""
    target, _, anchor = link.target.partition("#")
    path = (source_file.parent / unquote(target)).resolve() if target else source_file
    if not path.exists():
        return f"{link.source}: {link.target!r}: no file {Path(os.path.relpath(path, ROOT)).as_posix()}"
    if anchor and path.suffix == ".md" and unquote(anchor).lower() not in anchors(path):
        return f"{link.source}: {link.target!r}: no heading with anchor #{anchor} in {path.name}"
    return None


def broken(files: list[Path]) -> list[str]:
    return [p for f in files for link in links(f) if (p := problem(f, link))]


def test_the_docs_have_relative_links():
    assert len([link for f in doc_files() for link in links(f)]) > 20


def test_every_relative_link_resolves():
    problems = broken(doc_files())
    assert not problems, "broken links:\n" + "\n".join(problems)


@pytest.mark.parametrize(
    ("heading", "expected"),
    [
        ("Quickstart", "quickstart"),
        ("What we found (held-out seeds; details and every command in the linked pages)",
         "what-we-found-held-out-seeds-details-and-every-command-in-the-linked-pages"),
        ("`trust-road` vs. fixed α = 5", "trust-road-vs-fixed-α--5"),
        ("The [paper](paper.md)'s **Theorem 1**", "the-papers-theorem-1"),
        ("snake_case and kebab-case", "snake_case-and-kebab-case"),
        ("1. One fixed α per road", "1-one-fixed-α-per-road"),
    ],
)  # fmt: skip
def test_slug_follows_github(heading, expected):
    assert slug(heading) == expected


def test_a_broken_file_or_anchor_is_reported(tmp_path, monkeypatch):
    monkeypatch.setattr(f"{__name__}.ROOT", tmp_path)
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "a.md").write_text(
        "# Title\n\n## Same\n\n## Same\n\n```md\n# Not a heading\n[x](missing-in-code.md)\n```\n",
        encoding="utf-8",
    )
    readme = tmp_path / "README.md"
    readme.write_text(
        "[ok](docs/a.md#title) [ok](docs/a.md#same-1) [ok](#top) `[x](in-span.md)`\n"
        "[web](https://example.org/none.md) ![img](docs/a.md)\n\n# Top\n\n"
        "[gone](docs/b.md)\n[bad](docs/a.md#same-2)\n[bad](docs/a.md#not-a-heading)\n"
        "[ref]: docs/c.md\n",
        encoding="utf-8",
    )
    assert broken([readme, tmp_path / "docs" / "a.md"]) == [
        "README.md:6: 'docs/b.md': no file docs/b.md",
        "README.md:7: 'docs/a.md#same-2': no heading with anchor #same-2 in a.md",
        "README.md:8: 'docs/a.md#not-a-heading': no heading with anchor #not-a-heading in a.md",
        "README.md:9: 'docs/c.md': no file docs/c.md",
    ]
