"""The package layout: one subpackage per stage, and what each may import.

Read from the source (every ``import`` and ``from ... import`` of every module, at any
depth, function-level imports included), not from what happens to be loaded.
"""

import ast
from pathlib import Path

import pytest

import cavebank

ROOT = Path(cavebank.__file__).parent
STAGES = ("scene", "forward", "readings", "world", "inverse", "classify", "calibrate", "match",
          "identify", "report", "live")
# the stages each stage may import (the shared top-level modules are open to all)
MAY_IMPORT = {
    "scene": set(),
    "forward": {"scene"},
    "readings": {"scene"},
    "world": {"scene", "readings"},
    # what reads readings never reads the world that may have made them
    "inverse": {"scene", "readings"},
    "classify": {"scene", "readings", "inverse"},
    "calibrate": {"scene", "forward", "readings", "inverse", "classify"},
    "match": {"scene", "forward", "readings", "inverse", "classify"},
    "identify": {"scene", "forward", "readings", "inverse", "classify", "match"},
    "report": set(STAGES) - {"report", "live"},
    # the live path runs the stages; it never reads the synthetic world
    "live": {"scene", "forward", "readings", "inverse", "classify", "match", "identify"},
}
SHARED = {p.stem for p in ROOT.glob("*.py")} - {"__init__", "cli"}


def imports(path: Path) -> set[str]:
    """The cavebank modules a file imports (dotted, below ``cavebank``)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("cavebank.")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0 \
                and node.module.startswith("cavebank"):
            if node.module == "cavebank":
                out |= {f"cavebank.{a.name}" for a in node.names}
            else:
                out.add(node.module)
    return {m.removeprefix("cavebank.") for m in out}


def stage_of(module: str) -> str | None:
    head = module.split(".")[0]
    return head if head in STAGES else None


@pytest.mark.parametrize("stage", STAGES)
def test_a_stage_imports_only_the_stages_below_it(stage):
    bad = []
    for f in sorted((ROOT / stage).glob("*.py")):
        for m in imports(f):
            other = stage_of(m)
            if other is not None and other != stage and other not in MAY_IMPORT[stage]:
                bad.append(f"{f.relative_to(ROOT)} imports cavebank.{m}")
    assert not bad, "\n".join(bad)


def test_forward_and_inverse_never_import_each_other():
    for a, b in (("forward", "inverse"), ("inverse", "forward")):
        for f in (ROOT / a).glob("*.py"):
            assert not {m for m in imports(f) if stage_of(m) == b}, f"{f} imports {b}"


def test_shared_modules_import_no_stage():
    for name in SHARED:
        used = {m for m in imports(ROOT / f"{name}.py") if stage_of(m)}
        assert not used, f"cavebank/{name}.py imports {sorted(used)}"


def test_every_stage_says_what_it_owns_and_may_import():
    for stage in STAGES:
        doc = ast.get_docstring(ast.parse((ROOT / stage / "__init__.py").read_text()))
        assert doc and "import" in doc.lower(), f"cavebank/{stage} has no docstring of its imports"


def test_tests_mirror_the_tree():
    tests = Path(__file__).parent
    for stage in STAGES:
        mods = {f.stem for f in (ROOT / stage).glob("*.py")} - {"__init__"}
        mirrored = {f.stem.removeprefix("test_") for f in (tests / stage).glob("test_*.py")}
        assert mirrored <= mods, f"tests/{stage} tests modules that are not in cavebank/{stage}"
    flat = {f.stem for f in tests.glob("test_*.py")}
    whole = {"cli", "readme", "layout", "golden", "requirements"}
    assert flat <= {f"test_{m}" for m in SHARED | whole}, flat


def test_the_public_api_is_importable_from_cavebank_and_documented():
    doc = (Path(__file__).parents[1] / "docs" / "api.md").read_text()
    for name in cavebank.__all__:
        obj = getattr(cavebank, name)
        assert obj.__module__ == cavebank._API[name], name
        assert f"`{name}" in doc, f"docs/api.md does not document {name}"
    assert set(cavebank.__all__) <= set(dir(cavebank))
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        cavebank.nonexistent  # noqa: B018


def test_the_report_reads_saved_models_through_the_models_folder():
    """Table 1 and phi(E)'s classes are read from the models folder's store module
    (cavebank.classify.models), never by importing training."""
    for f in (ROOT / "report").glob("table*.py"):
        assert "classify.training" not in imports(f), f"{f} imports cavebank.classify.training"
