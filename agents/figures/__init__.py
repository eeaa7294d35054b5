"""Figures and videos drawn from saved runs: the paper's safe sets (Figs. 2-3,
:mod:`.paper_sets`) and trajectories (Figs. 4-5, :mod:`.paper_figures`), both the ``plot`` extra,
and the stacked filter strips of :mod:`.recording` (the ``render`` extra)."""
