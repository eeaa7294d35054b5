"""Each optional dependency sits in its extra, and code that needs a missing one names it.

Every check runs in a fresh interpreter in which the extra's modules cannot be imported
(``sys.modules[name] = None`` makes ``import name`` raise ImportError), as on a base install.
"""

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MODEL = "agents/policies/track_none/model.zip"


def without(modules, code):
    hide = f"import sys\nfor name in {list(modules)!r}:\n    sys.modules[name] = None\n"
    return subprocess.run(
        [sys.executable, "-c", hide + textwrap.dedent(code)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )


def script(path, *args):
    """Code that runs a script as ``python path args`` does."""
    return (
        f"import runpy, sys\nsys.argv = {[path, *args]!r}\n"
        f"runpy.run_path({path!r}, run_name='__main__')\n"
    )


RL = ["stable_baselines3", "torch"]
CASES = {
    "agents.load": (RL, f"import agents\nagents.load({MODEL!r})", "lanekeep-lag[rl]"),
    "agents.ppo": (RL, "import agents.ppo", "lanekeep-lag[rl]"),
    "agents.train": (
        RL,
        "import runpy, sys\nsys.argv = ['train', '--timesteps', '10', '--no-progress']\n"
        "runpy.run_module('agents.train', run_name='__main__')",
        "lanekeep-lag[rl]",
    ),
    "train --tensorboard": (
        ["tensorboard"],
        "import runpy, sys\nsys.argv = ['train', '--timesteps', '10', '--tensorboard', 'tb']\n"
        "runpy.run_module('agents.train', run_name='__main__')",
        "lanekeep-lag[rl]",
    ),
    "agents.sweep": (
        ["ray"],
        "import runpy, sys\nsys.argv = ['sweep', '--timesteps', '10']\n"
        "runpy.run_module('agents.sweep', run_name='__main__')",
        "lanekeep-lag[sweep]",
    ),
    "evaluate.py --ray": (
        ["ray"],
        script("scripts/evaluate.py", "--ray", "--episodes", "5"),
        "lanekeep-lag[sweep]",
    ),
    "agents.safe_rl": (RL, "import agents.safe_rl", "lanekeep-lag[rl]"),
    "fused path": (
        ["numba"],
        "from agents import evaluation\n"
        "evaluation.evaluate(evaluation.Cell(episodes=5), path='fused')",
        "lanekeep-lag[fast]",
    ),
    "evaluate.py --controllers model": (
        RL,
        script("scripts/evaluate.py", "--controllers", MODEL, "--episodes", "5"),
        "lanekeep-lag[rl]",
    ),
    "reproduce_paper.py": (
        ["matplotlib"],
        script("scripts/reproduce_paper.py"),
        "lanekeep-lag[plot]",
    ),
    "curved_figure.py": (
        ["matplotlib"],
        script("scripts/curved_figure.py", "--seconds", "1"),
        "lanekeep-lag[plot]",
    ),
    "record.py": (["imageio", "pygame"], script("scripts/record.py"), "lanekeep-lag[render]"),
    "render_mode": (
        ["highway_env"],
        "import gymnasium as gym, lanekeep_env\n"
        "gym.make('LaneKeepLag-v0', render_mode='rgb_array')",
        "lanekeep-lag[render]",
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_missing_extra_is_named(case):
    modules, code, extra = CASES[case]
    result = without(modules, code)
    assert result.returncode != 0
    last = result.stderr.strip().splitlines()[-1]
    assert "ImportError" in last or "error:" in last, result.stderr[-2000:]
    assert extra in last, result.stderr[-2000:]
    if case in ("agents.train", "agents.sweep"):  # the commands: one line, no traceback
        assert "Traceback" not in result.stderr, result.stderr[-2000:]


def test_the_numpy_evaluation_needs_no_extra():
    result = without(
        ["numba", "stable_baselines3", "torch", "highway_env", "pygame", "matplotlib"],
        """
        from agents import evaluation
        cell = evaluation.Cell(episodes=20)
        row = evaluation.summarize(cell, evaluation.evaluate(cell))  # auto falls back to numpy
        print(row["violations"], row["episodes"])
        """,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.split() == ["0", "20"]


def test_curved_roads_need_no_extra():
    result = without(
        ["numba", "stable_baselines3", "torch", "highway_env", "pygame", "matplotlib", "scipy"],
        """
        from agents import evaluation
        cell = evaluation.Cell(episodes=20, road="random", filter="lccbf")
        row = evaluation.summarize(cell, evaluation.evaluate(cell))
        print(row["violations"], row["episodes"])
        """,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.split() == ["0", "20"]
