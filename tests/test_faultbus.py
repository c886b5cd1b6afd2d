"""Fault injection: the seeded pipeline in virtual time (statistics against the parameters) and the
``aseha_fault`` python-can interface in wall time (pass-through conformance, behaviour).

Statistical tolerances are 5 standard deviations of each estimator, derived in the test from the
model (or from the sample where the model leaves a moment open), so a test with a fixed seed is
deterministic and still fails for a model that is off by more than its sampling error. Wall-time
tests only assert what the design guarantees regardless of scheduling (not before the due time,
order, shutdown); their upper bounds are generous.
"""

from __future__ import annotations

import itertools
import math
import random
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from typing import Any

import can
import numpy as np
import pytest
from scipy import stats

from ecu_emulator.canbus import codec
from ecu_emulator.canbus.faultbus import FaultBus
from ecu_emulator.canbus.faults import (
    Babble,
    BurstLoss,
    BusOff,
    Corruption,
    Duplicate,
    FaultConfigError,
    FaultPipeline,
    ForeignTraffic,
    FrozenCounter,
    Latency,
    Loss,
    Reorder,
    Scope,
    SkippedCounter,
    parse_fault_kwargs,
)

N = 10_000
PERIOD_US = 1_000  # frames enter the pipeline every millisecond
Z = 5.0  # tolerance in standard deviations of the estimator


def _frames(n: int, ids: tuple[int, ...] = (0x100,), seed: int = 7) -> Iterator[tuple[int, can.Message]]:
    rng = random.Random(seed)
    for i in range(n):
        data = bytes(rng.randrange(256) for _ in range(8))
        yield i * PERIOD_US, can.Message(arbitration_id=ids[i % len(ids)], data=data, is_extended_id=False)


def _run(p: FaultPipeline, n: int = N, ids: tuple[int, ...] = (0x100,)) -> tuple[list[can.Message], list[list[int]]]:
    """Feed ``n`` frames; return the inputs and, per input, the delivery times it produced."""
    inputs, outs = [], []
    for t, msg in _frames(n, ids):
        inputs.append(msg)
        outs.append([d for d, _ in p.process(msg, t)])
    return inputs, outs


# =========================================================================== pipeline, virtual time


def test_no_models_is_the_identity() -> None:
    p = FaultPipeline()
    assert not p.active
    for t, msg in _frames(100):
        assert p.process(msg, t) == [(t, msg)]
    assert p.poll(10**12) == [] and p.next_deadline_us() is None and p.foreign(0, 10**9) == []


def test_bernoulli_loss_rate() -> None:
    p_loss = 0.1
    _, outs = _run(FaultPipeline([Loss(p_loss)], seed=1))
    rate = sum(1 for o in outs if not o) / N
    assert abs(rate - p_loss) <= Z * math.sqrt(p_loss * (1 - p_loss) / N)
    assert all(len(o) <= 1 for o in outs)


def test_loss_acts_on_its_streams_and_window_only() -> None:
    p = FaultPipeline([Loss(1.0, Scope(frozenset({0x100}), (2_000_000, 4_000_000)))])
    for t, msg in _frames(N, ids=(0x100, 0x110)):
        out = p.process(msg, t)
        lost = msg.arbitration_id == 0x100 and 2_000_000 <= t < 4_000_000
        assert out == ([] if lost else [(t, msg)])


def test_gilbert_elliott_bursts() -> None:
    """Bad state loses all, good none: bursts are stays in the bad state, geometric with mean
    1/p_bg (variance (1-p_bg)/p_bg^2); the loss rate is pi_b = p_gb/(p_gb+p_bg), whose sample mean
    over a two-state chain with eigenvalue lam = 1-p_gb-p_bg has variance
    pi_b(1-pi_b)(1+lam)/((1-lam) n)."""
    p_gb, p_bg, n = 0.02, 0.25, 100_000
    _, outs = _run(FaultPipeline([BurstLoss(p_gb, p_bg)], seed=3), n)
    lost = [not o for o in outs]
    bursts, run = [], 0
    for x in lost:
        if x:
            run += 1
        elif run:
            bursts.append(run)
            run = 0
    mean_len = float(np.mean(bursts))
    assert abs(mean_len - 1 / p_bg) <= Z * math.sqrt((1 - p_bg) / p_bg**2 / len(bursts))
    pi_b, lam = p_gb / (p_gb + p_bg), 1 - p_gb - p_bg
    rate = sum(lost) / n
    assert abs(rate - pi_b) <= Z * math.sqrt(pi_b * (1 - pi_b) * (1 + lam) / ((1 - lam) * n))
    # a Bernoulli loss of the same rate would give bursts of mean 1/(1-rate) ~ 1.08: clearly not this
    assert mean_len > 3.0


def test_gilbert_elliott_partial_losses() -> None:
    """loss_good / loss_bad below 1: the long-run rate (p_bg lg + p_gb lb)/(p_gb+p_bg); the
    estimator's variance is bounded by that of all-or-nothing states (chain factor (1+lam)/(1-lam))
    plus the Bernoulli part, 1/4 each at most."""
    p_gb, p_bg, lg, lb, n = 0.05, 0.2, 0.02, 0.6, 50_000
    _, outs = _run(FaultPipeline([BurstLoss(p_gb, p_bg, lg, lb)], seed=4), n)
    expect = (p_bg * lg + p_gb * lb) / (p_gb + p_bg)
    lam = 1 - p_gb - p_bg
    sigma = math.sqrt((0.25 * (1 + lam) / (1 - lam) + 0.25) / n)
    assert abs(sum(1 for o in outs if not o) / n - expect) <= Z * sigma


def test_duplicate_rate_and_copies() -> None:
    p_dup = 0.05
    p = FaultPipeline([Duplicate(p_dup)], seed=5)
    dups = 0
    for t, msg in _frames(N):
        out = p.process(msg, t)
        assert 1 <= len(out) <= 2 and out[0] == (t, msg)
        if len(out) == 2:
            dups += 1
            t2, copy = out[1]
            assert t2 == t and copy is not msg and copy.data is not msg.data
            assert copy.equals(msg, timestamp_delta=None)
    assert abs(dups / N - p_dup) <= Z * math.sqrt(p_dup * (1 - p_dup) / N)


def _delays(model: Latency, seed: int) -> np.ndarray:
    p = FaultPipeline([model], seed=seed)
    out = []
    for t, msg in _frames(N):
        ((d, m),) = p.process(msg, t)
        assert m is msg
        out.append(d - t)
    return np.asarray(out, dtype=float)


# KS critical value at alpha = 1e-6 for n samples; delays are rounded to 1 us, which moves the CDF
# by at most (max density) * 0.5 us < 1e-3 for the distributions below
KS_CRIT = math.sqrt(math.log(2 / 1e-6) / (2 * N)) + 1e-3


def test_fixed_latency() -> None:
    d = _delays(Latency(fixed_us=2_000.0), 1)
    assert np.all(d == 2_000)


def test_uniform_jitter_distribution() -> None:
    fixed, a, b = 2_000.0, 1_000.0, 3_000.0
    d = _delays(Latency(fixed, (a, b)), 2)
    lo, width = fixed + a, b - a
    assert d.min() >= lo and d.max() <= lo + width
    assert abs(d.mean() - (lo + width / 2)) <= Z * width / math.sqrt(12 * N)
    assert stats.kstest(d, stats.uniform(lo, width).cdf).statistic < KS_CRIT


def test_normal_jitter_truncated_at_zero() -> None:
    """N(500 us, 400 us) truncated to >= 0 (10.6 % of the normal mass lies below 0)."""
    mu, sigma = 500.0, 400.0
    d = _delays(Latency(mu, sigma_us=sigma), 3)
    ref = stats.truncnorm((0 - mu) / sigma, np.inf, loc=mu, scale=sigma)
    assert d.min() >= 0
    assert abs(d.mean() - ref.mean()) <= Z * ref.std() / math.sqrt(N)
    # the sample std's standard error is about std * sqrt((kurtosis_excess + 2) / (4 n))
    kurt = float(ref.stats(moments="k"))
    assert abs(d.std() - ref.std()) <= Z * ref.std() * math.sqrt((kurt + 2) / (4 * N))
    assert stats.kstest(d, ref.cdf).statistic < KS_CRIT
    # and it is not the untruncated normal
    assert stats.kstest(d, stats.norm(mu, sigma).cdf).statistic > KS_CRIT


@pytest.mark.parametrize("k", [1, 2, 3])
def test_corruption_flips_exactly_k_bits(k: int) -> None:
    p = FaultPipeline([Corruption(1.0, k)], seed=k)
    rng = random.Random(11)
    hit = np.zeros(64, dtype=int)
    for i in range(3_000):
        dlc = rng.randint(1, 8)
        msg = can.Message(
            arbitration_id=0x123, data=bytes(rng.randrange(256) for _ in range(dlc)), is_extended_id=False
        )
        before = bytes(msg.data)
        ((_t, out),) = p.process(msg, i)
        assert bytes(msg.data) == before  # the input is not mutated
        assert (out.arbitration_id, out.dlc, len(out.data)) == (0x123, dlc, dlc)
        diff = int.from_bytes(bytes(a ^ b for a, b in zip(before, out.data, strict=True)), "little")
        assert diff.bit_count() == k
        if dlc == 8:
            hit += [(diff >> j) & 1 for j in range(64)]
    assert np.all(hit > 0)  # every bit of an 8-byte data field gets hit: the positions are random


def test_corruption_rate_and_empty_frames() -> None:
    p_c = 0.2
    p = FaultPipeline([Corruption(p_c, 2)], seed=8)
    changed = 0
    for t, msg in _frames(N):
        ((_, out),) = p.process(msg, t)
        changed += out.data != msg.data
    assert abs(changed / N - p_c) <= Z * math.sqrt(p_c * (1 - p_c) / N)
    empty = can.Message(arbitration_id=1, data=b"", is_extended_id=False)
    remote = can.Message(arbitration_id=2, is_remote_frame=True, dlc=4, is_extended_id=False)
    q = FaultPipeline([Corruption(1.0, 3)])
    assert q.process(empty, 0) == [(0, empty)] and q.process(remote, 0) == [(0, remote)]


def test_reorder_holds_behind_the_next_frame() -> None:
    """Each hold ends with the next frame of the stream (which is never held itself), so frames come
    in cycles of 1 (no hold, 1-p) or 2 (hold, p): holds / cycles estimates p, binomially."""
    p_r = 0.3
    p = FaultPipeline([Reorder(p_r, max_hold_us=50_000)], seed=9)
    order: list[int] = []
    idx = {}
    holds = 0
    for i, (t, msg) in enumerate(_frames(N)):
        idx[id(msg)] = i
        out = p.process(msg, t)
        if not out:
            holds += 1
        for d, m in out:
            assert d == t  # a released frame comes right behind the one that released it
            order.append(idx[id(m)])
    assert p.next_deadline_us() in (None, (N - 1) * PERIOD_US + 50_000)
    for _, m in p.poll(10**12):
        order.append(idx[id(m)])
    assert sorted(order) == list(range(N))  # nothing lost, nothing added
    swaps = sum(1 for a, b in itertools.pairwise(order) if a == b + 1)
    assert swaps == holds or swaps == holds - 1  # the last hold may be released by the deadline
    cycles = N - holds
    assert abs(holds / cycles - p_r) <= Z * math.sqrt(p_r * (1 - p_r) / cycles)


def test_reorder_deadline_release() -> None:
    p = FaultPipeline([Reorder(1.0, max_hold_us=5_000)])
    a = can.Message(arbitration_id=0x10, data=b"a")
    assert p.process(a, 1_000) == []
    assert p.next_deadline_us() == 6_000
    assert p.poll(5_999) == []
    assert p.poll(6_000) == [(6_000, a)]
    assert p.next_deadline_us() is None


def _valve_frames(n: int) -> list[can.Message]:
    frames = []
    for i in range(n):
        data = codec.encode_valve_command(0.001 * (i % 50), (i + 1) % 16)
        frames.append(
            can.Message(arbitration_id=codec.message(codec.VALVE_COMMAND).frame_id, data=data, is_extended_id=False)
        )
    return frames


def _check_all(
    frames: list[can.Message], p: FaultPipeline
) -> list[tuple[codec.DecodedFrame, can.Message, can.Message]]:
    rx = codec.Receiver()
    out = []
    for i, f in enumerate(frames):
        ((_, g),) = p.process(f, i * PERIOD_US)
        out.append((rx.decode(g.arbitration_id, bytes(g.data)), f, g))
    return out


def _crc_collides(frame: can.Message) -> bool:
    return codec.compute_crc(codec.VALVE_COMMAND, bytes(frame.data)) == frame.data[0]


@pytest.mark.parametrize("recrc", [False, True])
def test_frozen_counter(recrc: bool) -> None:
    """Frames entering in [10, 20) ms repeat the counter of frame 9. Without recrc the stale CRC
    catches them; with recrc only the counter check can (REPEATED)."""
    p = FaultPipeline([FrozenCounter(1.0, recrc, Scope(None, (10_000, 20_000)))])
    res = _check_all(_valve_frames(40), p)
    frozen = res[9][2].data[1] & 0x0F
    for i, (dec, orig, got) in enumerate(res):
        if 10 <= i < 20:
            assert got.data[1] & 0x0F == frozen and got.data[2:] == orig.data[2:]
            assert dec.status == (codec.RxStatus.REPEATED if recrc or _crc_collides(got) else codec.RxStatus.CRC_ERROR)
        elif i == 20:  # the sender's own counter again: 11 steps after the frozen value
            assert got.data == orig.data
            assert dec.status == codec.RxStatus.WRONG_SEQUENCE
        elif i > 0:
            assert got.data == orig.data and dec.status == codec.RxStatus.OK


def test_skipped_counter_with_recrc_seen_as_lost_frames() -> None:
    """A skipped counter (previous + s, s in 2..3 <= E2EMaxDeltaCounter 3 of ValveCommand) with a
    recomputed CRC passes the CRC check and reads as s-1 lost frames."""
    p = FaultPipeline([SkippedCounter(0.1, 3, recrc=True)], seed=12)
    res = _check_all(_valve_frames(2_000), p)
    seen = set()
    skipped = 0
    for i, (dec, orig, got) in enumerate(res[1:], start=1):
        if got.data[1] != orig.data[1]:
            skipped += 1
            s = ((got.data[1] & 0x0F) - (res[i - 1][2].data[1] & 0x0F)) % 16
            assert 2 <= s <= 3 and got.data[2:] == orig.data[2:]
            assert dec.status == codec.RxStatus.OK_SOME_LOST and dec.lost == s - 1
            seen.add(s)
    assert seen == {2, 3}
    n = len(res) - 1
    assert abs(skipped / n - 0.1) <= Z * math.sqrt(0.1 * 0.9 / n)


def test_skipped_counter_without_recrc_fails_the_crc() -> None:
    p = FaultPipeline([SkippedCounter(0.2, 6)], seed=13)
    crc_errors = 0
    for dec, orig, got in _check_all(_valve_frames(500), p):
        if got.data != orig.data:
            assert got.data[0] == orig.data[0]  # the CRC byte is left stale
            if not _crc_collides(got):  # a CRC-8 misses about 1 in 256 such changes
                assert dec.status == codec.RxStatus.CRC_ERROR
                crc_errors += 1
    assert crc_errors >= 80  # of about 100 skipped frames


def test_counter_fault_recrc_leaves_unknown_ids_alone() -> None:
    p = FaultPipeline([FrozenCounter(1.0, recrc=True)])
    a = can.Message(arbitration_id=0x555, data=bytes([0xAA, 0x01, 0, 0, 0, 0, 0, 0]))
    b = can.Message(arbitration_id=0x555, data=bytes([0xAA, 0x02, 0, 0, 0, 0, 0, 0]))
    p.process(a, 0)
    ((_, g),) = p.process(b, 1)
    assert bytes(g.data) == bytes([0xAA, 0x01, 0, 0, 0, 0, 0, 0])


def test_bus_off_window() -> None:
    p = FaultPipeline([BusOff(Scope(frozenset({0x100}), (5_000, 8_000)))])
    for t, msg in _frames(20, ids=(0x100, 0x200)):
        dropped = msg.arbitration_id == 0x100 and 5_000 <= t < 8_000
        assert p.process(msg, t) == ([] if dropped else [(t, msg)])


def test_foreign_traffic_load() -> None:
    """Load = sum(bits)/(bitrate T). Frames come every bits/(load R) * E (E ~ Exp(1)), so
    load_hat / load = sum(b) / sum(b E): relative variance E[b^2]/E[b]^2 / n (delta method)."""
    load, bitrate, t_us = 0.3, 500_000, 10_000_000
    p = FaultPipeline([ForeignTraffic(load, bitrate, (0x400, 0x7FF))], seed=14)
    frames = p.foreign(0, t_us)
    bits = np.array([codec.frame_bits(m.arbitration_id, bytes(m.data)) for _, m in frames], dtype=float)
    measured = bits.sum() / (bitrate * t_us * 1e-6)
    rel_sigma = math.sqrt(float(np.mean(bits**2)) / float(np.mean(bits)) ** 2 / len(bits))
    assert abs(measured / load - 1) <= Z * rel_sigma
    times = [t for t, _ in frames]
    assert times == sorted(times) and times[0] >= 0 and times[-1] < t_us
    assert all(0x400 <= m.arbitration_id <= 0x7FF and not m.is_extended_id for _, m in frames)
    assert {m.dlc for _, m in frames} == set(range(9))


def test_foreign_traffic_does_not_depend_on_chunking_and_respects_its_window() -> None:
    models = [ForeignTraffic(0.2, scope=Scope(None, (100_000, 600_000))), Babble(1_000.0, 0x001, 4)]
    whole = FaultPipeline(models, seed=15).foreign(0, 1_000_000)
    p = FaultPipeline(models, seed=15)
    rng = random.Random(1)
    cut, t = [], 0
    while t < 1_000_000:
        t1 = min(1_000_000, t + rng.randint(1, 50_000))
        cut.extend(p.foreign(t, t1))
        t = t1
    assert [(t, m.arbitration_id, bytes(m.data)) for t, m in whole] == [
        (t, m.arbitration_id, bytes(m.data)) for t, m in cut
    ]
    foreign = [t for t, m in whole if m.arbitration_id != 0x001]
    assert foreign and min(foreign) >= 100_000 and max(foreign) < 600_000
    with pytest.raises(ValueError, match="time went back"):
        p.foreign(0, 10)


def test_babbling_idiot_rate_and_window() -> None:
    p = FaultPipeline([Babble(2_000.0, 0x002, 8, Scope(None, (250_000, 750_000)))], seed=16)
    frames = p.foreign(0, 1_000_000)
    assert len(frames) == 1_000  # 0.5 s at 2 kHz
    assert [t for t, _ in frames] == [250_000 + 500 * k for k in range(1_000)]
    assert {(m.arbitration_id, bytes(m.data)) for _, m in frames} == {(0x002, bytes(frames[0][1].data))}
    assert frames[0][1].dlc == 8


def _all_models(seed: int) -> FaultPipeline:
    return FaultPipeline.from_kwargs(
        {
            "loss": 0.05,
            "burst_p_gb": 0.01,
            "burst_p_bg": 0.3,
            "corrupt": 0.05,
            "corrupt_bits": 2,
            "duplicate": 0.05,
            "latency_ms": 1.0,
            "latency_sigma_ms": 0.3,
            "reorder": 0.05,
            "skip": 0.05,
            "freeze": 0.05,
            "recrc": True,
            "foreign_load": 0.1,
            "babble_hz": 100,
        },
        seed,
    )


def _trace(p: FaultPipeline, ids: tuple[int, ...]) -> list[tuple[int, int, bytes]]:
    out = []
    for t, msg in _frames(3_000, ids):
        out += [(d, m.arbitration_id, bytes(m.data)) for d, m in p.process(msg, t)]
    out += [(d, m.arbitration_id, bytes(m.data)) for d, m in p.poll(10**12)]
    out += [(d, m.arbitration_id, bytes(m.data)) for d, m in p.foreign(0, 3_000_000)]
    return out


def test_same_seed_same_faults_other_seed_other_faults() -> None:
    ids = (0x100, 0x110)
    assert _trace(_all_models(1), ids) == _trace(_all_models(1), ids)
    assert _trace(_all_models(1), ids) != _trace(_all_models(2), ids)


def test_streams_draw_independently() -> None:
    """The faults stream 0x100 sees do not change when another stream's traffic is interleaved."""
    base = list(_frames(3_000))

    def run_100(with_other: bool) -> list[tuple[int, bytes]]:
        p = _all_models(3)
        out = []
        for t, msg in base:
            out += [(d, bytes(m.data)) for d, m in p.process(msg, t)]
            if with_other:
                other = can.Message(arbitration_id=0x300, data=bytes(msg.data), is_extended_id=False)
                out += [(-1, b"") for _ in p.process(other, t + 500)]
        out += [(d, bytes(m.data)) for d, m in p.poll(10**12) if m.arbitration_id == 0x100]
        return [o for o in out if o[0] >= 0]

    alone, mixed = run_100(False), run_100(True)
    assert alone == mixed and len(alone) != len(base)  # same faults, and there were some


# --------------------------------------------------------------------------- keyword validation


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"loss": 1.5}, "loss = 1.5"),
        ({"loss": "abc"}, "loss = 'abc'"),
        ({"los": 0.1}, "unknown fault parameter los = 0.1"),
        ({"latency_ms": -1}, "latency_ms = -1"),
        ({"corrupt": 0.1, "corrupt_bits": 4}, "corrupt_bits = 4"),
        ({"corrupt_bits": 2}, "corrupt_bits = 2: has no effect"),
        ({"burst_p_gb": 0.1}, "burst_p_bg is missing"),
        ({"burst_p_gb": 0.1, "burst_p_bg": 0}, "burst_p_bg = 0"),
        ({"loss": 0.1, "loss_ids": [0x100, -3]}, "loss_ids = -3"),
        ({"loss": 0.1, "loss_window_s": (2.0, 1.0)}, "loss_window_s = (2.0, 1.0)"),
        ({"latency_uniform_ms": (1, 2), "latency_sigma_ms": 1}, "exclude each other"),
        ({"skip": 0.1, "skip_max": 1}, "skip_max = 1"),
        ({"recrc": True}, "recrc = True: has no effect"),
        ({"foreign_load": 2}, "foreign_load = 2"),
        ({"babble_hz": 10, "babble_id": 0x800}, "babble_id = 2048"),
    ],
)
def test_bad_parameters_are_named(kwargs: dict[str, Any], needle: str) -> None:
    with pytest.raises(FaultConfigError) as exc:
        parse_fault_kwargs(kwargs)
    assert needle in str(exc.value) and "\n" not in str(exc.value)


def test_kwargs_accept_config_file_strings() -> None:
    """python-can config files give strings: ids, windows and numbers parse from them."""
    (loss,) = parse_fault_kwargs({"loss": "0.25", "loss_ids": "0x100,0x110", "loss_window_s": "1.5,2"})
    assert isinstance(loss, Loss)
    assert loss.p == 0.25 and loss.scope == Scope(frozenset({0x100, 0x110}), (1_500_000, 2_000_000))


# =========================================================================== the python-can interface


def test_registered_as_python_can_interface() -> None:
    assert can.interfaces.BACKENDS["aseha_fault"] == ("ecu_emulator.canbus.faultbus", "FaultBus")
    bus = can.Bus(interface="aseha_fault", channel=_channel(), inner="virtual")
    try:
        assert isinstance(bus, FaultBus) and isinstance(bus.inner, can.interfaces.virtual.VirtualBus)
    finally:
        bus.shutdown()


def test_bad_parameter_through_can_bus() -> None:
    with pytest.raises(FaultConfigError, match=r"loss = 1\.5"):
        can.Bus(interface="aseha_fault", channel=_channel(), inner="virtual", loss=1.5)
    with pytest.raises(FaultConfigError, match="direction = 'up'"):
        can.Bus(interface="aseha_fault", channel=_channel(), direction="up")


def _channel() -> str:
    return f"faultbus-{uuid.uuid4().hex}"


BusFactory = Callable[..., can.BusABC]


def _plain(channel: str, **kw: Any) -> can.BusABC:
    return can.Bus(interface="virtual", channel=channel, ignore_config=True, **kw)


def _wrapped(channel: str, **kw: Any) -> can.BusABC:
    return can.Bus(interface="aseha_fault", channel=channel, inner="virtual", ignore_config=True, inner_kwargs=kw)


class TestBackToBack:
    """python-can's back2back test shape, run against the plain ``virtual`` bus and against
    ``aseha_fault`` wrapping ``virtual`` with every fault off: they must behave the same."""

    TIMEOUT = 2.0

    @pytest.fixture(params=["virtual", "aseha_fault"])
    def make(self, request: pytest.FixtureRequest) -> Iterator[BusFactory]:
        factory = _plain if request.param == "virtual" else _wrapped
        opened: list[can.BusABC] = []

        def make(channel: str, **kw: Any) -> can.BusABC:
            bus = factory(channel, **kw)
            opened.append(bus)
            return bus

        yield make
        for bus in opened:
            bus.shutdown()

    @pytest.fixture
    def pair(self, make: BusFactory) -> tuple[can.BusABC, can.BusABC]:
        ch = _channel()
        return make(ch), make(ch)

    def _check(self, got: can.Message | None, sent: can.Message) -> None:
        assert got is not None
        assert got.arbitration_id == sent.arbitration_id
        assert got.is_extended_id == sent.is_extended_id
        assert got.is_remote_frame == sent.is_remote_frame
        assert got.is_error_frame == sent.is_error_frame
        assert got.is_fd == sent.is_fd
        assert got.bitrate_switch == sent.bitrate_switch
        assert got.dlc == sent.dlc
        if not sent.is_remote_frame:
            assert bytes(got.data) == bytes(sent.data)

    def _send_and_receive(self, pair: tuple[can.BusABC, can.BusABC], msg: can.Message) -> None:
        bus1, bus2 = pair
        bus1.send(msg)
        self._check(bus2.recv(self.TIMEOUT), msg)
        assert bus1.recv(0) is None  # no own messages by default
        msg.arbitration_id += 1
        bus2.send(msg)
        self._check(bus1.recv(self.TIMEOUT), msg)

    def test_no_message(self, pair: tuple[can.BusABC, can.BusABC]) -> None:
        assert pair[0].recv(0) is None
        t = time.monotonic()
        assert pair[0].recv(0.05) is None
        assert time.monotonic() - t >= 0.045  # python-can: recv(timeout) waits the timeout

    def test_standard_message(self, pair: tuple[can.BusABC, can.BusABC]) -> None:
        self._send_and_receive(
            pair, can.Message(is_extended_id=False, arbitration_id=0x100, data=[1, 2, 3, 4, 5, 6, 7, 8])
        )

    def test_extended_message(self, pair: tuple[can.BusABC, can.BusABC]) -> None:
        self._send_and_receive(
            pair, can.Message(is_extended_id=True, arbitration_id=0x123456, data=[10, 11, 12, 13, 14, 15, 16, 17])
        )

    def test_remote_message(self, pair: tuple[can.BusABC, can.BusABC]) -> None:
        self._send_and_receive(
            pair, can.Message(is_extended_id=False, arbitration_id=0x200, is_remote_frame=True, dlc=4)
        )

    def test_error_frame(self, pair: tuple[can.BusABC, can.BusABC]) -> None:
        self._send_and_receive(pair, can.Message(arbitration_id=0x0, is_error_frame=True))

    @pytest.mark.parametrize("dlc", range(9))
    def test_every_dlc(self, pair: tuple[can.BusABC, can.BusABC], dlc: int) -> None:
        self._send_and_receive(pair, can.Message(is_extended_id=False, arbitration_id=0x300, data=list(range(dlc))))

    def test_timestamps(self, make: BusFactory) -> None:
        ch = _channel()
        tx, rx = make(ch), make(ch)
        before = time.time()
        tx.send(can.Message(arbitration_id=1))
        got = rx.recv(self.TIMEOUT)
        after = time.time()
        assert got is not None and before <= got.timestamp <= after
        keep_tx, keep_rx = make(ch, preserve_timestamps=True), make(ch)
        keep_tx.send(can.Message(arbitration_id=2, timestamp=1234.5))
        got = keep_rx.recv(self.TIMEOUT)
        assert got is not None and got.timestamp == 1234.5

    def test_recv_none_blocks_until_a_frame(self, pair: tuple[can.BusABC, can.BusABC]) -> None:
        bus1, bus2 = pair
        timer = threading.Timer(0.05, bus1.send, args=(can.Message(arbitration_id=0x42),))
        timer.start()
        got = bus2.recv(None)
        timer.join()
        assert got is not None and got.arbitration_id == 0x42

    def test_order_and_content_of_many_frames(self, pair: tuple[can.BusABC, can.BusABC]) -> None:
        bus1, bus2 = pair
        sent = [
            can.Message(arbitration_id=i % 0x800, data=i.to_bytes(4, "little"), is_extended_id=False)
            for i in range(500)
        ]
        for m in sent:
            bus1.send(m)
        got = [bus2.recv(self.TIMEOUT) for _ in sent]
        assert [(g.arbitration_id, bytes(g.data)) for g in got if g is not None] == [
            (m.arbitration_id, bytes(m.data)) for m in sent
        ]
        assert bus2.recv(0) is None

    def test_filters(self, pair: tuple[can.BusABC, can.BusABC]) -> None:
        bus1, bus2 = pair
        bus2.set_filters([{"can_id": 0x123, "can_mask": 0x7FF, "extended": False}])
        for i in (0x122, 0x123, 0x124, 0x123):
            bus1.send(can.Message(arbitration_id=i, is_extended_id=False))
        assert [m.arbitration_id for m in iter(lambda: bus2.recv(0.1), None)] == [0x123, 0x123]

    def test_receive_own_messages(self, make: BusFactory) -> None:
        bus = make(_channel(), receive_own_messages=True)
        bus.send(can.Message(arbitration_id=0x77))
        got = bus.recv(self.TIMEOUT)
        assert got is not None and got.arbitration_id == 0x77

    def test_fileno_absent(self, pair: tuple[can.BusABC, can.BusABC]) -> None:
        with pytest.raises(NotImplementedError):
            pair[0].fileno()

    def test_state_protocol_info(self, pair: tuple[can.BusABC, can.BusABC]) -> None:
        bus = pair[0]
        assert bus.state == can.BusState.ACTIVE
        assert bus.protocol == can.CanProtocol.CAN_20
        assert isinstance(bus.channel_info, str) and bus.channel_info

    def test_send_periodic(self, pair: tuple[can.BusABC, can.BusABC]) -> None:
        bus1, bus2 = pair
        task = bus1.send_periodic(can.Message(arbitration_id=0x55), period=0.01)
        try:
            got = [bus2.recv(self.TIMEOUT) for _ in range(3)]
        finally:
            task.stop()
        assert all(g is not None and g.arbitration_id == 0x55 for g in got)

    def test_shutdown(self, make: BusFactory) -> None:
        bus = make(_channel())
        bus.shutdown()
        bus.shutdown()  # idempotent
        with pytest.raises(can.CanOperationError):
            bus.send(can.Message(arbitration_id=1))
        with pytest.raises(can.CanOperationError):
            bus.recv(0)


# --------------------------------------------------------------------------- wall-time behaviour


@pytest.fixture
def buses() -> Iterator[Callable[..., can.BusABC]]:
    opened: list[can.BusABC] = []

    def open_(interface: str, channel: str, **kw: Any) -> can.BusABC:
        bus = can.Bus(interface=interface, channel=channel, ignore_config=True, **kw)
        opened.append(bus)
        return bus

    yield open_
    for bus in opened:
        bus.shutdown()


def test_rx_delay_not_before_due_and_timestamp_shifted(buses: Callable[..., can.BusABC]) -> None:
    ch = _channel()
    rx = buses("aseha_fault", ch, latency_ms=300)
    tx = buses("virtual", ch, preserve_timestamps=True)
    t_send = time.monotonic()
    tx.send(can.Message(arbitration_id=0x10, timestamp=100.0))
    assert rx.recv(0) is None  # not receivable before its due time
    got = rx.recv(10.0)
    arrived = time.monotonic()
    assert got is not None and got.arbitration_id == 0x10
    assert arrived - t_send >= 0.300 - 1e-5
    assert got.timestamp == pytest.approx(100.3, abs=1e-9)


def test_rx_delay_keeps_order(buses: Callable[..., can.BusABC]) -> None:
    ch = _channel()
    rx = buses("aseha_fault", ch, latency_ms=20)
    tx = buses("virtual", ch)
    t_send = time.monotonic()
    for i in range(50):
        tx.send(can.Message(arbitration_id=i))
    got = [rx.recv(10.0) for _ in range(50)]
    assert time.monotonic() - t_send >= 0.020 - 1e-5
    assert [g.arbitration_id for g in got if g is not None] == list(range(50))
    stamps = [g.timestamp for g in got if g is not None]
    assert stamps == sorted(stamps)


def test_rx_positive_timeout_expires_before_a_late_frame(buses: Callable[..., can.BusABC]) -> None:
    ch = _channel()
    rx = buses("aseha_fault", ch, latency_ms=2_000)
    tx = buses("virtual", ch)
    tx.send(can.Message(arbitration_id=0x11))
    t = time.monotonic()
    assert rx.recv(0.05) is None
    assert time.monotonic() - t >= 0.045


def test_rx_reorder_and_release_by_deadline(buses: Callable[..., can.BusABC]) -> None:
    ch = _channel()
    rx = buses("aseha_fault", ch, reorder=1.0, reorder_max_ms=50)
    tx = buses("virtual", ch)
    t_send = time.monotonic()
    for b in (1, 2, 3):
        tx.send(can.Message(arbitration_id=0x20, data=[b]))
    got = [rx.recv(5.0) for _ in range(3)]
    assert [g.data[0] for g in got if g is not None] == [2, 1, 3]  # 1 held behind 2; 3 held, then released
    assert time.monotonic() - t_send >= 0.050 - 1e-5


def test_rx_loss_and_corruption(buses: Callable[..., can.BusABC]) -> None:
    ch = _channel()
    lossy = buses("aseha_fault", ch, loss=1.0)
    flip = buses("aseha_fault", ch, corrupt=1.0, corrupt_bits=3, seed=4)
    tx = buses("virtual", ch)
    tx.send(can.Message(arbitration_id=0x30, data=bytes(8)))
    got = flip.recv(5.0)
    assert got is not None and sum(b.bit_count() for b in got.data) == 3
    assert lossy.recv(0.05) is None


def test_tx_delay_and_shutdown_drops_pending(buses: Callable[..., can.BusABC]) -> None:
    ch = _channel()
    tx = buses("aseha_fault", ch, direction="tx", latency_ms=200)
    rx = buses("virtual", ch)
    t_send = time.monotonic()
    tx.send(can.Message(arbitration_id=0x40))
    assert rx.recv(0) is None
    got = rx.recv(10.0)
    assert got is not None and got.arbitration_id == 0x40
    assert time.monotonic() - t_send >= 0.200 - 1e-5
    assert isinstance(tx, FaultBus) and tx._thread is not None and tx._thread.is_alive()
    tx.send(can.Message(arbitration_id=0x41))  # still pending at shutdown
    tx.shutdown()
    assert not tx._thread.is_alive()
    assert rx.recv(0.4) is None


def test_tx_without_delay_is_sent_at_once(buses: Callable[..., can.BusABC]) -> None:
    ch = _channel()
    tx = buses("aseha_fault", ch, direction="tx", duplicate=1.0)
    rx = buses("virtual", ch)
    tx.send(can.Message(arbitration_id=0x43, data=[7]))
    assert [m.arbitration_id for m in (rx.recv(0), rx.recv(0))] == [0x43, 0x43]  # no thread needed
    assert isinstance(tx, FaultBus) and tx._thread is None


def test_both_directions(buses: Callable[..., can.BusABC]) -> None:
    ch = _channel()
    node = buses("aseha_fault", ch, direction="both", loss=1.0, loss_ids=[0x50])
    peer = buses("virtual", ch)
    node.send(can.Message(arbitration_id=0x50))
    node.send(can.Message(arbitration_id=0x51))
    peer.send(can.Message(arbitration_id=0x50))
    peer.send(can.Message(arbitration_id=0x52))
    assert [m.arbitration_id for m in iter(lambda: peer.recv(0.05), None)] == [0x51]
    assert [m.arbitration_id for m in iter(lambda: node.recv(0.05), None)] == [0x52]


def test_bus_off_window_in_wall_time(buses: Callable[..., can.BusABC]) -> None:
    ch = _channel()
    rx = buses("aseha_fault", ch, busoff_window_s=(0.0, 0.3))
    tx = buses("virtual", ch)
    assert isinstance(rx, FaultBus)
    tx.send(can.Message(arbitration_id=0x60))
    assert rx.recv(0.05) is None
    while rx.now_us() < 300_000:
        time.sleep(0.01)
    tx.send(can.Message(arbitration_id=0x61))
    got = rx.recv(5.0)
    assert got is not None and got.arbitration_id == 0x61


def test_babbling_idiot_in_wall_time(buses: Callable[..., can.BusABC]) -> None:
    """Frames are never delivered before their due time, so at most rate * elapsed + 1 arrive."""
    ch = _channel()
    rx = buses("aseha_fault", ch, babble_hz=200, babble_id=0x001)
    assert isinstance(rx, FaultBus)
    got = []
    while rx.now_us() < 250_000:
        m = rx.recv(0.1)
        if m is not None:
            got.append(m)
    elapsed = rx.now_us() * 1e-6
    assert 1 <= len(got) <= 200 * elapsed + 1
    assert {m.arbitration_id for m in got} == {0x001}
    stamps = [m.timestamp for m in got]
    assert stamps == sorted(stamps)


def test_foreign_traffic_in_wall_time_tx(buses: Callable[..., can.BusABC]) -> None:
    """Foreign traffic with direction tx is sent on the inner bus for the other nodes to see."""
    ch = _channel()
    node = buses("aseha_fault", ch, direction="tx", foreign_load=0.05, foreign_id_range=(0x600, 0x6FF))
    peer = buses("virtual", ch)
    got = []
    while len(got) < 20 and (m := peer.recv(2.0)) is not None:
        got.append(m)
    assert len(got) == 20 and all(0x600 <= m.arbitration_id <= 0x6FF and 0 <= m.dlc <= 8 for m in got)
    node.shutdown()


def test_inner_kwargs_prefixed_and_forwarded(buses: Callable[..., can.BusABC]) -> None:
    ch = _channel()
    a = buses("aseha_fault", ch, inner_receive_own_messages=True, loss=0.0)
    a.send(can.Message(arbitration_id=0x70))
    got = a.recv(2.0)
    assert got is not None and got.arbitration_id == 0x70
    # python-can's generic keywords (the CLI tools always pass single_handle) reach the inner bus
    b = buses("aseha_fault", ch, preserve_timestamps=True, single_handle=True, latency_ms=1, direction="tx")
    c = buses("virtual", ch)
    b.send(can.Message(arbitration_id=0x71, timestamp=5.0))
    got = c.recv(2.0)
    assert got is not None and got.timestamp == 5.0


def test_rx_recv_none_waits_for_a_delayed_frame(buses: Callable[..., can.BusABC]) -> None:
    ch = _channel()
    rx = buses("aseha_fault", ch, latency_ms=100, latency_uniform_ms=(0, 20), seed=2)
    tx = buses("virtual", ch)
    t_send = time.monotonic()
    tx.send(can.Message(arbitration_id=0x12))
    got = rx.recv(None)
    assert got is not None and got.arbitration_id == 0x12
    assert time.monotonic() - t_send >= 0.100 - 1e-5
