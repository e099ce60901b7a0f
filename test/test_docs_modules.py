"""The docs that map the code (architecture, optimisation, core) name only modules and names
that exist: a module moved or renamed without its docs fails here."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "robustness_ros"
DOCS = ["docs/architecture.md", "docs/optimization.md", "docs/core.md"]
# core/minrad/run.py, core/minrad/run.MinRadRun.from_request, nodes/minrad_messages.minrad_result, cli/main.py
DOTTED = re.compile(r"(?<![\w/])((?:core|nodes|cli)(?:/\w+)+)(\.py\b|(?:\.\w+)+)?")
BARE = re.compile(r"\b(\w+\.py)\b")


def defines(source: str, name: str) -> bool:
    return re.search(rf"^\s*(?:class|def)\s+{name}\b|^{name}\s*[:=]", source, re.M) is not None


def references(doc: str):
    """(the reference, its path, what follows the path: "py" for a file, else names or "")."""
    for m in DOTTED.finditer(doc):
        yield m.group(0), m.group(1), (m.group(2) or "").lstrip(".")


@pytest.mark.parametrize("doc", DOCS)
def test_every_module_a_doc_names_exists(doc):
    text = (ROOT / doc).read_text()
    missing = []
    for ref, path, names in references(text):
        base = PACKAGE / path
        if base.is_dir() and not names:  # a folder
            continue
        module = base.with_suffix(".py")
        if not module.is_file():
            missing.append(ref)
            continue
        first = names.split(".")[0] if names else ""
        if first and first != "py" and not defines(module.read_text(), first):
            missing.append(ref)
    files = {p.name for p in ROOT.rglob("*.py") if ".venv" not in p.parts and "build" not in p.parts}
    missing += [name for name in BARE.findall(text) if name not in files]
    assert not missing, f"{doc} names what does not exist: {sorted(set(missing))}"


def test_the_check_catches_a_wrong_name():
    refs = list(references("`core/minrad/algorithm.minimal_radius` and `core/minrad/run.MinRadRun`"))
    assert [r[1:] for r in refs] == [("core/minrad/algorithm", "minimal_radius"), ("core/minrad/run", "MinRadRun")]
    assert list(references("`core/optimize.py`")) == [("core/optimize.py", "core/optimize", "py")]
    assert not (PACKAGE / "core/minrad/algorithm.py").exists()
    assert defines((PACKAGE / "core/minrad/run.py").read_text(), "MinRadRun")
