"""The repository explains itself: every reference to a repo file or section resolves,
and nothing points outside the repository.

Scanned: abgs_ros/, README.md, docs/, test/, launch/ and config/ (code, comments,
docstrings, prose). A reference is

* a document and its sections: ``docs/model.md section 8``, ``docs/design.md
  sections 3-6`` (each number must be a heading of that file: ``## 8. ...``,
  ``### 7.9 ...``), ``docs/design.md#2-topic-contract-contract`` (a GitHub anchor of a
  heading), ``README.md "Bringing your own controller"`` (a heading's text);
* a bare ``section N`` inside a document that numbers its headings (docs/design.md,
  docs/model.md): a section of that document;
* a path in prose: ``abgs_ros/sim/schedule.py``, ``config/vehicle.yaml``,
  ``test/test_tyre.py``, ``docs/figures/`` (a glob such as ``config/*.yaml`` must match
  something), or a package path such as ``sim/schedule.py`` or ``ros/nodes/plant_node.py``
  (under abgs_ros/);
* a markdown link ``[text](model.md#anchor)`` in a .md file, relative to that file.

Each one that does not resolve fails the test, named with its file and line.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: what is scanned: directories (recursively) and single files, relative to the root
SCANNED = ("abgs_ros", "docs", "test", "launch", "config", "README.md")
TEXT_SUFFIXES = {".py", ".md", ".yaml", ".yml", ".txt", ".cfg", ".xml"}

# "docs/model.md" or "README.md": a markdown file of the repository
_DOC = r"(?P<doc>(?:docs/[\w./-]+|README)\.md)"
_NUMBER = r"\d+(?:\.\d+)*"
# "section 8", "sections 3-6", "sections 7.9 and 8.1", "sections 2, 4 and 5"; the
# separator from the file may wrap onto a comment line ("# section 8")
_SECTIONS = rf"(?P<sections>[Ss]ections?\s+{_NUMBER}(?:\s*(?:-|–|,|and|to)\s*{_NUMBER})*)"
SECTION_REF = re.compile(rf"{_DOC}`?\s+(?:#\s*)?(?:,\s*)?{_SECTIONS}")
ANCHOR_REF = re.compile(rf"{_DOC}#(?P<anchor>[\w-]+)")
HEADING_REF = re.compile(rf"{_DOC}`?,?\s+\"(?P<heading>[^\"\n]+)\"")
BARE_SECTIONS = re.compile(_SECTIONS)
# a path in prose: not part of a longer path, a URL, a module name or a variable
_BEFORE = r"(?<![\w./$~@{-])"
REPO_PATH = re.compile(
    _BEFORE + r"(?P<path>(?:abgs_ros|config|docs|test|launch)(?:/[\w.*-]*[\w*])+/?)"
)
PACKAGE_PATH = re.compile(
    _BEFORE + r"(?P<path>(?:model|control|sim|ros|io|nodes|transport|tools)"
    r"(?:/[\w-]+)*/[\w-]+\.py)\b"
)
PACKAGE_DIRS = ("abgs_ros", "abgs_ros/ros")  # where a package path may start
MD_LINK = re.compile(r"\[[^\]\n]*\]\((?P<target>[^)\s]+)\)")
FENCE = re.compile(r"^\s*(```|~~~)")
HEADING = re.compile(r"^(#{1,6})\s+(?P<text>.+?)\s*#*\s*$")
HEADING_NUMBER = re.compile(rf"^(?P<number>{_NUMBER})\.?\s")
# the grep: nothing may point at files outside the repository
OUTSIDE = re.compile(r"\.\./shared|(?:^|[^/\w]|_)(?:DESIGN|MODEL)\.md", re.MULTILINE)


def scanned_files(root: Path) -> list[Path]:
    files = []
    for name in SCANNED:
        path = root / name
        if path.is_file():
            files.append(path)
        elif path.is_dir():
            files.extend(
                p
                for p in sorted(path.rglob("*"))
                if p.is_file() and p.suffix in TEXT_SUFFIXES and "__pycache__" not in p.parts
            )
    return files


def _plain(text: str) -> str:
    """A heading's text without markdown: `code`, *emphasis*, [links](x)."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)
    return re.sub(r"[`*_]", "", text).strip()


def github_anchor(text: str) -> str:
    """The anchor GitHub gives a heading: lower case, punctuation dropped, spaces to '-'."""
    text = _plain(text).lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


class Document:
    """The headings of one markdown file: their texts, anchors and section numbers."""

    def __init__(self, path: Path):
        self.texts: list[str] = []
        self.anchors: set[str] = set()
        self.numbers: list[str] = []
        fenced = False
        seen: dict[str, int] = {}
        for line in path.read_text(encoding="utf-8").splitlines():
            if FENCE.match(line):
                fenced = not fenced
                continue
            match = None if fenced else HEADING.match(line)
            if match is None:
                continue
            text = _plain(match["text"])
            self.texts.append(text)
            anchor = github_anchor(text)
            count = seen.get(anchor, 0)
            seen[anchor] = count + 1
            self.anchors.add(anchor if count == 0 else f"{anchor}-{count}")
            number = HEADING_NUMBER.match(text)
            if number:
                self.numbers.append(number["number"])

    def has_heading(self, wanted: str) -> bool:
        wanted = _plain(wanted).casefold()
        for text in self.texts:
            bare = HEADING_NUMBER.sub("", text).strip()
            if wanted in (text.casefold(), bare.casefold()):
                return True
        return False


def section_numbers(phrase: str) -> list[str]:
    """The section numbers a phrase names; an integer range "3-6" names 3, 4, 5 and 6."""
    body = re.sub(r"^[Ss]ections?\s+", "", phrase)
    numbers: list[str] = []
    parts = re.split(r"\s*(,|and|to|-|–)\s*", body)
    previous = None
    range_next = False
    for part in parts:
        if part in (",", "and"):
            range_next = False
        elif part in ("-", "–", "to"):
            range_next = True
        elif part:
            if range_next and previous is not None and previous.isdigit() and part.isdigit():
                numbers.extend(str(n) for n in range(int(previous) + 1, int(part) + 1))
            else:
                numbers.append(part)
            previous = part
            range_next = False
    return numbers


def _line(text: str, offset: int) -> int:
    return text.count("\n", 0, offset) + 1


def broken_references(root: Path = ROOT) -> list[str]:
    """Every reference in the scanned files that does not resolve, as 'file:line: why'."""
    problems: list[str] = []
    documents: dict[Path, Document | None] = {}

    def document(path: Path) -> Document | None:
        if path not in documents:
            documents[path] = Document(path) if path.is_file() else None
        return documents[path]

    for path in scanned_files(root):
        text = path.read_text(encoding="utf-8", errors="replace")
        where = path.relative_to(root)

        def fail(offset: int, why: str) -> None:
            problems.append(f"{where}:{_line(text, offset)}: {why}")

        claimed: list[tuple[int, int]] = []  # spans of "section N" already tied to a file
        for match in SECTION_REF.finditer(text):
            doc = document(root / match["doc"])
            claimed.append(match.span("sections"))
            if doc is None:
                fail(match.start(), f"{match['doc']} does not exist")
                continue
            for number in section_numbers(match["sections"]):
                if number not in doc.numbers:
                    fail(
                        match.start(),
                        f"{match['doc']} has no section {number} "
                        f"(its sections: {', '.join(doc.numbers) or 'none'})",
                    )
        for match in ANCHOR_REF.finditer(text):
            doc = document(root / match["doc"])
            if doc is None:
                fail(match.start(), f"{match['doc']} does not exist")
            elif match["anchor"] not in doc.anchors:
                fail(match.start(), f"{match['doc']} has no heading with anchor #{match['anchor']}")
        for match in HEADING_REF.finditer(text):
            doc = document(root / match["doc"])
            if doc is None:
                fail(match.start(), f"{match['doc']} does not exist")
            elif not doc.has_heading(match["heading"]):
                fail(match.start(), f'{match["doc"]} has no heading "{match["heading"]}"')
        if path.suffix == ".md":
            own = document(path)
            if own is not None and own.numbers:  # a numbered document: its bare "section N"
                for match in BARE_SECTIONS.finditer(text):
                    if any(a <= match.start() < b for a, b in claimed):
                        continue
                    if re.search(r"paper's\s+$", text[max(0, match.start() - 12) : match.start()]):
                        continue
                    for number in section_numbers(match["sections"]):
                        if number not in own.numbers:
                            fail(match.start(), f"no section {number} in this document")
            for match in MD_LINK.finditer(text):
                target = match["target"]
                if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, mailto: ...
                    continue
                file_part, _, anchor = target.partition("#")
                linked = (path.parent / file_part) if file_part else path
                if not linked.exists():
                    fail(match.start(), f"link to {target}: no such file")
                elif anchor and linked.suffix == ".md" and anchor not in document(linked).anchors:
                    fail(match.start(), f"link to {target}: no heading with that anchor")
        for match in REPO_PATH.finditer(text):
            name = match["path"].rstrip("/")
            if "*" in name:
                if not list(root.glob(name)):
                    fail(match.start(), f"{name} matches no file")
            elif not (root / name).exists():
                fail(match.start(), f"{name} does not exist")
        for match in PACKAGE_PATH.finditer(text):
            name = match["path"]
            if not any((root / base / name).exists() for base in PACKAGE_DIRS):
                fail(match.start(), f"{name} does not exist under {' or '.join(PACKAGE_DIRS)}/")
    return problems


def outside_references(root: Path = ROOT) -> list[str]:
    """Lines that point at documents outside the repository (the issue's grep)."""
    found: dict[str, None] = {}
    for path in scanned_files(root):
        text = path.read_text(encoding="utf-8", errors="replace")
        for match in OUTSIDE.finditer(text):
            line = _line(text, match.start() + (1 if text[match.start()] == "\n" else 0))
            found[f"{path.relative_to(root)}:{line}: {text.splitlines()[line - 1].strip()}"] = None
    return list(found)


# ------------------------------------------------------------------------ tests
def test_every_reference_resolves():
    problems = broken_references()
    assert not problems, "references to files or sections that do not exist:\n" + "\n".join(
        problems
    )


def test_nothing_points_outside_the_repository():
    found = outside_references()
    assert not found, "references to documents outside the repository:\n" + "\n".join(found)


def test_design_and_model_number_their_sections_once():
    for name in ("docs/design.md", "docs/model.md"):
        numbers = Document(ROOT / name).numbers
        top = [n for n in numbers if "." not in n]
        assert top == [str(i) for i in range(1, len(top) + 1)], (name, top)
        assert len(numbers) == len(set(numbers)), (name, numbers)


def test_the_scanner_finds_broken_references(tmp_path):
    """A tree with one good and several broken references of every kind."""
    doc = "docs/" + "guide.md"  # written in pieces, so that this file's own scan skips them
    (tmp_path / "docs").mkdir()
    (tmp_path / "abgs_ros" / "sim").mkdir(parents=True)
    (tmp_path / "abgs_ros" / "sim" / "schedule.py").write_text("")
    (tmp_path / doc).write_text(
        "# Guide\n\n## 1. First\n\n### 1.1 Detail\n\n## 2. Second\n\n"
        "See section 2 and " + "section" + " 3.\n\n"
        "[ok](guide.md#2-second) [bad](guide.md#" + "nope) [gone](" + "gone.md)\n"
    )
    code = "\n".join(
        [
            f"# {doc} section 2, {doc} sections 1-2 and {doc} section 1.1 resolve",
            f"# {doc} " + "section 4 does not",
            f"# {doc}#" + "1-first resolves, " + f"{doc}#" + "third does not",
            f'# {doc} "Second" resolves, {doc} "' + 'Fourth" does not',
            "# "
            + "abgs_ros/sim/schedule.py and "
            + "sim/schedule.py resolve; "
            + "abgs_ros/sim/"
            + "engine.py, "
            + "control/"
            + "slip.py, "
            + "docs/"
            + "missing.md and "
            + "config/"
            + "*.yaml do not",
            "# also " + "../" + "shared/X and " + "MO" + "DEL.md",
        ]
    )
    (tmp_path / "abgs_ros" / "mod.py").write_text(code + "\n")
    problems = broken_references(tmp_path)
    text = "\n".join(problems)
    for expected in (
        "has no section 4",
        "has no heading with anchor #third",
        'has no heading "Fourth"',
        "abgs_ros/sim/engine.py does not exist",
        "control/slip.py does not exist",
        "docs/" + "missing.md does not exist",
        "config/" + "*.yaml matches no file",
        "no section 3 in this document",
        "link to guide.md#nope",
        "link to gone.md",
    ):
        assert expected in text, (expected, problems)
    assert len(problems) == 10, problems
    outside = outside_references(tmp_path)
    assert len(outside) == 1 and outside[0].startswith("abgs_ros/" + "mod.py:6:"), outside


def test_section_ranges():
    assert section_numbers("sections 3-6") == ["3", "4", "5", "6"]
    assert section_numbers("sections 7.9 and 8.1") == ["7.9", "8.1"]
    assert section_numbers("section 8") == ["8"]
    assert section_numbers("sections 2, 4 and 5") == ["2", "4", "5"]
