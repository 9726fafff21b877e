"""The package layers: a lower layer never imports a higher one, and firmware_sim never imports controller.

Ranks follow one tick (see controller/*/__init__.py): formats -> config -> model -> motion -> fit (and
teleop) -> transmission -> play -> calibration | rehab | live | hands | physics -> clinic -> commands -> cli.
``bus`` stands apart: it may use config, formats and errors, and only play and above may use it.
The controller reaches firmware_sim only through FIRMWARE_SIM_DOORS: the built-in emulator's starter
and the physics home's MJCF module (docs/architecture.md, "The boundary with firmware_sim").
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Modules at the top of controller/ that every layer may use.
BASE = {"errors", "names", "extras", "__init__", "__version__"}
RANK = {
    "formats": 1,
    "config": 2,
    "model": 3,
    "motion": 4,
    "fit": 5,
    "teleop": 5,
    "transmission": 5,
    "bus": 5,
    "play": 6,
    "calibration": 7,
    "rehab": 7,
    "live": 7,
    "hands": 7,
    "physics": 7,
    "clinic": 8,
    "commands": 9,
    "cli": 10,
    "__main__": 11,
}
# Pairs of the same rank that may still not import each other.
APART = {("transmission", "fit"), ("fit", "transmission"), ("bus", "fit"), ("bus", "transmission"),
         ("fit", "bus"), ("transmission", "bus"), ("bus", "model"), ("bus", "motion"),
         ("calibration", "rehab"), ("rehab", "calibration"),
         ("live", "rehab"), ("rehab", "live"), ("live", "calibration"), ("calibration", "live"),
         ("teleop", "fit"), ("fit", "teleop"), ("teleop", "transmission"), ("transmission", "teleop"),
         ("teleop", "bus"), ("bus", "teleop"),
         # the clinic drives the hand only through the rehab runner (and play below it)
         ("clinic", "live"), ("clinic", "calibration"), ("clinic", "hands"),
         # physics draws and exports a hand; the drivers of a hand show it through commands' wiring
         *{(a, b) for a in ("physics",) for b in ("calibration", "rehab", "live", "hands")},
         *{(b, a) for a in ("physics",) for b in ("calibration", "rehab", "live", "hands")}}
# The only controller modules that may import firmware_sim, and which of its modules each may use.
FIRMWARE_SIM_DOORS = {
    "controller/play/target.py": {"firmware_sim", "firmware_sim.emulator", "firmware_sim.yamlfile"},
    "controller/physics/mjcf.py": {"firmware_sim.mjcf", "firmware_sim.hand"},
}


def _layer(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "controller" or len(parts) < 2:
        return None
    return parts[1]


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == "controller":
                found += [(node.lineno, f"controller.{alias.name}") for alias in node.names]
            else:
                found.append((node.lineno, node.module))
    return found


def _sources(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


def violations() -> list[str]:
    bad: list[str] = []
    for path in _sources("controller"):
        rel = path.relative_to(ROOT / "controller")
        own = rel.parts[0].removesuffix(".py")
        if own in BASE:
            continue
        for line, module in _imports(path):
            if module.split(".")[0] == "firmware_sim":
                door = FIRMWARE_SIM_DOORS.get(f"controller/{rel.as_posix()}", set())
                if module not in door:
                    bad.append(f"controller/{rel}:{line}: imports {module}; only {sorted(FIRMWARE_SIM_DOORS)} "
                               f"may import firmware_sim (docs/architecture.md)")
                continue
            other = _layer(module)
            if other is None or other in BASE or other == own:
                continue
            if other not in RANK:
                bad.append(f"controller/{rel}:{line}: imports {module}, a package with no rank")
            elif RANK[other] > RANK[own] or (own, other) in APART:
                bad.append(f"controller/{rel}:{line}: {own} imports {module} ({other} is not below it)")
    for path in _sources("firmware_sim"):
        for line, module in _imports(path):
            if module.split(".")[0] == "controller":
                bad.append(f"{path.relative_to(ROOT)}:{line}: firmware_sim imports {module}")
    return bad


def test_no_layer_imports_a_higher_one() -> None:
    assert violations() == []


def test_every_package_is_ranked_and_says_what_it_owns() -> None:
    for child in sorted((ROOT / "controller").iterdir()):
        if child.is_dir() and (child / "__init__.py").exists():
            assert child.name in RANK, f"{child.name}: add it to RANK"
            doc = ast.get_docstring(ast.parse((child / "__init__.py").read_text()))
            assert doc, f"controller/{child.name}/__init__.py: say what it owns and what it may import"


def test_at_most_eight_modules_on_top() -> None:
    top = [p.name for p in (ROOT / "controller").glob("*.py")]
    assert len(top) <= 8, top


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("from controller.play.loop import RealtimeLoop\n", "model imports controller.play.loop"),
        ("from controller import commands\n", "model imports controller.commands"),
        ("from firmware_sim.mjcf import build_mjcf\n", "imports firmware_sim.mjcf; only"),
    ],
)
def test_the_check_catches_an_upward_import(tmp_path: Path, source: str, expected: str,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    fake = tmp_path / "controller" / "model"
    fake.mkdir(parents=True)
    (fake / "bad.py").write_text(source)
    monkeypatch.setattr(__import__(__name__, fromlist=["ROOT"]), "ROOT", tmp_path)
    (tmp_path / "firmware_sim").mkdir()
    assert any(expected in line for line in violations())


def test_only_the_named_doors_import_firmware_sim() -> None:
    """Every door is used (else it is no longer a door: drop it) and nothing else imports firmware_sim."""
    users = {f"controller/{p.relative_to(ROOT / 'controller').as_posix()}" for p in _sources("controller")
             if any(m.split(".")[0] == "firmware_sim" for _, m in _imports(p))}
    assert users == set(FIRMWARE_SIM_DOORS)
