#!/usr/bin/env python3
"""Checks the README and the book under docs/ (standard library only).

- README.md is under 250 lines (the rest lives in the book);
- every relative link in README.md and docs/**/*.md, `[text](path#anchor)`
  or `[text]: path#anchor`, points to a file that exists and, where it has an
  anchor, to a heading of that file that makes that anchor (the slug GitHub
  and mdBook give a heading: lowercase, spaces to '-', punctuation dropped;
  a repeated heading gets -1, -2, ...); a chapter that pulls another file in
  with `{{#include FILE}}` has that file's headings; a chapter links no
  .md file outside docs/src (mdBook would point it at a missing .html);
- every chapter of docs/src/SUMMARY.md exists, and every .md under docs/src
  is a chapter of it;
- no markdown table cell is over 300 characters, and no table row stands
  outside a table (a blank line inside a table ends it there).

Prints each problem as FILE:LINE: what, and exits 1 if there is any.

Usage: python3 scripts/check-docs.py [REPOSITORY_ROOT]
"""

from __future__ import annotations

import re
import sys
import unicodedata
import urllib.parse
from pathlib import Path

README_MAX_LINES = 250
CELL_MAX_CHARS = 300

FENCE = re.compile(r"^ {0,3}(`{3,}|~{3,})")
HEADING = re.compile(r"^ {0,3}(#{1,6})(?:[ \t]+(.*?))?[ \t]*#*[ \t]*$")
EXPLICIT_ID = re.compile(r"\s*\{#([^}\s]+)[^}]*\}\s*$")
INCLUDE = re.compile(r"\{\{#include\s+([^}\s:]+)[^}]*\}\}")
# An inline link or image: [text](target "title"); the text may hold one
# level of brackets (`[`x`](y)`, `[a [b] c](d)`).
INLINE_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^()\s<>]*(?:\([^()\s]*\)[^()\s<>]*)*)>?(?:\s+\"[^\"]*\")?\s*\)")
REFERENCE_DEF = re.compile(r"^ {0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$")
CODE_SPAN = re.compile(r"(`+)(.+?)\1")
DELIMITER_ROW = re.compile(r"^\s*\|?\s*:?-+:?\s*(\|\s*:?-+:?\s*)*\|?\s*$")
SCHEME = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:")


class Problems:
    def __init__(self, root: Path) -> None:
        self.root = root
        self.found: list[str] = []

    def add(self, path: Path, line: int, what: str) -> None:
        try:
            shown = path.relative_to(self.root)
        except ValueError:
            shown = path
        self.found.append(f"{shown}:{line}: {what}")


def prose_lines(text: str) -> list[tuple[int, str]]:
    """The lines outside fenced code blocks, numbered from 1."""
    out = []
    fence: str | None = None
    for number, line in enumerate(text.splitlines(), start=1):
        m = FENCE.match(line)
        if fence is None:
            if m:
                fence = m.group(1)
                continue
            out.append((number, line))
        elif m and m.group(1)[0] == fence[0] and len(m.group(1)) >= len(fence) and not line.strip()[len(m.group(1)):].strip():
            fence = None
    return out


def without_code_spans(line: str) -> str:
    """The line with each code span blanked (links inside code are text)."""
    return CODE_SPAN.sub(lambda m: " " * len(m.group(0)), line)


def heading_text(raw: str) -> str:
    """What a heading shows: its inline markup taken away."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", raw)  # links: their text
    out = []
    last = 0
    # Code spans are kept as they are; emphasis and HTML around them go.
    for m in CODE_SPAN.finditer(text):
        out.append(plain(text[last:m.start()]))
        out.append(m.group(2).strip())
        last = m.end()
    out.append(plain(text[last:]))
    return "".join(out).strip()


def plain(text: str) -> str:
    """Text outside code spans: inline HTML tags and emphasis marks gone
    (`_` marks only at word boundaries, as CommonMark reads them)."""
    text = re.sub(r"<[^>]+>", "", text)
    text = re.sub(r"(\*\*|\*)(?=\S)(.+?)(?<=\S)\1", r"\2", text)
    text = re.sub(r"(?<!\w)(__|_)(?=\S)(.+?)(?<=\S)\1(?!\w)", r"\2", text)
    return text


def slug(text: str) -> str:
    """The anchor GitHub and mdBook make of a heading's text."""
    out = []
    for ch in text.lower():
        if ch == " ":
            out.append("-")
        elif ch in "-_" or unicodedata.category(ch)[0] in "LN":
            out.append(ch)
    return "".join(out)


def anchors(path: Path, seen: frozenset[Path] = frozenset()) -> set[str]:
    """The anchors a file's headings make (with the files it includes)."""
    counts: dict[str, int] = {}
    out: set[str] = set()
    for _, line in heading_lines(path, seen):
        m = HEADING.match(line)
        raw = (m.group(2) or "") if m else ""
        explicit = EXPLICIT_ID.search(raw)
        if explicit:
            out.add(explicit.group(1))
            continue
        base = slug(heading_text(raw))
        n = counts.get(base, 0)
        counts[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def heading_lines(path: Path, seen: frozenset[Path]) -> list[tuple[int, str]]:
    """A file's heading lines, an included file's where it is included."""
    out = []
    for number, line in prose_lines(path.read_text(encoding="utf-8")):
        inc = INCLUDE.search(line)
        if inc:
            target = (path.parent / inc.group(1)).resolve()
            if target.is_file() and target not in seen:
                out.extend(heading_lines(target, seen | {path.resolve()}))
            continue
        if HEADING.match(line):
            out.append((number, line))
    return out


def link_targets(text: str) -> list[tuple[int, str]]:
    """Every link target of a markdown text, with its line."""
    out = []
    for number, line in prose_lines(text):
        ref = REFERENCE_DEF.match(line)
        if ref:
            out.append((number, ref.group(1)))
            continue
        for m in INLINE_LINK.finditer(without_code_spans(line)):
            out.append((number, m.group(1)))
    return out


def check_links(path: Path, problems: Problems, cache: dict[Path, set[str]], book_src: Path) -> None:
    text = path.read_text(encoding="utf-8")
    in_book = book_src in path.resolve().parents
    for number, target in link_targets(text):
        if not target:
            problems.add(path, number, "a link with no target")
            continue
        if SCHEME.match(target) or target.startswith("//"):
            continue  # a web address: not checked here
        where, _, anchor = target.partition("#")
        where = urllib.parse.unquote(where)
        if where.startswith("/"):
            problems.add(path, number, f"{target}: an absolute path (relative links work on GitHub and in the book)")
            continue
        file = (path.parent / where).resolve() if where else path.resolve()
        if not file.exists():
            problems.add(path, number, f"{target}: no such file ({where})")
            continue
        if in_book and file.suffix == ".md" and book_src not in file.parents:
            problems.add(path, number, f"{target}: a page outside the book (mdBook makes the link .html, which the book lacks): name it in code instead")
            continue
        if not anchor:
            continue
        if file.is_dir() or file.suffix != ".md":
            problems.add(path, number, f"{target}: an anchor into {where}, which has no headings")
            continue
        if file not in cache:
            cache[file] = anchors(file)
        anchor = urllib.parse.unquote(anchor)
        if anchor not in cache[file]:
            near = sorted(a for a in cache[file] if anchor[:6] in a)[:3]
            hint = f" (nearest: {', '.join(near)})" if near else ""
            problems.add(path, number, f"{target}: no heading of {file.name} makes #{anchor}{hint}")


def split_row(line: str) -> list[str]:
    """A table row's cells: split at every pipe not escaped (GFM splits at
    pipes inside code spans too)."""
    body = line.strip()
    if body.startswith("|"):
        body = body[1:]
    if body.endswith("|") and not body.endswith("\\|"):
        body = body[:-1]
    return [c.strip() for c in re.split(r"(?<!\\)\|", body)]


def check_tables(path: Path, problems: Problems) -> None:
    lines = prose_lines(path.read_text(encoding="utf-8"))
    in_table = False
    previous = ""
    for i, (number, line) in enumerate(lines):
        is_row = line.lstrip().startswith("|")
        if not in_table and DELIMITER_ROW.match(line) and "|" in line and "|" in previous:
            in_table = True
            prev_number = lines[i - 1][0]
            for k, cell in enumerate(split_row(previous), start=1):
                if len(cell) > CELL_MAX_CHARS:
                    problems.add(path, prev_number, f"table header cell {k} has {len(cell)} characters (at most {CELL_MAX_CHARS})")
        elif in_table:
            if not line.strip() or "|" not in line:
                in_table = False
            else:
                for k, cell in enumerate(split_row(line), start=1):
                    if len(cell) > CELL_MAX_CHARS:
                        problems.add(path, number, f"table cell {k} has {len(cell)} characters (at most {CELL_MAX_CHARS}): {cell[:60]}…")
        elif is_row and not previous.strip():
            next_line = lines[i + 1][1] if i + 1 < len(lines) else ""
            if not DELIMITER_ROW.match(next_line):
                problems.add(path, number, "a table row outside any table (a blank line inside a table, or a missing header)")
        previous = line


def summary_chapters(summary: Path) -> list[tuple[int, str]]:
    return [(n, t) for n, t in link_targets(summary.read_text(encoding="utf-8"))]


def check_summary(src: Path, problems: Problems) -> None:
    summary = src / "SUMMARY.md"
    if not summary.is_file():
        problems.add(summary, 1, "the book has no SUMMARY.md")
        return
    listed = set()
    for number, target in summary_chapters(summary):
        where = urllib.parse.unquote(target.partition("#")[0])
        if not where:
            problems.add(summary, number, "a draft chapter (no file): write it or leave it out")
            continue
        chapter = (src / where).resolve()
        listed.add(chapter)
        if not chapter.is_file():
            problems.add(summary, number, f"{target}: no such chapter")
    for md in sorted(src.rglob("*.md")):
        if md.name != "SUMMARY.md" and md.resolve() not in listed:
            problems.add(md, 1, "a page of docs/src that SUMMARY.md does not list")


def main() -> int:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent).resolve()
    problems = Problems(root)
    readme = root / "README.md"
    lines = readme.read_text(encoding="utf-8").count("\n")
    if lines >= README_MAX_LINES:
        problems.add(readme, lines, f"README.md has {lines} lines (under {README_MAX_LINES}: move the rest into the book, docs/src)")
    docs = root / "docs"
    pages = [readme] + sorted(p for p in docs.rglob("*.md") if "book" not in p.relative_to(docs).parts[:1])
    cache: dict[Path, set[str]] = {}
    book_src = (docs / "src").resolve()
    for page in pages:
        if page.name != "SUMMARY.md":  # its links are the chapters, checked below
            check_links(page, problems, cache, book_src)
        check_tables(page, problems)
    check_summary(docs / "src", problems)
    for p in problems.found:
        print(p)
    if problems.found:
        print(f"{len(problems.found)} problem(s) in the README and the book", file=sys.stderr)
        return 1
    print(f"docs: README.md {lines} lines; {len(pages)} pages, their links, anchors and tables are fine")
    return 0


if __name__ == "__main__":
    sys.exit(main())
