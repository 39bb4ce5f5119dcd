"""Imports point one way (docs/architecture.md): checked on every source file."""

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
TRANSPORTS = {"zenoh", "serial", "pymavlink", "mcap", "cv2"}


def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def files(package: str):
    return sorted((REPO / package).rglob("*.py"))


def test_shared_knows_no_service_and_no_simulator():
    for f in files("shared"):
        bad = {m for m in imports_of(f) if m.split(".")[0] in ("services", "sim", "missions")}
        assert not bad, f"{f.relative_to(REPO)} imports {bad}"


def test_services_never_import_each_other_or_the_simulator():
    for f in files("services"):
        own = f.relative_to(REPO / "services").parts[0]
        for m in imports_of(f):
            parts = m.split(".")
            assert parts[0] != "sim", f"{f.relative_to(REPO)} imports {m}"
            if parts[0] == "services" and len(parts) > 1:
                assert parts[1] == own, f"{f.relative_to(REPO)} imports another service: {m}"


def test_sim_never_imports_a_service():
    for f in files("sim"):
        bad = {m for m in imports_of(f) if m.split(".")[0] == "services"}
        assert not bad, f"{f.relative_to(REPO)} imports {bad}"


def test_kinematics_and_messages_import_no_transport():
    for pkg in ("shared/messages", "shared/topics", "shared/kinematics"):
        for f in files(pkg):
            bad = {m for m in imports_of(f) if m.split(".")[0] in TRANSPORTS}
            assert not bad, f"{f.relative_to(REPO)} imports {bad}"
