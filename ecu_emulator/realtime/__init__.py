"""The bench in wall-clock time: the plant and the ECU as separate processes on any python-can
interface (``socketcan`` on vcan0, ``remote`` on machines without kernel CAN).

The same ``PlantNode`` and ``EcuNode`` as the virtual-time bench run here, on a scheduler paced by
the wall clock (``clock.WallScheduler``) and a medium that is one real python-can bus
(``medium.WallMedium``). Time is CLOCK_REALTIME in microseconds since an epoch both processes share
(slot 0's sampling instant), so that the ECU evaluates the reference at the instant the plant
sampled it.
"""
