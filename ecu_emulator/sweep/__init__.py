"""``aseha sweep``: a grid of fault and scenario parameters run point by point (``grid``, ``runner``),
stored as each point finishes (``store``), on Dask or serially (``execute``), and summarized as
tables, heatmaps and the constraint-satisfaction envelope (``table``, ``heatmaps``, ``envelope``).
See docs/fault-envelope.md."""
