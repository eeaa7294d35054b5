"""numba's disk cache for the fused loops: keyed by their variant and their sources."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

from agents.controllers import scripted
from agents.controllers.linear import LinearController
from agents.evaluation import source_cache
from lanekeep_env import compiled


def test_a_variant_is_keyed_by_each_functions_code():
    linear, switching = LinearController.command, scripted.switching
    key = source_cache.variant_key
    assert key((linear, "lccbf", True)) == key((linear, "lccbf", True))
    assert key((linear, "lccbf")) != key((switching, "lccbf"))
    assert key((linear, "cbf")) != key((linear, "lccbf"))


KEYS = """
import sys
from agents.controllers import linear, scripted
from agents.evaluation import source_cache
laws = [linear.LinearController.command, linear.LinearController.feedforward, scripted.switching]
held = [c for law in laws for c in law.__code__.co_consts] * int(sys.argv[1])  # more references
print(source_cache.variant_key((*laws, "hocbf", True, "full", None, False)))
"""


def test_a_variant_has_the_same_key_in_every_process():
    """The key of a law was its marshalled code once, which differs with the reference counts
    of the objects it shares (a process that holds more references to a law's constants):
    `switching`'s loops were compiled again in every process of the curved-road grid."""
    keys = {
        subprocess.run(
            [sys.executable, "-c", KEYS, str(k)], capture_output=True, check=True, text=True
        ).stdout.strip()
        for k in (0, 1, 3)
    }
    assert len(keys) == 1 and "None" not in keys


def test_a_law_whose_code_does_not_say_all_it_computes_is_not_cached():
    def made(k):
        def law(gains, step, y, psi):
            return k * y  # k is captured: two such laws share their code

        return law

    def defaulted(gains, step, y, psi, k=2.0):
        return k * y

    for law in (made(1.0), defaulted, outside_law):  # a closure, a default, a file of one's own
        assert source_cache.variant_key((law, "lccbf")) is None

        class Dispatcher:
            _cache = "numba's"
            py_func = law

        assert source_cache.cached(Dispatcher, (law,))._cache == "numba's"


def outside_law(gains, step, y, psi):
    return gains[0] * y


def test_the_sources_hash_follows_every_file(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\n")
    before = source_cache.sources_hash((tmp_path,))
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "b.py").write_text("y = 2\n")
    assert source_cache.sources_hash((tmp_path,)) != before


RUN_A_CELL = textwrap.dedent(
    """
    import json
    from agents import evaluation
    from agents.evaluation import fused
    built, build = [], fused.kernel
    fused.kernel = lambda *variant: built.append(build(*variant)) or built[-1]
    cell = evaluation.Cell(controller="linear", filter="lccbf", init_set="lccbf", episodes=64)
    stats = evaluation.evaluate(cell, path="fused")
    hits = sum(sum(loop.stats.cache_hits.values()) for loop in built)
    print(json.dumps({"steps": stats.steps.tolist(), "min_h": stats.min_h.tolist(), "hits": hits}))
    """
)


@pytest.mark.skipif(compiled.numba is None, reason="the fast extra is missing")
def test_a_loop_compiled_once_is_loaded_by_the_next_process(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "LANEKEEP_NUM_THREADS": "1"}
    env.pop("LANEKEEP_NO_CACHE", None)
    runs = [
        json.loads(
            subprocess.run(
                [sys.executable, "-c", RUN_A_CELL], env=env, capture_output=True, check=True
            ).stdout.splitlines()[-1]
        )
        for _ in range(2)
    ]
    assert runs[0]["hits"] == 0 and runs[1]["hits"] == 1  # compiled, then loaded
    assert runs[0]["steps"] == runs[1]["steps"] and runs[0]["min_h"] == runs[1]["min_h"]
    assert any(tmp_path.rglob("*.nbi"))


def test_no_cache_leaves_numbas_own(monkeypatch):
    monkeypatch.setenv("LANEKEEP_NO_CACHE", "1")

    class Dispatcher:
        _cache = "numba's"
        py_func = scripted.switching

    assert source_cache.cached(Dispatcher, (scripted.switching,))._cache == "numba's"


EDITED_SINCE_IMPORT = textwrap.dedent(
    """
    from agents import evaluation
    from agents.evaluation import source_cache
    source_cache.sources_hash = lambda *folders: "a file edited since this process imported it"
    cell = evaluation.Cell(controller="linear", filter="lccbf", init_set="lccbf", episodes=64)
    evaluation.evaluate(cell, path="fused")
    """
)


@pytest.mark.skipif(compiled.numba is None, reason="the fast extra is missing")
def test_a_process_whose_sources_changed_since_import_saves_no_loop(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "LANEKEEP_NUM_THREADS": "1"}
    env.pop("LANEKEEP_NO_CACHE", None)
    subprocess.run([sys.executable, "-c", EDITED_SINCE_IMPORT], env=env, check=True)
    assert not any(tmp_path.rglob("*.nbc"))  # compiled and run, not saved under the new sources


RUN_CELLS = textwrap.dedent(
    """
    import json, sys
    from agents import evaluation
    rows = {}
    for flt in sys.argv[1:]:
        cell = evaluation.Cell(filter=flt, steer_rate_max=2.0, episodes=40)
        row = evaluation.summarize(cell, evaluation.evaluate(cell, path="fused"))
        rows[flt] = [row["violations"], row["filter_active_fraction"], row["min_h"]]
    print(json.dumps(rows))
    """
)


@pytest.mark.skipif(compiled.numba is None, reason="the fast extra is missing")
def test_two_loops_saved_by_two_processes_load_side_by_side_in_a_third(tmp_path):
    """numba names a function `qualname$N` with a per-process counter: without distinct names
    per process, the second cached loop loaded here was linked to the first's code (a fused
    LCCBF cell returned the unfiltered car's statistics)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "LANEKEEP_NUM_THREADS": "1"}
    env.pop("LANEKEEP_NO_CACHE", None)

    def run(*filters: str) -> dict:
        command = [sys.executable, "-c", RUN_CELLS, *filters]
        out = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
        return json.loads(out.stdout.splitlines()[-1])

    compiled_apart = {**run("none"), **run("lccbf")}  # each compiled, and saved, alone
    assert compiled_apart["lccbf"][0] == 0 < compiled_apart["none"][0]
    assert run("none", "lccbf") == compiled_apart  # both loaded from the cache
