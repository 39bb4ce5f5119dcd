"""Where the page test's browser comes from: a machine without Chromium skips the page test with
how to install it; under CI the missing browser fails the run. The rule as a pure function, and
the real fixture in a pytest run whose PATH has no Chromium."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.teleop.conftest import NoBrowser, browser_or_reason

ROOT = Path(__file__).resolve().parents[2]


def nowhere(name: str) -> None:
    return None


def test_a_browser_on_path_is_used_with_or_without_ci():
    which = {"chromium": "/usr/bin/chromium"}.get
    assert browser_or_reason({}, which) == "/usr/bin/chromium"
    assert browser_or_reason({"CI": "true"}, which) == "/usr/bin/chromium"


@pytest.mark.parametrize("env", [{}, {"CI": ""}, {"CI": "false"}, {"CI": "0"}, {"CI": "No"}])
def test_without_a_browser_outside_ci_the_page_test_skips_saying_how_to_install_it(env):
    found = browser_or_reason(env, nowhere)
    assert isinstance(found, NoBrowser) and not found.fatal
    assert "apt-get install chromium" in found.reason


@pytest.mark.parametrize("value", ["true", "1", "yes", "True"])
def test_without_a_browser_under_ci_the_run_fails(value):
    found = browser_or_reason({"CI": value}, nowhere)
    assert isinstance(found, NoBrowser) and found.fatal
    assert f"CI={value}" in found.reason and "apt-get install chromium" in found.reason


PAGE_TEST = """
from tests.teleop.conftest import chromium

def test_page(chromium):
    pass
"""


@pytest.mark.parametrize("ci", [None, "true"])
def test_the_fixture_on_a_machine_without_chromium(tmp_path, ci):
    (tmp_path / "test_page.py").write_text(PAGE_TEST)
    (tmp_path / "bin").mkdir()
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    env |= {"PATH": str(tmp_path / "bin"), "PYTHONPATH": str(ROOT)}
    if ci is not None:
        env["CI"] = ci
    run = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", "test_page.py"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    out = run.stdout + run.stderr
    if ci is None:
        assert run.returncode == 0, out
        assert "1 skipped" in out and "needs Chromium: apt-get install chromium" in out, out
    else:
        assert run.returncode == 1, out
        assert "1 error" in out and "CI=true but no Chromium on PATH" in out, out
