"""``python -m agents.sweep``: a grid of PPO runs on Ray (`agents.experiments.sweep` says
what it trains, evaluates and writes, and ``--help`` lists its flags)."""

from agents.experiments.sweep import main, parse_args

if __name__ == "__main__":
    main(parse_args())
