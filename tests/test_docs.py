"""The repository stands alone: every design citation resolves to a heading of docs/design.md."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DESIGN = ROOT / "docs" / "design.md"
#: "docs/design.md §1.2", "design.md §1.3–1.4", "§2.1, §2.3" after such a citation
CITATION = re.compile(r"design\.md (§\d+(?:\.\d+)*(?:–\d+(?:\.\d+)*)?(?:,? §\d+(?:\.\d+)*)*)")
SECTION = re.compile(r"§(\d+(?:\.\d+)*)(?:–(\d+(?:\.\d+)*))?")


def sources():
    for pattern in ("*.py", "*.md", "*.toml"):
        for path in ROOT.rglob(pattern):
            parts = path.relative_to(ROOT).parts
            if not any(p.startswith(".") or p in ("build", "dist") or p.endswith(".egg-info") for p in parts):
                yield path


def sections() -> set[str]:
    heads = re.findall(r"^#{2,4} (\d+(?:\.\d+)*)\.? ", DESIGN.read_text(encoding="utf-8"), flags=re.M)
    return set(heads)


def cited(text: str) -> list[str]:
    out = []
    for m in CITATION.finditer(text):
        for s in SECTION.finditer(m.group(1)):
            out += [x for x in s.groups() if x]
    return out


def test_design_has_numbered_sections():
    assert {"1.1", "1.2", "1.3", "1.4", "1.5", "2.1", "2.2", "2.3", "2.4", "2.5"} <= sections()


def test_every_design_citation_resolves():
    heads, seen, bad = sections(), 0, []
    for path in sources():
        text = path.read_text(encoding="utf-8")
        for number in cited(text):
            seen += 1
            if number not in heads:
                bad.append(f"{path.relative_to(ROOT)}: §{number}")
    assert seen > 30 and not bad, bad


def test_design_md_cites_its_own_sections_that_exist():
    text = DESIGN.read_text(encoding="utf-8")
    refs = [x for s in SECTION.finditer(text) for x in s.groups() if x]
    assert refs and set(refs) <= sections(), set(refs) - sections()


def test_no_citation_of_a_file_outside_the_repository():
    for path in sources():
        if path.name == "test_docs.py":
            continue
        text = path.read_text(encoding="utf-8")
        assert "DESIGN" not in text, f"{path.relative_to(ROOT)} cites DESIGN, which is not in the repository"
        assert "../shared" not in text, path
