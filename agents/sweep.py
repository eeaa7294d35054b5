"""``python -m agents.sweep``: a grid or a search of training runs on Ray
(`agents.experiments.sweep` says what it trains, evaluates and writes, and ``--help`` lists its
flags). What the user can fix (a missing extra, a bad flag's value, a folder that holds other
runs) ends in one line, ``error: ...``, not a traceback."""

if __name__ == "__main__":
    try:
        from agents.experiments.sweep import main, parse_args

        main(parse_args())
    except (ImportError, ValueError, ConnectionError) as error:
        raise SystemExit(f"error: {error}") from None
