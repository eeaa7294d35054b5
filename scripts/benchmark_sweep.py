"""What Ray adds to a sweep: its start, its cost per trial, and the wall time of a grid.

    python scripts/benchmark_sweep.py [--tiny 8] [--rounds 3] [--grid --timesteps 20000]

1. Ray's start in this process (``agents.experiments.distributed.start``, ``--workers`` CPUs).
2. The overhead per trial: ``--tiny`` trials of one PPO rollout each, run one after another in
   this process (``agents.sweep.train_trial``), then through Ray Tune one at a time; the
   difference over the count is what Tune adds to each trial. ``--rounds`` times, interleaved;
   medians.
3. With ``--grid``, a grid (``--filters`` x ``--seeds`` on ``track``, ``--timesteps`` each,
   then each policy evaluated with and without LCCBF on ``--episodes`` episodes): trained and
   evaluated one after another in this process, as ``scripts/ppo_experiments.py --workers 1``
   did before the sweep, then by ``agents.sweep`` on ``--workers`` CPUs. Once: it is long.

Every run trains into a fresh folder under ``--out``; writes ``<out>/benchmark_sweep.json``.
"""

from agents.experiments import benchmark_sweep

if __name__ == "__main__":
    benchmark_sweep.main(benchmark_sweep.parse_args())
