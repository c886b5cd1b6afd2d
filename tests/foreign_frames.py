"""Random frames from another node on the bus, shared by the shared-bus tests (host and vcan0)."""

from __future__ import annotations

import contextlib
import random
import threading
import time
from collections.abc import Callable, Iterator

import can

from ecu_emulator.bench.common import RunResult
from ecu_emulator.canbus import codec

BENCH_IDS = {m.frame_id for m in codec.DB.messages}
OTHER_IDS = (0x050, 0x123, 0x200, 0x7FE)


def random_frame(rng: random.Random) -> can.Message:
    """A random frame on a bench identifier or another one, DLC 3 or 8. A payload whose E2E CRC
    happens to be right (1 in 256 on a bench id) is a masquerade no CRC can catch: its CRC byte is
    flipped, so that every injected frame is one the receiver must refuse."""
    fid = rng.choice((*sorted(BENCH_IDS), *OTHER_IDS))
    data = bytearray(rng.randrange(256) for _ in range(rng.choice((3, 8))))
    msg = codec.DB.get_message_by_frame_id(fid) if fid in BENCH_IDS else None
    if msg is not None and len(data) == msg.length and data[0] == codec.compute_crc(msg.name, bytes(data)):
        data[0] ^= 0xFF
    return can.Message(arbitration_id=fid, data=bytes(data), is_extended_id=False)


@contextlib.contextmanager
def injecting(open_bus: Callable[[], can.BusABC], period_s: float = 0.01, seed: int = 1) -> Iterator[list[can.Message]]:
    """Another program on the bus: a thread sending ``random_frame``s every ``period_s`` (about
    100 per second) on its own python-can bus while the body runs; yields what it sent."""
    stop = threading.Event()
    sent: list[can.Message] = []

    def run() -> None:
        bus = open_bus()
        rng = random.Random(seed)
        try:
            while not stop.is_set():
                m = random_frame(rng)
                bus.send(m)
                sent.append(m)
                time.sleep(period_s)
        finally:
            bus.shutdown()

    th = threading.Thread(target=run)
    th.start()
    try:
        yield sent
    finally:
        stop.set()
        th.join()


def assert_costs_only_counters(clean: RunResult, dirty: RunResult, sent: list[can.Message]) -> None:
    """Foreign frames cost nothing but counters: the loop tracks as well as without them, and every
    foreign frame a node read on an identifier it checks was refused and counted."""
    assert clean.diverged is None and dirty.diverged is None
    assert dirty.metrics["violations"] == 0
    assert dirty.metrics["rmse_xi1_m"] <= 1.2 * clean.metrics["rmse_xi1_m"]
    assert dirty.metrics["std_u_A"] <= 1.2 * clean.metrics["std_u_A"]
    foreign = dirty.extra["foreign_rx"]
    n_ecu = sum(foreign["ECU"].values())
    assert 10 <= n_ecu <= len(sent)  # it did read what the other program sent
    # the ECU refuses foreign frames on the sensor id and unknown ids, ignores its own ids; the
    # plant refuses them on the command id and unknown ids, ignores the others of the DBC
    sensors = f"0x{codec.message(codec.PLANT_SENSORS).frame_id:03X}"
    valve = codec.message(codec.VALVE_COMMAND).frame_id
    ecu_refused = foreign["ECU"].get(sensors, 0) + sum(
        n for f, n in foreign["ECU"].items() if int(f, 16) not in BENCH_IDS
    )
    plant_refused = sum(n for f, n in foreign["PLANT"].items() if int(f, 16) not in BENCH_IDS - {valve})
    assert dirty.extra["frames"]["rejected"] == ecu_refused + plant_refused
    assert clean.extra["frames"]["rejected"] == 0


def check_runs_with_and_without(
    interface: str, channel: str, duration_s: float, open_bus: Callable[[], can.BusABC]
) -> None:
    """The virtual-time bench (step scenario, SIL) over ``interface``:``channel`` twice, alone and
    with another program injecting random frames on it (``open_bus`` gives that program's bus):
    the second run costs only counters (``assert_costs_only_counters``)."""
    import dataclasses

    from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
    from ecu_emulator.config import load_params
    from ecu_emulator.scenario import load_scenario

    sc = dataclasses.replace(load_scenario("step"), duration=duration_s)
    ps = load_params("default")
    opts = BusOptions(interface=interface, channel=channel)
    clean = run_over_bus(sc, ps, backend="sil", opts=opts)
    with injecting(open_bus) as sent:
        dirty = run_over_bus(sc, ps, backend="sil", opts=opts)
    assert_costs_only_counters(clean, dirty, sent)
