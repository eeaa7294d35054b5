"""numba's disk cache for the fused loops: keyed by their variant and their sources."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

from agents.evaluation import source_cache
from lanekeep_env import compiled


def law_a(gains, step, y, psi):
    return gains[0] * y


def law_b(gains, step, y, psi):
    return gains[0] * psi


def test_a_variant_is_keyed_by_each_functions_code():
    assert source_cache.variant_key((law_a, "lccbf", True)) == source_cache.variant_key(
        (law_a, "lccbf", True)
    )
    renamed = law_b
    renamed.__qualname__ = law_a.__qualname__  # the same name, another law
    assert source_cache.variant_key((renamed, "lccbf")) != source_cache.variant_key(
        (law_a, "lccbf")
    )
    assert source_cache.variant_key((law_a, "cbf")) != source_cache.variant_key((law_a, "lccbf"))


def test_the_sources_hash_follows_every_file(tmp_path, monkeypatch):
    (tmp_path / "a.py").write_text("x = 1\n")
    monkeypatch.setattr(source_cache, "SOURCES", (tmp_path,))
    source_cache.sources_hash.cache_clear()
    try:
        before = source_cache.sources_hash()
        (tmp_path / "sub").mkdir()
        (tmp_path / "sub" / "b.py").write_text("y = 2\n")
        source_cache.sources_hash.cache_clear()
        assert source_cache.sources_hash() != before
    finally:
        source_cache.sources_hash.cache_clear()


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

    assert source_cache.cached(Dispatcher, (law_a,))._cache == "numba's"
