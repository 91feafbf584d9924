"""docs/model-reference.md is generated from the model dataclasses' docstrings
(scripts/model_reference.py): it is not stale, every field of every class has its entry, and the
answers a first model needs are there (issue 26)."""
from __future__ import annotations

import dataclasses
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import model_reference as ref  # noqa: E402  (scripts/ is not a package)


def test_the_page_is_not_stale():
    assert ref.PAGE.read_text() == ref.render(), "docs/model-reference.md is stale: python scripts/model_reference.py"


def test_the_check_command_says_stale(tmp_path, monkeypatch):
    monkeypatch.setattr(ref, "PAGE", tmp_path / "model-reference.md")
    (tmp_path / "model-reference.md").write_text("old\n")
    assert ref.main(["--check"]) == 1
    assert ref.main([]) == 0 and ref.main(["--check"]) == 0


def test_every_field_of_every_class_is_on_the_page():
    page = ref.PAGE.read_text()
    for _, classes in ref.SECTIONS:
        for cls in classes:
            section = page.split(f"### `{cls.__name__}`", 1)[1].split("\n### ", 1)[0]
            for f in dataclasses.fields(cls):
                assert f"| `{f.name}` |" in section, (cls.__name__, f.name)


def test_a_field_without_an_entry_is_an_error(monkeypatch):
    @dataclasses.dataclass
    class Toy:
        """A toy.

        a: documented, in m."""
        a: float = 1.0
        b: float = 2.0

    monkeypatch.setattr(ref, "SECTIONS", [("toys", [Toy])])
    with pytest.raises(SystemExit, match=r"Toy\.b"):
        ref.render()


def test_entries_reads_the_docstring_conventions():
    doc = """Title.

    x: the first; y, z: the pair.  p / q: the slash.
    r: runs over
        two lines.  None: not an entry."""
    e = ref.entries(doc)
    assert e["x"] == "the first" and e["y"] == e["z"] == "the pair." and e["p"] == e["q"] == "the slash."
    assert e["r"] == "runs over two lines. None: not an entry."
    assert "None" not in e


@pytest.mark.parametrize("field, words", [
    ("alpha", "[1]: the sliding variable is the error itself"),   # SlidingModeAux, rho = 1
    ("sharpness", "the slope of neuron j's sigmoid"),
    ("bias", "the neuron's centre"),
    ("nu", "it does not interact with T"),
    ("cpr", "the edges, not the lines"),
    ("io", "for state feedback the state names, every state wired to a sensor"),
])
def test_the_page_answers_the_first_model_questions(field, words):
    rows = [line for line in ref.PAGE.read_text().splitlines() if line.startswith(f"| `{field}` |")]
    assert any(words in row for row in rows), (field, rows)


def test_the_script_runs(tmp_path):
    p = subprocess.run([sys.executable, str(ROOT / "scripts" / "model_reference.py"), "--check"], cwd=tmp_path,
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
