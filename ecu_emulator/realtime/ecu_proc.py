"""``aseha ecu``: the Python virtual ECU (SIL firmware through cffi, or the MIL reference) as a
process paced by the wall clock, on the same ``EcuNode`` as the virtual-time bench.

Its summary: the CAN layer's and the task's counters, the latency from a sample frame's arrival
(the kernel's receive stamp on SocketCAN) to the command computed from it, and deadline misses (a
bridging deadline that started more than half a period late). Without an epoch it takes the whole
second of the first PlantSensors frame it receives (the plant's default start), so it must be
started before the plant.
"""

from __future__ import annotations

import contextlib
import threading
from typing import Any

import can

from ecu_emulator.bench.common import reference
from ecu_emulator.bench.ecu_node import EcuNode
from ecu_emulator.canbus import codec
from ecu_emulator.canbus.vtime import PRIO_TASK, open_bus
from ecu_emulator.config import ParamSet
from ecu_emulator.ecu.factory import make_can_layer, make_ecu
from ecu_emulator.ecu.interface import EcuMode, EcuOutput
from ecu_emulator.realtime.clock import WallScheduler, realtime_us
from ecu_emulator.realtime.epoch import EpochSource, check_not_past
from ecu_emulator.realtime.medium import WallMedium, rx_time_us
from ecu_emulator.realtime.stats import percentiles
from ecu_emulator.scenario import Scenario

_SENSORS = codec.message(codec.PLANT_SENSORS).frame_id
TAIL_US = 5_000  # the ECU runs this long past the plant's last sample (less than its FAULT timeout)


def _epoch_from_first_sample(bus: can.BusABC, stop: threading.Event | None) -> int:
    """The whole second (CLOCK_REALTIME) of the first PlantSensors frame with alive counter 1."""
    while stop is None or not stop.is_set():
        msg = bus.recv(timeout=0.1)
        if msg is None or msg.arbitration_id != _SENSORS or len(msg.data) != 8 or (msg.data[1] & 0x0F) != 1:
            continue
        return (rx_time_us(msg) // 1_000_000) * 1_000_000
    raise KeyboardInterrupt


def run_ecu(
    sc: Scenario,
    ps: ParamSet,
    interface: str,
    channel: str,
    backend: str = "sil",
    observer: str = "PABESO",
    controller: str = "DBLF-CFBC",
    epoch: EpochSource | None = None,
    stop: threading.Event | None = None,
    slowdown: float = 1.0,
) -> dict[str, Any]:
    """Run the ECU node until it has sent the command of the plant's last slot (at most
    ``sc.duration`` plus a short tail after the epoch), or ``stop``."""
    T_us = round(ps.ecu.T * 1e6)
    algo = make_ecu(backend, ps, observer, controller)
    layer = make_can_layer(backend)
    bus = open_bus(interface, channel)
    latency: list[int] = []
    done = threading.Event()  # set once the command of the plant's last slot is sent (or Ctrl-C)
    try:
        try:
            ep = epoch() if epoch is not None else _epoch_from_first_sample(bus, stop)
        except KeyboardInterrupt:  # Ctrl-C before the first sample: the (empty) counters
            ep = realtime_us()
            done.set()
        if epoch is not None:
            check_not_past(ep, "the ECU")
        sched = WallScheduler(ep, slowdown)
        medium = WallMedium(bus, sched)

        n = round(sc.duration / ps.ecu.T)

        def on_output(t_us: int, out: EcuOutput, sample_us: int) -> None:
            if medium.current is not None and medium.current.arbitration_id == _SENSORS:
                latency.append(realtime_us() - medium.current_rx_us)
            if sample_us >= (n - 1) * T_us:
                sched.at(t_us, lambda t: done.set(), PRIO_TASK + 1)  # after the send at t_us

        node = EcuNode(
            sched,
            medium,
            algo,
            lambda t: reference(sc, t),
            "arrival",
            T_us,
            0,
            on_output=on_output,
            can_layer=layer,
        )
        end = round(sc.duration * 1e6) + TAIL_US
        if stop is not None:

            def relay(ev: threading.Event = stop) -> None:
                ev.wait()
                done.set()

            threading.Thread(target=relay, daemon=True).start()
        with contextlib.suppress(KeyboardInterrupt):
            sched.run_wall(end, medium, done)
    finally:
        bus.shutdown()
    late = sched.lateness_us
    tk = node.tasks
    return {
        "role": "ecu",
        "impl": f"python-{backend}",
        "epoch_us": ep,
        "period_us": T_us,
        "releases": tk.releases,
        "bridged": tk.bridged,
        "late": tk.late,
        "rx_frames": node.rx_frames,
        "tx_frames": node.tx_frames,
        "tx_errors": medium.counters.tx_errors,
        "counters": {f: getattr(node.counters, f) for f in node.counters.field_names()},
        "mode_changes": len(tk.mode_changes),
        "final_mode": EcuMode(node.mode).name,
        "latency_us": percentiles(latency),
        "lateness_us": percentiles(late),
        "deadline_misses": sum(1 for x in late if 2 * x > T_us * slowdown),
        "slowdown": slowdown,
    }
