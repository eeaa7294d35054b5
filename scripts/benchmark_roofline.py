"""The fused straight kernel against this machine's roofline, measured in one run.

The kernel is the fused evaluation of LinearController (4) under the sampled LCCBF from
S_lc ∩ S~ on the straight road (`scripts/benchmark_vector.py`'s fused cell). Its work per
env-step is counted in the compiled code itself: the vectorised loop of the kernel's LLVM IR,
its floating-point vector instructions (add, subtract, multiply, divide, compare, select,
absolute value, square root, ...) and its vector loads and stores, over the episodes one pass of
the loop advances. Beside it, two micro-benchmarks on the same threads measure the machine:

* **peak operations**: independent multiply-add chains on a block of 256 episodes held in L1,
  as many as the loop can keep in flight (mul and add counted as two operations, as the
  kernel's count does: numba's default keeps them unfused);
* **L1 bandwidth**: every row of a block of 14 rows by 256 episodes, as the kernel lays them
  out, loaded, incremented and stored, step after step.

The roofline is ``min(peak, bandwidth x intensity)``, with the kernel's intensity in operations
per byte; the kernel's operations per second are reported as a fraction of it, with what bounds
it. Medians of ``--rounds`` interleaved rounds.

    python scripts/benchmark_roofline.py [--episodes 100000] [--rounds 5]
        [--out results/benchmark_roofline.json]
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents import evaluation
from agents.controllers.linear import LinearController
from agents.evaluation import fused, fused_kernel
from agents.evaluation.fused_plant import Sensed
from agents.reporting.benchmarks import interleaved_medians, write_record
from lanekeep_env import compiled

CHAINS = 8
"""Independent multiply-add chains per episode in the peak micro-benchmark."""
REPEATS = 64
"""Passes over the block in each micro-benchmark measurement."""
ROWS = 14
"""Rows of the bandwidth micro-benchmark's block: the kernel's state and statistics."""
FP_VECTOR_OP = re.compile(
    r"= (fadd|fsub|fmul|fdiv|fneg|fcmp \w+)[^=]*<\d+ x double>"
    r"|= select <\d+ x i1> [^,]*, <\d+ x double>"
    r"|call <\d+ x double> @llvm\.(fabs|sqrt|minnum|maxnum|copysign)"
)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100_000)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path("results/benchmark_roofline.json"))
    args = parser.parse_args(argv)
    if args.episodes < fused.BLOCK:
        parser.error(f"--episodes {args.episodes}: at least one block, {fused.BLOCK}")
    if args.rounds < 1:
        parser.error(f"--rounds {args.rounds}: must be >= 1")
    return args


def main(args: argparse.Namespace) -> dict[str, Any]:
    compiled.require_numba()
    # The count reads the loop's LLVM IR, which only a compilation makes: a loop loaded from
    # numba's disk cache (agents.evaluation.source_cache) has none.
    os.environ["LANEKEEP_NO_CACHE"] = "1"
    started = time.perf_counter()
    cell, kernel = fused_cell(args.episodes)
    count = loop_count(kernel)
    threads = compiled.kernel_threads(args.episodes)
    results = interleaved_medians(
        {
            "kernel env-steps/s": cell,
            "peak ops/s": peak_ops(args.episodes // fused.BLOCK),
            "L1 bytes/s": l1_bandwidth(args.episodes // fused.BLOCK),
        },
        args.rounds,
    )
    medians = {name: statistics.median(values) for name, values in results.items()}
    summary = roofline(count, medians)
    for line in report_lines(count, medians, summary, threads):
        print(line)
    return write_record(
        args.out,
        started,
        episodes=args.episodes,
        threads=threads,
        count=count,
        medians=medians,
        rounds=results,
        roofline=summary,
    )


def fused_cell(episodes: int) -> tuple[Any, Any]:
    """A measurement of the fused cell (env-steps/s), and its compiled kernel."""
    cell = evaluation.Cell(controller="linear", filter="lccbf", episodes=episodes)
    car, design, states = cell.car(), cell.design(), evaluation.initial_states(cell)
    policy, plant = LinearController(), Sensed(car.plant, cell.seed, False)

    def run(states: np.ndarray) -> float:
        p, dt, steps = car.params, car.dt, car.max_steps
        out = fused.run(policy, design, p, dt, car.u_max, states, steps, None, plant)
        return float(out.steps.sum())

    def measure() -> float:
        start = time.perf_counter()
        return run(states) / (time.perf_counter() - start)

    run(states[:8])  # compiles
    assert design is not None
    # The very call fused.run makes (lru_cache tells a defaulted argument from a given one).
    kernel = fused_kernel.kernel(
        type(policy).command, None, design.barrier, True, None, None, False, False
    )
    return measure, kernel


def loop_count(kernel: Any) -> dict[str, float]:
    """Operations and bytes per env-step in the kernel's vectorised loop: the largest
    ``vector.body`` of its block's LLVM IR, over the episodes one pass advances (the vector
    width times LLVM's interleave, read from the induction variable's step)."""
    names = kernel.py_func.__code__.co_freevars
    block = dict(zip(names, (c.cell_contents for c in kernel.py_func.__closure__), strict=True))
    ir = "\n".join(block["block"].inspect_llvm().values())
    bodies = re.findall(r"\n(vector\.body[\w.]*):.*?\n(.*?)(?=\n[\w.]+:|\n})", ir, re.S)
    if not bodies:
        raise RuntimeError("the kernel's loop is not vectorised: no vector.body in its IR")
    _, body = max(bodies, key=lambda b: len(b[1]))
    width = int(re.search(r"<(\d+) x double>", body).group(1))  # type: ignore[union-attr]
    step = re.search(r"%index\.next\S* = add nuw i64 %index\S*, (\d+)", body)
    episodes = int(step.group(1)) if step else width
    ops = sum(1 for line in body.splitlines() if FP_VECTOR_OP.search(line)) * width
    moved = re.findall(r"(load|store) <\d+ x double>", body)
    loads = body.count("load <") * 8 * width  # every vector load and store: doubles
    stores = body.count("store <") * 8 * width
    return {
        "vector_width": width,
        "episodes_per_pass": episodes,
        "ops_per_step": ops / episodes,
        "bytes_per_step": (loads + stores) / episodes,
        "vector_memory_instructions": len(moved),
    }


def peak_ops(blocks: int) -> Any:
    """A measurement of independent multiply-add chains on ``blocks`` blocks of episodes held
    in L1 (ops/s): per episode and pass, one load, 8 chains of 8 multiply-adds, 14 adds to
    start and join them, one store; the episodes, innermost, fill the vector lanes."""
    numba = compiled.require_numba()
    jit = numba.njit(inline="always", error_model="numpy")
    step = jit(lambda v: v * 0.999 + 0.001)
    eight = jit(lambda v: step(step(step(step(step(step(step(step(v)))))))))

    @numba.njit(parallel=True, error_model="numpy")
    def chains(x: Any, repeats: int) -> None:
        for b in numba.prange(x.shape[0]):
            for _ in range(repeats):
                for j in range(x.shape[1]):
                    v = x[b, j]
                    x[b, j] = (
                        eight(v)
                        + eight(v + 1.0)
                        + eight(v + 2.0)
                        + eight(v + 3.0)
                        + eight(v + 4.0)
                        + eight(v + 5.0)
                        + eight(v + 6.0)
                        + eight(v + 7.0)
                    ) * 0.125

    return _timed(chains, np.ones((blocks, fused.BLOCK)), CHAINS * 8 * 2 + 15)


def l1_bandwidth(blocks: int) -> Any:
    """A measurement of a block's rows loaded and stored, step after step (bytes/s)."""
    numba = compiled.require_numba()

    @numba.njit(parallel=True, error_model="numpy")
    def sweeps(x: Any, repeats: int) -> None:
        for b in numba.prange(x.shape[0]):
            for _ in range(repeats):
                for j in range(x.shape[2]):
                    for r in range(ROWS):
                        x[b, r, j] = x[b, r, j] + 1.0

    return _timed(sweeps, np.zeros((blocks, ROWS, fused.BLOCK)), 16 * ROWS)


def _timed(kernel: Any, x: np.ndarray, per_episode: int) -> Any:
    """A measurement of ``kernel(x, REPEATS)``: ``per_episode`` units per episode and pass."""
    kernel(x[:1], 1)  # compiles
    episodes = x.shape[0] * fused.BLOCK

    def measure() -> float:
        compiled.numba.set_num_threads(compiled.kernel_threads(episodes))
        start = time.perf_counter()
        kernel(x, REPEATS)
        return episodes * REPEATS * per_episode / (time.perf_counter() - start)

    return measure


def roofline(count: dict[str, float], medians: dict[str, float]) -> dict[str, Any]:
    """The kernel's rates against ``min(peak, bandwidth x intensity)``."""
    steps = medians["kernel env-steps/s"]
    intensity = count["ops_per_step"] / count["bytes_per_step"]
    by_bandwidth = medians["L1 bytes/s"] * intensity
    attainable = min(medians["peak ops/s"], by_bandwidth)
    achieved = steps * count["ops_per_step"]
    return {
        "intensity_ops_per_byte": intensity,
        "kernel_ops_per_s": achieved,
        "kernel_bytes_per_s": steps * count["bytes_per_step"],
        "attainable_ops_per_s": attainable,
        "fraction_of_roofline": achieved / attainable,
        "bound": "L1 bandwidth" if by_bandwidth < medians["peak ops/s"] else "operations",
        "roofline_env_steps_per_s": attainable / count["ops_per_step"],
    }


def report_lines(
    count: dict[str, float], medians: dict[str, float], summary: dict[str, Any], threads: int
) -> list[str]:
    return [
        f"kernel: {count['ops_per_step']:.0f} vector operations and "
        f"{count['bytes_per_step']:.0f} bytes of vector loads and stores per env-step "
        f"({count['episodes_per_pass']:.0f} episodes a pass, {count['vector_width']:.0f} "
        "doubles a vector)",
        f"on {threads} thread(s): kernel {medians['kernel env-steps/s'] / 1e6:.1f} M "
        f"env-steps/s = {summary['kernel_ops_per_s'] / 1e9:.1f} G ops/s; peak "
        f"{medians['peak ops/s'] / 1e9:.1f} G ops/s; L1 {medians['L1 bytes/s'] / 1e9:.1f} GB/s",
        f"roofline: {summary['attainable_ops_per_s'] / 1e9:.1f} G ops/s, bound by "
        f"{summary['bound']} at {summary['intensity_ops_per_byte']:.2f} ops/byte "
        f"({summary['roofline_env_steps_per_s'] / 1e6:.0f} M env-steps/s); the kernel runs "
        f"at {summary['fraction_of_roofline']:.2f} of it",
    ]


if __name__ == "__main__":
    main(parse_args())
