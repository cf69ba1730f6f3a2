"""docs/conventions.md lists every field kind (issue 17: docs that stand alone)."""

from __future__ import annotations

import re
from pathlib import Path

from fieldassembly.assembly.planning.kinds import FieldKind

CONVENTIONS = Path(__file__).resolve().parents[1] / "docs" / "conventions.md"


def test_the_field_kind_table_lists_every_registered_label():
    text = CONVENTIONS.read_text(encoding="utf-8")
    section = text[text.index("### Field kinds"):text.index("## API convention")]
    documented = set(re.findall(r"^\| `([^`]+)` \|", section, flags=re.M))
    registered = {label for label in FieldKind._registry if not label.endswith("(test)")}
    assert registered <= documented, f"kinds missing from docs/conventions.md: {sorted(registered - documented)}"
    assert documented <= registered, f"docs/conventions.md lists unknown kinds: {sorted(documented - registered)}"


def test_the_code_cites_docs_inside_the_repository():
    # every outside reference the code made (the team's notes on the paper, the contact measurements) is in docs/
    root = CONVENTIONS.parents[1]
    cited = set()
    for path in (root / "src" / "fieldassembly").rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        cited |= set(re.findall(r"docs/([a-z_]+\.md)", text))
        assert "NOTES.md" not in text and "shared/reference" not in text, path
    assert {"notes.md", "contact.md", "conventions.md"} <= cited
    missing = sorted(name for name in cited if not (root / "docs" / name).is_file())
    assert not missing, f"the code cites docs that do not exist: {missing}"


def test_the_sections_the_code_cites_exist():
    root = CONVENTIONS.parents[1]
    cites = set()
    for path in list((root / "src" / "fieldassembly").rglob("*.py")) + list((root / "tests").glob("*.py")):
        cites |= set(re.findall(r'docs/([a-z_]+\.md),? "([^"]+)"', path.read_text(encoding="utf-8")))
    assert cites, "expected citations of docs sections"
    for name, section in sorted(cites):
        headings = re.findall(r"^#+ (.+)$", (root / "docs" / name).read_text(encoding="utf-8"), flags=re.M)
        section = " ".join(section.split())
        assert any(h.startswith(section) for h in headings), f"docs/{name} has no section {section!r}"
