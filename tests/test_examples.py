"""Every worked example in docs/examples runs and matches its independent expectation."""

import pathlib
import runpy

import matplotlib
import pytest
from numpy.testing import assert_allclose

matplotlib.use("Agg")

EXAMPLES = sorted((pathlib.Path(__file__).parents[1] / "docs" / "examples").glob("*.py"))


def test_there_are_examples():
    assert EXAMPLES


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example(path):
    import matplotlib.pyplot as plt

    namespace = runpy.run_path(str(path))
    assert_allclose(namespace["result"], namespace["expected"], rtol=namespace["RTOL"])
    figure = namespace["visualize"]()
    assert figure.axes
    plt.close(figure)
