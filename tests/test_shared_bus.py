"""A bus shared with other nodes: foreign frames are read and checked like on a real bus (counted
and rejected when they fail a check, ignored when not for the node) and never shift, delay or
replace the bench's own frames. Shown on the ``virtual`` interface (deterministic, in-process)
and on python-can-remote on 127.0.0.1 with a client injecting random frames from its own thread,
as another program on the bus would."""

from __future__ import annotations

import dataclasses
import random
import threading
import time

import can

from ecu_emulator.bench.over_bus import BusOptions, run_over_bus
from ecu_emulator.canbus import codec
from ecu_emulator.canbus.vtime import CanMedium, Scheduler, frame_duration_us
from ecu_emulator.config import load_params
from ecu_emulator.scenario import load_scenario

SENSORS = codec.message(codec.PLANT_SENSORS).frame_id
VALVE = codec.message(codec.VALVE_COMMAND).frame_id
STATUS = {codec.message(codec.ECU_STATUS1).frame_id, codec.message(codec.ECU_STATUS2).frame_id}
BENCH_IDS = {m.frame_id for m in codec.DB.messages}
OTHER_IDS = (0x050, 0x123, 0x200, 0x7FF)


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


def test_foreign_frames_on_a_shared_virtual_channel_never_shift_the_bench_frames() -> None:
    sched = Scheduler()
    medium = CanMedium(sched, "virtual", "shared-unit")
    got: dict[str, list[tuple[int, int, int, bytes]]] = {"A": [], "B": []}
    for node in got:
        medium.attach(node, lambda t, m, sof, node=node: got[node].append((t, sof, m.arbitration_id, bytes(m.data))))
    other = can.Bus(interface="virtual", channel="shared-unit", receive_own_messages=False)
    try:
        rng = random.Random(3)
        sent = []
        for k in range(20):
            for _ in range(k % 3):  # 0, 1 or 2 foreign frames queued before each bench frame
                f = random_frame(rng)
                other.send(f)
                sent.append((f.arbitration_id, bytes(f.data)))
            medium.transmit("A", SENSORS, bytes([k] * 8))
            sched.run_until(sched.now_us + 1000)
    finally:
        other.shutdown()
        medium.shutdown()
    mine = {bytes([k] * 8) for k in range(20)}
    own = [(t, sof, d) for t, sof, fid, d in got["B"] if fid == SENSORS and d in mine]
    assert [d[0] for *_, d in own] == list(range(20))  # every bench frame, once, in order
    foreign = [(fid, d) for _, _, fid, d in got["B"] if not (fid == SENSORS and d in mine)]
    assert foreign == sent  # every foreign frame delivered as itself, in the order it was sent
    assert sum(medium.stats.foreign.values()) == len(sent)
    # each bench frame arrives at the end of its own transmission, whatever was queued before it
    for k, (t, sof, d) in enumerate(own):
        assert sof == 1000 * k and t == sof + frame_duration_us("exact", SENSORS, d, medium.bitrate)

def test_random_traffic_from_another_remote_client_costs_only_counters(remote_channel: str) -> None:
    sc = dataclasses.replace(load_scenario("step"), duration=1.5)
    ps = load_params("default")
    opts = BusOptions(interface="remote", channel=remote_channel)
    clean = run_over_bus(sc, ps, backend="sil", opts=opts)
    stop = threading.Event()
    sent: list[can.Message] = []

    def inject() -> None:
        bus = can.Bus(interface="remote", channel=remote_channel)
        rng = random.Random(1)
        try:
            while not stop.is_set():
                m = random_frame(rng)
                bus.send(m)
                sent.append(m)
                time.sleep(0.01)  # about 100 frames per second
        finally:
            bus.shutdown()

    th = threading.Thread(target=inject)
    th.start()
    try:
        dirty = run_over_bus(sc, ps, backend="sil", opts=opts)
    finally:
        stop.set()
        th.join()
    assert clean.diverged is None and dirty.diverged is None
    assert dirty.metrics["violations"] == 0
    assert dirty.metrics["rmse_xi1_m"] <= 1.2 * clean.metrics["rmse_xi1_m"]
    assert dirty.metrics["std_u_A"] <= 1.2 * clean.metrics["std_u_A"]
    foreign = dirty.extra["foreign_rx"]
    n_ecu = sum(foreign["ECU"].values())
    assert n_ecu >= 10 and n_ecu <= len(sent)  # it did read what the other client sent
    # every foreign frame the ECU read on the sensor id was refused and counted; on the ECU's own
    # ids it was ignored; the plant refused every foreign frame on the command id or an unknown id
    ecu_on_sensors = foreign["ECU"].get(f"0x{SENSORS:03X}", 0)
    plant_refused = sum(n for fid, n in foreign["PLANT"].items() if int(fid, 16) not in BENCH_IDS - {VALVE})
    assert dirty.extra["frames"]["rejected"] == ecu_on_sensors + plant_refused + sum(
        n for fid, n in foreign["ECU"].items() if int(fid, 16) not in BENCH_IDS
    )
    assert clean.extra["frames"]["rejected"] == 0
