"""The package stays light and pure; the docs' code runs."""

import re
import subprocess
import sys
from pathlib import Path

DOC = Path(__file__).resolve().parents[2] / "docs" / "kinematics.md"


def test_import_is_light_and_has_no_transport():
    code = (
        "import sys, shared.kinematics as k\n"
        "heavy = [m for m in ('scipy', 'matplotlib', 'zenoh', 'serial', 'pymavlink', 'cv2') if m in sys.modules]\n"
        "print(heavy)\n"
        "assert not heavy, heavy\n"
        "assert {'ArmGeometry', 'forward', 'inverse', 'UnreachableError'} <= set(k.__all__)\n"
        "assert issubclass(k.UnreachableError, ValueError)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_doc_snippets_run():
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    assert len(blocks) >= 3
    namespace: dict = {}
    for block in blocks:  # one namespace: later blocks may use earlier names
        exec(compile(block, str(DOC), "exec"), namespace)
