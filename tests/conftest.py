import dataclasses
import os
import sys

import pytest

# The slow reference implementations in tests/reference.py are imported by name.
sys.path.insert(0, os.path.dirname(__file__))

from cli_runner import digest  # noqa: E402  (found on the path just added)


@pytest.fixture
def make(tmp_path):
    """Write an input file (text or bytes) and check at the end that nothing changed it."""
    made = {}

    def write(name, content):
        path = tmp_path / name
        path.write_bytes(content.encode("utf-8") if isinstance(content, str) else content)
        made[path] = digest(path)
        return path

    yield write
    for path, recorded in made.items():
        assert digest(path) == recorded, f"{path} was modified"


@pytest.fixture(scope="session")
def tiny_study():
    """refdem paper's study on four 300-particle cylinders labelled as Table 1's samples."""
    import refdem
    from refdem.study import paper

    out = []
    for overlap, row in zip((0.06, 0.1, 0.15, 0.2), paper.TABLE1, strict=True):
        p = refdem.gallery.random_packing(300, seed=5, shape="cylinder", overlap=overlap)
        out.append(dataclasses.replace(p, metadata=dict(p.metadata, porosity=row.porosity)))
    return paper.run_study(out, explicit=False, ablations=False)


@pytest.fixture
def fake_study(monkeypatch, tiny_study):
    """``refdem.study.paper.run_study`` replaced by :func:`tiny_study`; the calls it got."""
    from refdem.study import paper

    calls = []

    def run_study(*args, **kwargs):
        calls.append(1)
        return tiny_study

    monkeypatch.setattr(paper, "run_study", run_study)
    return calls
