"""Real-time factor of ``aseha run`` over the virtual CAN bus, and what each part of a control
period costs.

1. Wall time of the closed loop over the bus (default: SIL backend, ``virtual`` bus, exact bit
   timing, 10 s step scenario), median of N runs -> real-time factor (goal >= 15x).
2. The same period's parts timed one by one in the same process (median of many repetitions):
   plant integration of one period, PlantSensors encode (cantools + cantools E2E), python-can
   virtual send + recv, exact frame length, ECU task step, ValveCommand decode, and the rest
   (scheduler, trace, callbacks) as the remainder of the measured period.
Run: .venv/bin/python benchmarks/bench_bus_rtf.py [N] [mil|sil]
"""

from __future__ import annotations

import statistics
import sys
import time
import timeit
from collections.abc import Callable

import can

from ecu_emulator.bench.common import initial_state, reference
from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
from ecu_emulator.canbus import codec
from ecu_emulator.config import DEFAULT
from ecu_emulator.ecu.factory import make_can_layer, make_ecu
from ecu_emulator.scenario import BUILTIN
from plant_sim.plant import Plant
from plant_sim.sensors import Measurement


def per_call_us(f: Callable[[], object], n: int = 3000) -> float:
    return statistics.median(timeit.repeat(f, number=n, repeat=5)) / n * 1e6


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    backend = sys.argv[2] if len(sys.argv) > 2 else "sil"
    sc = BUILTIN["step"]
    sc = type(sc)(**{**sc.__dict__, "duration": 10.0})
    walls = []
    for _ in range(n):
        t0 = time.perf_counter()
        r = run_over_bus(sc, DEFAULT, backend=backend, opts=BusOptions())
        walls.append(time.perf_counter() - t0)
    med = statistics.median(walls)
    per_period = med / (sc.duration * 1000) * 1e6
    print(f"aseha run over the virtual bus ({backend.upper()}, exact timing, 10 s step), {n} runs")
    print(f"  wall median {med:.2f} s -> real-time factor {sc.duration / med:.1f}x (goal >= 15x)")
    print(
        f"  one 1 ms control period costs {per_period:.1f} us; frames per period "
        f"{sum(r.extra['frames'][k] for k in ('plant_tx', 'ecu_tx')) / 10000:.2f}"
    )
    plant = Plant(sc.plant, sc.build_disturbances())
    s0 = initial_state(sc)
    plant.set_state(s0)
    sensors = codec.encode_plant_sensors(0.01, 3e6, 1e6, 1)
    valve = codec.encode_valve_command(3e-3, 1)
    fid_s = codec.message(codec.PLANT_SENSORS).frame_id
    fid_v = codec.message(codec.VALVE_COMMAND).frame_id
    a = can.Bus(interface="virtual", channel="bench-parts", preserve_timestamps=True)
    b = can.Bus(interface="virtual", channel="bench-parts")
    msg = can.Message(arbitration_id=fid_s, data=sensors, is_extended_id=False)

    def send_recv() -> None:
        a.send(msg)
        b.recv(0.0)

    algo = make_ecu(backend, DEFAULT, "PABESO", "DBLF-CFBC")
    ref = reference(sc, 0.0)
    algo.reset((0.0, ref.v, ref.a, 0.0))
    meas = Measurement(0.0, s0[2], s0[3])
    layer = make_can_layer(backend)
    parts = {
        "plant RK4, 1 ms (2 substeps)": per_call_us(lambda: (plant.set_state(s0), plant.advance(s0[4], 1e-3, 2)), 500),
        "plant: PlantSensors encode + E2E (cantools)": per_call_us(
            lambda: codec.encode_plant_sensors(0.01, 3e6, 1e6, 1)
        ),
        "plant: ValveCommand decode + E2E (cantools)": per_call_us(lambda: codec.decode(fid_v, valve)),
        f"ECU CAN layer rx + pack ({'C ecu_can' if backend == 'sil' else 'cantools'})": per_call_us(
            lambda: (layer.rx(0, fid_s, sensors), layer.pack_valve(3e-3, 1))
        ),
        "python-can virtual send + recv, x2": 2 * per_call_us(send_recv),
        "exact frame length (stuff bits), x2": 2 * per_call_us(lambda: codec.frame_bits(fid_s, sensors)),
        f"ECU task step ({backend.upper()})": per_call_us(lambda: algo.step(0.0, ref, meas), 1000),
    }
    a.shutdown()
    b.shutdown()
    total = sum(parts.values())
    for k, v in parts.items():
        print(f"  {k:<42} {v:7.1f} us  ({100 * v / per_period:4.1f} %)")
    print(
        f"  {'rest: scheduler, trace, nodes, status frames':<42} {per_period - total:7.1f} us  "
        f"({100 * (per_period - total) / per_period:4.1f} %)"
    )


if __name__ == "__main__":
    main()
