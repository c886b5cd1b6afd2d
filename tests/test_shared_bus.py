"""A bus shared with other nodes: foreign frames are read and checked like on a real bus (counted
and rejected when they fail a check, ignored when not for the node) and never shift, delay or
replace the bench's own frames. Shown on the ``virtual`` interface (deterministic, in-process)
and on python-can-remote on 127.0.0.1 with a client injecting random frames from its own thread,
as another program on the bus would."""

from __future__ import annotations

import random

import can
from foreign_frames import check_runs_with_and_without, random_frame

from ecu_emulator.canbus import codec
from ecu_emulator.canbus.vtime import CanMedium, Scheduler, frame_duration_us

SENSORS = codec.message(codec.PLANT_SENSORS).frame_id
VALVE = codec.message(codec.VALVE_COMMAND).frame_id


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
    check_runs_with_and_without(
        "remote", remote_channel, 1.5, lambda: can.Bus(interface="remote", channel=remote_channel)
    )
