"""Cells on Ray with a controller object of one's own: rows name it as the numpy path does."""

import pytest

from agents import evaluation

pytest.importorskip("ray")
from agents.experiments import distributed
from tests.agents.evaluation.controller_examples import PredictOnlyLinear


@pytest.fixture(scope="module")
def local_ray():
    ray = distributed.start(num_cpus=2)
    yield ray
    ray.shutdown()


def test_an_object_controller_runs_on_ray_and_its_row_names_its_class(local_ray):
    cell = evaluation.Cell(controller=PredictOnlyLinear(), filter="lccbf", episodes=20)
    (row,) = distributed.evaluate_cells([cell], "numpy")
    alone = evaluation.summarize(cell, evaluation.evaluate(cell, path="numpy"))
    assert row == alone
    assert row["controller"].endswith(":PredictOnlyLinear")
