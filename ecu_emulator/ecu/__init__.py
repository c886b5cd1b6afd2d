"""The ECU task and its CAN layer: one interface (``interface``), two backends (``mil``: the float
reference in Python, ``sil``: the firmware through cffi) and the one place that picks a backend
(``factory``)."""
