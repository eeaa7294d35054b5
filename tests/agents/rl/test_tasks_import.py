"""The track task's single-env module does not import the vector env (so that it runs where
the vector env cannot, e.g. beside OmniSafe under gymnasium 0.28); the vector task has its own
module."""

import subprocess
import sys


def test_the_single_task_does_not_import_the_vector_env():
    probe = (
        "import sys; import agents.rl.tasks; "
        "print('lanekeep_env.envs.vector' in sys.modules); "
        "import agents.rl.vector_tasks; "
        "print('lanekeep_env.envs.vector' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["False", "True"]
