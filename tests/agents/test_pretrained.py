"""The pretrained policies load by name from the installed package, from any folder."""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import agents
from agents.policies import NAMES, policy_folder

ROOT = Path(__file__).resolve().parents[2]


def test_every_named_policy_is_in_the_package_with_its_run_record():
    for name in NAMES:
        folder = policy_folder(name)
        assert (folder / "model.zip").is_file() and (folder / "run.json").is_file()
        assert folder.is_relative_to(Path(agents.__file__).parent)


def test_an_unknown_name_is_refused_with_the_nearest_and_the_list():
    with pytest.raises(ValueError, match=r"'track_lcbf' \(did you mean 'track_lccbf'\?\)"):
        policy_folder("track_lcbf")
    with pytest.raises(ValueError, match=r"did you mean 'track_lccbf'\?\): there are \["):
        policy_folder("TRACK_LCCBF")


def test_a_pretrained_policy_loads_and_acts_from_any_folder(tmp_path):
    pytest.importorskip("stable_baselines3")
    script = (
        "import agents, numpy as np\n"
        "policy = agents.pretrained('track_lccbf')\n"
        "env = policy.make_env()\n"
        "obs, _ = env.reset(seed=0)\n"
        "action, _ = policy.predict(obs, deterministic=True)\n"
        "print(policy.task, policy.filter, np.shape(action))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, check=True
    )
    assert result.stdout.split() == ["track", "lccbf", "(1,)"]


def test_the_loaded_policy_is_the_file_in_the_package():
    pytest.importorskip("stable_baselines3")
    by_name = agents.pretrained("center_none")
    by_path = agents.load(policy_folder("center_none") / "model.zip")
    obs = np.zeros(by_name.model.observation_space.shape, dtype=np.float32)
    np.testing.assert_array_equal(by_name.predict(obs)[0], by_path.predict(obs)[0])


@pytest.mark.slow
def test_the_wheel_ships_the_policies(tmp_path):
    source = tmp_path / "source"  # a copy, so that the build leaves nothing in the clone
    source.mkdir()
    for part in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / part, source / part)
    for package in ("lanekeep_env", "wrappers", "agents"):
        shutil.copytree(
            ROOT / package, source / package, ignore=shutil.ignore_patterns("__pycache__")
        )
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(tmp_path),
            str(source),
        ],
        check=True,
        capture_output=True,
    )
    (wheel,) = tmp_path.glob("lanekeep_lag-*.whl")
    shipped = set(zipfile.ZipFile(wheel).namelist())
    for name in NAMES:
        assert {f"agents/policies/{name}/model.zip", f"agents/policies/{name}/run.json"} <= shipped
