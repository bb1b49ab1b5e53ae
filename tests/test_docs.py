"""The documentation stays current: docs/scenes.md is generated from the scene schema, and
README.md stays short and names every page of docs/."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_scene_docs_are_generated_from_the_schema():
    r = subprocess.run([sys.executable, "scripts/scene_docs.py", "--check"], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_readme_is_short_and_names_every_doc():
    readme = (ROOT / "README.md").read_text()
    assert len(readme) <= 10_500, f"README.md has {len(readme)} characters"
    missing = [p.name for p in sorted((ROOT / "docs").glob("*.md"))
               if f"docs/{p.name}" not in readme]
    assert not missing, f"README.md does not name {missing}"
