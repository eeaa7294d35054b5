"""Figures and videos drawn from saved runs: the paper's safe sets (Figs. 2-3,
`.paper_sets`) and trajectories (Figs. 4-5, `.paper_figures`), both the ``plot`` extra,
and the stacked filter strips of `.recording` (the ``render`` extra)."""
