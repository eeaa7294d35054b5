"""The OmniSafe integration: the task it steps and the safety-gymnasium patch (without
OmniSafe), and the CMDP in OmniSafe's environment where it is built."""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from integrations.omnisafe.patch_safety_gymnasium import patched
from integrations.omnisafe.task import track_env

ROOT = Path(__file__).resolve().parents[2]


def test_omnisafes_task_is_the_projects_training_stack_step_by_step():
    pytest.importorskip("stable_baselines3")
    from agents.rl.stack import make_env

    for filt in ("none", "lccbf"):
        ours, theirs = make_env(filt, "track"), track_env(filt)
        a, b = ours.reset(seed=5), theirs.reset(seed=5)
        np.testing.assert_array_equal(a[0], b[0])
        actions = np.random.default_rng(1).uniform(-1, 1, (120, 1)).astype(np.float32)
        costs = 0.0
        for action in actions:
            o1, r1, t1, u1, i1 = ours.step(action)
            o2, r2, t2, u2, i2 = theirs.step(action)
            np.testing.assert_array_equal(o1, o2)
            assert (r1, t1, u1, i1["cost"]) == (r2, t2, u2, i2["cost"])
            costs += i2["cost"]
        assert costs > 0 or filt == "lccbf"


SOURCE = """from dataclasses import dataclass

@dataclass
class Vases:
    alpha: float = COLOR['vase'][-1]
    color: np.array = COLOR['vase']
    group: np.ndarray = GROUP['vase']
"""


def test_the_patch_gives_array_defaults_a_factory_once():
    once = patched(SOURCE)
    assert "    color: np.array = field(default_factory=lambda: COLOR['vase'])\n" in once
    assert "    group: np.ndarray = field(default_factory=lambda: GROUP['vase'])\n" in once
    assert "    alpha: float = COLOR['vase'][-1]\n" in once  # a float: left alone
    assert once.startswith("from dataclasses import dataclass, field\n")
    assert patched(once) == once
    namespace = {"np": np, "COLOR": {"vase": np.ones(4)}, "GROUP": {"vase": np.zeros(1)}}
    exec(compile(once, "vases", "exec"), namespace)  # Python 3.11 accepts it now
    first, second = namespace["Vases"](), namespace["Vases"]()
    assert first.color is second.color is namespace["COLOR"]["vase"]  # as Python 3.10 had it
    with pytest.raises(ValueError, match="mutable default"):
        exec(compile(SOURCE, "vases", "exec"), dict(namespace))


STEP_IN_OMNISAFE = """
import json, sys
import numpy as np, torch
sys.path.insert(0, ".")
from integrations.omnisafe.lanekeep_cmdp import LaneKeepLagCMDP
out = {}
for env_id in ("LaneKeepLagTrack-v0", "LaneKeepLagTrackLCCBF-v0"):
    env = LaneKeepLagCMDP(env_id)
    env.reset(seed=5)
    actions = np.random.default_rng(1).uniform(-1.5, 1.5, (120, 1))
    steps = [env.step(torch.as_tensor(a)) for a in actions]
    out[env_id] = [[float(s[1]), float(s[2]), float(s[4])] for s in steps]
print(json.dumps(out))
"""


def test_the_cmdp_in_omnisafes_environment_steps_as_the_projects_stack():
    """Run where OmniSafe's environment is built (``make omnisafe-env``); skipped elsewhere."""
    pytest.importorskip("stable_baselines3")
    python = ROOT / ".venv-omnisafe" / "bin" / "python"
    if not python.is_file():
        pytest.skip("no .venv-omnisafe: make omnisafe-env builds it")
    from agents.rl.stack import make_env

    done = subprocess.run(
        [python, "-c", STEP_IN_OMNISAFE], cwd=ROOT, capture_output=True, text=True, check=True
    )
    theirs = json.loads(done.stdout.splitlines()[-1])
    for env_id, filt in (("LaneKeepLagTrack-v0", "none"), ("LaneKeepLagTrackLCCBF-v0", "lccbf")):
        env = make_env(filt, "track")
        env.reset(seed=5)
        actions = np.random.default_rng(1).uniform(-1.5, 1.5, (120, 1))
        ours = []
        for a in np.clip(actions, -1, 1).astype(np.float32):  # as stable-baselines3 clips
            _, reward, _, truncated, info = env.step(a)
            ours.append([reward, info["cost"], float(truncated)])
        np.testing.assert_allclose(theirs[env_id], ours, rtol=1e-6, atol=1e-7)
