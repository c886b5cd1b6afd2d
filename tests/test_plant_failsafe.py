"""The valve's fail-safe time (``PlantNode``) when a command stamped before the fail-safe's expiry
is read after it, as happens on a real bus (a frame still in the socket when the timer fires):
the fail-safe is counted, its time is 0, never negative. In virtual time a command always comes
after the expiry it ends, and the figures are those of tests/test_delay_comp.py."""

from __future__ import annotations

import can

from ecu_emulator.bench.plant_node import PlantNode
from ecu_emulator.canbus import codec
from ecu_emulator.canbus.vtime import CanMedium, Scheduler
from ecu_emulator.scenario import BUILTIN
from plant_sim.plant import Plant
from plant_sim.sensors import Sensors


def test_a_command_read_after_the_expiry_it_preceded_ends_the_failsafe_at_zero_length() -> None:
    sc = BUILTIN["step"]
    sched = Scheduler()
    medium = CanMedium(sched, channel="failsafe-test")
    plant = Plant(sc.plant, sc.build_disturbances())
    plant.set_state((0.0, 0.0, 3e6, 1e6, 0.0))
    node = PlantNode(sched, medium, plant, Sensors(sc.sensors, seed=1), u0=0.0, hold_us=10_000)
    try:
        node._hold_armed = True
        node._hold_check(10_000)  # no command for hold_us: the fail-safe applies zero current
        assert node.counters.failsafe == 1 and node._failsafe_from == 10_000
        data = codec.encode_valve_command(1e-3, 1, sensor_counter=1)
        msg = can.Message(arbitration_id=codec.message(codec.VALVE_COMMAND).frame_id, data=data, is_extended_id=False)
        node.on_frame(9_990, msg, 9_800)  # stamped 10 us before the expiry, read after it
        assert node.counters.applied == 1 and node.u == 1e-3
        node.finish(20_000)
        assert node.failsafe_us == 0
    finally:
        medium.shutdown()
