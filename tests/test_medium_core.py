"""The C medium core (``MediumCore`` of ``canbus/csched.c``, what ``CanMedium`` runs on the C
scheduler) against the Python medium (on the Python scheduler): the same random traffic gives
the same deliveries (node, time, start of frame, frame) and the same figures, over two nodes (the
core's own end of frame), three nodes and a listener (the Python end of frame it calls), fixed
latencies and fault pipelines (the Python delivery it calls), the three timings, and a channel
shared with a foreign python-can bus (the Python read of a port holding other frames). A frame
the frame length refuses raises the reference's error on both."""

from __future__ import annotations

import random
from typing import Any

import can
import pytest
from conftest import missing

from ecu_emulator.bench import host_c
from ecu_emulator.canbus import codec, csched
from ecu_emulator.canbus.faults import FaultPipeline, parse_fault_kwargs
from ecu_emulator.canbus.vtime import CanMedium, Scheduler

NODES3 = ("PLANT", "ECU", "THIRD")


def c_scheduler() -> Any:
    try:
        return csched.scheduler_type()()
    except csched.SchedulerBuildError as exc:
        missing(f"the C scheduler cannot be built here: {exc}")


class Recorder(can.Listener):
    def __init__(self) -> None:
        self.seen: list[tuple[float, int, bytes]] = []

    def on_message_received(self, msg: can.Message) -> None:
        self.seen.append((msg.timestamp, msg.arbitration_id, bytes(msg.data)))


def traffic(
    sched: Any, seed: int, nodes: int, timing: str, extras: str, channel: str
) -> tuple[list[tuple[Any, ...]], dict[str, Any]]:
    """A seeded random run: each node transmits bursts of random frames at random instants and
    answers some frames it gets with one of its own; returns the deliveries and the figures."""
    fw = host_c.load()
    medium = CanMedium(
        sched,
        "virtual",
        channel,
        timing=timing,
        frame_bits=host_c.c_frame_bits(fw) if fw is not None else codec.frame_bits,
        frame_bits_address=host_c.c_frame_bits_address(fw) if fw is not None else 0,
    )
    rng = random.Random(seed)
    log: list[tuple[Any, ...]] = []
    names = NODES3[:nodes]

    def frame() -> tuple[int, bytes]:
        return rng.choice((0x100, 0x110, 0x300, 0x301, rng.randrange(0x800))), bytes(
            rng.randrange(256) for _ in range(rng.randint(0, 8))
        )

    def handler(node: str) -> Any:
        def on_frame(t: int, msg: can.Message, sof: int) -> None:
            ts = msg.timestamp if other is None else None  # a foreign frame's is the wall clock's
            log.append((node, t, sof, msg.arbitration_id, bytes(msg.data), msg.dlc, ts, sched.now_us))
            if rng.random() < 0.3:
                medium.transmit(node, *frame())

        return on_frame

    other = can.Bus(interface="virtual", channel=channel) if "foreign" in extras else None
    for n in names:
        medium.attach(n, handler(n))
    rec = Recorder()
    if "latency" in extras:
        medium.set_latency("ECU", 0x110, 137)
    if "faults" in extras:
        medium.set_faults("PLANT", FaultPipeline(parse_fault_kwargs({"loss": 0.2, "reorder": 0.3}), seed=seed))
    if "listener" in extras:
        medium.listeners.append(rec)

    def burst(t: int) -> None:
        for _ in range(rng.choice((1, 1, 2, 3))):
            medium.transmit(rng.choice(names), *frame())
        if other is not None and rng.random() < 0.3:
            fid, data = rng.randrange(0x800), bytes([rng.randrange(256)])
            other.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
        if t < 200_000:
            sched.at(t + rng.choice((0, 50, 200, 900, 1000)), burst, rng.randrange(4))

    sched.at(0, burst)
    try:
        for end in (1000, 1000, 50_000, 250_000):
            sched.run_until(end)
    finally:
        medium.shutdown()
        if other is not None:
            other.shutdown()
    st = medium.stats
    figures = {
        "busy_us": st.busy_us,
        "frames": st.frames,
        "per_id": list(st.per_id.items()),
        "max_wait_us": st.max_wait_us,
        "foreign": dict(st.foreign),
        "listened": rec.seen,
    }
    return log, figures


CASES = [
    (2, "exact", ""),
    (2, "worst", ""),
    (2, "ideal", ""),
    (2, "exact", "listener"),
    (2, "exact", "latency"),
    (2, "exact", "faults"),
    (2, "exact", "foreign"),
    (3, "exact", ""),
    (3, "ideal", "latency faults listener"),
]


@pytest.mark.parametrize(("nodes", "timing", "extras"), CASES)
@pytest.mark.parametrize("seed", range(3))
def test_c_core_delivers_what_the_python_medium_delivers(nodes: int, timing: str, extras: str, seed: int) -> None:
    channel = f"core-{nodes}-{timing}-{extras.replace(' ', '-')}-{seed}"
    c_sched = c_scheduler()
    got, got_fig = traffic(c_sched, seed, nodes, timing, extras, channel + "-c")
    ref, ref_fig = traffic(Scheduler(), seed, nodes, timing, extras, channel + "-py")
    assert len(ref) > 200  # frames went through
    assert got == ref
    assert got_fig == ref_fig
    if "foreign" in extras:
        assert sum(ref_fig["foreign"].values()) > 0  # the port held foreign frames first


def test_the_bench_medium_takes_the_core_on_the_c_scheduler() -> None:
    medium = CanMedium(c_scheduler(), "virtual", "core-taken")
    assert type(medium._core).__name__ == "MediumCore"
    assert type(medium.transmit).__name__ == "builtin_function_or_method"
    medium.shutdown()
    assert CanMedium(Scheduler(), "virtual", "core-not-taken")._core is None


@pytest.mark.parametrize("make", [c_scheduler, Scheduler])
def test_a_frame_the_length_refuses_raises_the_references_error(make: Any) -> None:
    sched = make()
    medium = CanMedium(sched, "virtual", f"core-refused-{make.__name__}")
    medium.attach("A", lambda t, m, s: None)
    medium.attach("B", lambda t, m, s: None)
    medium.transmit("A", 0x800, b"\x01")  # beyond 11 bits
    with pytest.raises(codec.CodecError, match="11-bit"):
        sched.run_until(1000)
    medium.shutdown()
