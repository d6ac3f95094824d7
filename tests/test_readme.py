"""The README's Python example runs as written."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)
    assert blocks, "README has no Python example"
    namespace: dict = {}
    for code in blocks:
        exec(compile(code, str(README), "exec"), namespace)
    assert namespace["mean"].shape == (50, 2)
    assert namespace["cov"].shape == (50, 2, 2)


ROOT = README.parent


def test_workflow_tests_every_push_and_publishes_the_strict_build():
    yaml = pytest.importorskip("yaml")
    flow = yaml.safe_load((ROOT / ".github" / "workflows" / "book.yml").read_text(encoding="utf-8"))
    triggers = flow[True]  # YAML 1.1 reads the key `on` as True
    assert "push" in triggers and "pull_request" in triggers
    test, pages = flow["jobs"]["test"], flow["jobs"]["pages"]
    runs = [step.get("run", "") for step in test["steps"]]
    assert any(r == "make test" or r.startswith("make test REPOSITORY_URL=") for r in runs)
    upload = [s for s in test["steps"] if s.get("uses", "").startswith("actions/upload-pages-artifact")]
    assert upload and upload[0]["with"]["path"] == "_build/html"
    assert "refs/heads/main" in upload[0]["if"] and "refs/heads/main" in pages["if"]
    assert pages["needs"] == "test"
    assert any(s.get("uses", "").startswith("actions/deploy-pages") for s in pages["steps"])


def test_no_repository_address_is_named():
    """Neither the book nor the README links to a repository address."""
    yaml = pytest.importorskip("yaml")
    config = yaml.safe_load((ROOT / "_config.yml").read_text(encoding="utf-8"))
    assert "repository" not in config
    assert not any(config["html"].get(b) for b in
                   ("use_repository_button", "use_edit_page_button", "use_issues_button"))
    text = README.read_text(encoding="utf-8")
    assert "github.com/" not in text
    assert "https://<owner>.github.io/<repository>/" in text
