"""How often does a controller leave the lane under each filter? Violation rates over a grid.

Every combination of the listed controllers, filters, lags, speeds, control periods, models and
initial-state sets is one cell of ``--episodes`` episodes (10 s each, or until the car leaves
the lane). All cells share ``--seed``, so cells that draw from the same set start from the same
states. Prints a table and writes one row per cell to ``<out>.json`` and ``<out>.csv``.

    python scripts/evaluate.py --filters none cbf lccbf bscbf hocbf --episodes 10000
    python scripts/evaluate.py --controllers linear limit --xi 0.1 0.3 0.6 --dt 0.01 0.1
    python scripts/evaluate.py --road curve random --radius 100 50 --feedforward full curvature
    python scripts/evaluate.py --model dynamic --tyres dry wet --V 10 30 --margin 0 0.1
    python scripts/evaluate.py --steer-rate-max 0.5 --disturbance 0.2 --obs-noise 0.05,0.005,0.005
    python scripts/evaluate.py --randomize xi=0.2:0.4 V=8:12 --filters none lccbf
    python scripts/evaluate.py --param l=2.5,3.0 --param w=1.7 --filters none lccbf
    python scripts/evaluate.py --road-file bend.json bend.txt --feedforward full none
    python scripts/evaluate.py --controllers linear my_controllers:Cautious

The plant axes (``--model dynamic``, ``--tyres``, ``--steer-rate-max``, ``--disturbance`` and
its ``--disturbance-profile``/``--disturbance-channel``, ``--obs-noise``, ``--randomize``) are
the env's options of ``lanekeep_env.plant``; ``--margin`` (m) and ``--true-state`` are the
filter's. Cells with plant options run on the numpy path. ``--ray`` runs each cell as a Ray
task (``agents.experiments.distributed``): on a Ray started here with ``--workers`` CPUs, or on the
cluster at ``--address``.

``--param NAME=V[,V...]`` (repeatable) sets a car parameter of the env (``l``, ``l_f``, ``l_r``,
``w``, ``y_max``), one value or an axis of the grid; the filters are designed for that car.
``--road-file`` reads roads of breakpoints: the JSON form of ``lanekeep_env.road.to_json``, or
text lines ``s kappa`` (m, 1/m); with it the named ``--road`` list is empty unless given.
``--controllers module:Class`` imports a class with ``predict`` from the current folder or
``sys.path`` and builds it with no arguments (or with ``env=``, the cell's env, and ``seed=``
where its constructor names them); it runs on the numpy path. A trained model evaluated on a
curved road it never saw (trained on the straight road) runs with a warning. The printed table
shows the filter, the settings off their defaults and the results; the files hold every column.
"""

from agents.experiments import evaluate

if __name__ == "__main__":
    evaluate.main(*evaluate.parse_args())
