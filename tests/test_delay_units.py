"""Pieces of the delay-aware ECU on their own: slot placement, the command echo's encoding, the
command history's delay estimate and applied-input segments, the compensator's estimator."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ecu_emulator.bench.ecu_node import slot_of
from ecu_emulator.canbus import codec
from ecu_emulator.ecu.mil import fast_estimator as fe
from ecu_emulator.ecu.mil.timing import RING, Command, CommandHistory


@given(st.integers(0, 10**6), st.integers(0, 15))
def test_slot_of_is_the_newest_slot_with_that_counter(latest: int, back: int) -> None:
    k = latest - back
    if k < 0:
        return
    assert slot_of((k + 1) % 16, latest) == k


def test_cmd_age_encoding() -> None:
    assert codec.cmd_age_raw(None) == codec.CMD_AGE_UNKNOWN
    assert codec.cmd_age_us(codec.CMD_AGE_UNKNOWN) is None
    for age in range(0, 1856):
        raw = codec.cmd_age_raw(age)
        back = codec.cmd_age_us(raw)
        assert back is not None and abs(back - age) <= 64  # rounded to its 128 us step
    assert codec.cmd_age_raw(1000) == 8  # a full period (ideal timing) is representable
    assert codec.cmd_age_raw(1856) == codec.CMD_AGE_UNKNOWN
    assert codec.cmd_age_raw(5000) == codec.CMD_AGE_UNKNOWN
    # the DBC carries it: encode/decode through PlantSensors
    data = codec.E2ESender(codec.PLANT_SENSORS).encode(
        {"x_L": 0.0, "P_p": 3e6, "P_r": 1e6, "CmdCounter": 9, "CmdAge": 7 * 128}, saturate=True
    )
    f = codec.Receiver().decode(codec.message(codec.PLANT_SENSORS).frame_id, data)
    assert f.accepted and int(f.signals["CmdCounter"]) == 9 and float(f.signals["CmdAge"]) == 896.0


def test_delay_measured_from_the_echo_and_predicted_for_new_commands() -> None:
    T = 1000
    h = CommandHistory(T, d0_us=500, compensate=True)
    assert h.dhat(0, 250) == 500  # nothing measured yet
    # commands for slots 0..4, released 230 us after each sample, applied 460 us after it
    for k in range(5):
        h.add(k, 0.001 * k, k * T + 230, h.dhat(k, k * T + 230))
    h.note_echo(5, 4, 540)  # sample 5: command of slot 4 in effect for 540 us
    assert [c.measured for c in h.cmds] == [False] * 4 + [True]
    assert h.cmds[-1].d_us == 460
    # a release 300 us late (the sample arrived late) gets a delay 300 us longer
    assert h.dhat(5, 5 * T + 530) == 760
    assert h.dhat(5, 5 * T + 230) == 460
    # without compensation every delay is 0
    off = CommandHistory(T, 500, compensate=False)
    off.add(0, 0.1, 230, 0)
    assert off.dhat(1, 1230) == 0 and off.cmds[0].d_us == 0


def test_segments_follow_the_applied_commands() -> None:
    T = 1000
    h = CommandHistory(T, 500, True)
    h.add(0, 1.0, 230, 460)  # applied at s_0 + 460
    h.add(1, 2.0, 1230, 460)  # at s_1 + 460
    # seen from slot 1, [-1000, 0] = [s_0, s_1]: before the first command its value is taken
    assert h.segments(1, -1000, 0) == [(460, 1.0), (540, 1.0)]
    assert h.segments(1, 0, 1000) == [(460, 1.0), (540, 2.0)]
    # commands applied in the order sent: a later one predicted earlier waits for its predecessor
    h.add(2, 3.0, 2230, -700)
    assert h.segments(2, 0, 1000) == [(1000, 3.0)]
    assert sum(n for n, _ in h.segments(1, 123, 4567)) == 4567 - 123


class _OnePass:
    """The command history by its definitions, each one pass over the commands in the order
    sent (nothing kept between calls): what ``CommandHistory`` must do."""

    def __init__(self, T_us: int, d0_us: int) -> None:
        self.T_us, self.d0_us = T_us, d0_us
        self.cmds: list[Command] = []

    def dhat(self, src: int, r_us: int) -> int:
        m = next((c for c in reversed(self.cmds) if c.measured), None)
        return self.d0_us if m is None else max(0, m.d_us + (r_us - m.r_us) - (src - m.src) * self.T_us)

    def note_echo(self, k: int, src: int | None, age_us: int | None) -> None:
        T = self.T_us
        if src is not None and age_us is not None:
            for c in self.cmds:
                if c.src == src:  # the first one sent for that slot
                    c.d_us, c.measured = (k - c.src) * T - age_us, True
                    break
        for c in self.cmds:
            if not c.measured:
                c.d_us = self.dhat(c.src, c.r_us)
                if src is not None and c.src > src:
                    c.d_us = max(c.d_us, (k - c.src) * T + 1)

    def add(self, src: int, u: float, r_us: int, d_us: int) -> None:
        self.cmds = [*self.cmds, Command(src, u, r_us, d_us, False)][-RING:]

    def segments(self, k: int, t0: int, t1: int) -> list[tuple[int, float]]:
        """Each command takes effect at s_src + d_us or, if that is earlier, with its predecessor."""
        if not self.cmds:
            return [(t1 - t0, 0.0)]
        out: list[tuple[int, float]] = []
        u_cur, ta, prev = self.cmds[0].u, t0, None
        for c in self.cmds:
            p = (c.src - k) * self.T_us + c.d_us
            p = p if prev is None else max(p, prev)
            prev = p
            if p <= t0:
                u_cur = c.u
                continue
            if p >= t1:
                break
            if p > ta:
                out.append((p - ta, u_cur))
            u_cur, ta = c.u, p
        out.append((t1 - ta, u_cur))
        return out


@given(
    st.lists(
        st.tuples(st.sampled_from((0, 0, 1, 2)), st.integers(-3, 2), st.integers(-1500, 20000)),
        min_size=24,
        max_size=80,
    ),
    st.integers(-4000, 1000),
    st.integers(1, 4000),
)
def test_command_history_equals_one_pass_over_the_commands(ops: list[tuple[int, int, int]], t0: int, dur: int) -> None:
    """``CommandHistory`` keeps apply times, a count of the unmeasured commands and whether the
    slots ascend across ``add`` and ``note_echo``: after any sequence of them (slots out of order
    or repeated, delays negative, echoes of unknown age or of no command, more commands than the
    ring holds, the oldest one holding the next back) its commands, delay estimate and applied
    pieces are those of one pass over the commands."""
    h, ref = CommandHistory(1000, 500, compensate=True), _OnePass(1000, 500)
    k = 0
    for op, dk, us in ops:
        if op == 0:
            u = 0.001 * len(h.cmds) - 0.005
            for x in (h, ref):
                x.add(k + dk, u, k * 1000 + 230, us)
        elif op == 1:
            for x in (h, ref):
                x.note_echo(k, k + dk if dk > -3 else None, us if us >= 0 else None)
        else:
            k += 1
        assert h.cmds == ref.cmds
        assert h.dhat(k, k * 1000 + 230) == ref.dhat(k, k * 1000 + 230)
        assert h.segments(k, t0, t0 + dur) == ref.segments(k, t0, t0 + dur)


def test_a_command_dropped_from_the_ring_holds_none_back() -> None:
    T = 1000
    h = CommandHistory(T, 500, True)
    h.add(0, 9.0, 230, 20 * T)  # applied at s_20: it holds back the 15 sent after it
    for src in range(1, 16):
        h.add(src, float(src), src * T + 230, 460)
    assert h.segments(15, -T, 0) == [(T, 9.0)]
    h.add(16, 16.0, 16 * T + 230, 460)  # the ring is full: the command of slot 0 is dropped
    assert h.segments(15, -T, 0) == [(460, 13.0), (540, 14.0)]


@pytest.mark.parametrize("alpha,beta", [(-1.79e4, -1.2), (-1.5e4, -3.0), (-2.2e4, -0.5)])
@pytest.mark.parametrize("p", [100.0, 300.0, 600.0])
def test_estimator_gains_place_a_triple_pole(alpha: float, beta: float, p: float) -> None:
    l1, l2, l3 = fe.gains(alpha, beta, p)
    A = np.array([[-l1, 1.0, 0.0], [-l2, 0.0, 1.0], [-l3, alpha, beta]])
    poly = np.poly(A)
    assert np.allclose(poly, [1.0, 3 * p, 3 * p * p, p**3], rtol=1e-9)


def test_estimator_discretization_is_stable_over_the_envelope() -> None:
    """The held-innovation RK4 step of the estimator error: spectral radius < 1 at 1 ms for the
    model terms over the stroke (alpha_h, beta_h as eq. 6 gives them) and p = 300 rad/s."""
    from plant_sim.params import PlantParams
    from plant_sim.third_order import ThirdOrderModel

    model = ThirdOrderModel(PlantParams())
    T, p = 1e-3, 300.0
    worst = 0.0
    for x in np.linspace(-0.05, 0.05, 11):
        t = model.terms(float(x), 2.8e6, 1.0e6)
        g = fe.gains(t.alpha_h, t.beta_h, p)
        # one step applied to the unit error vectors (the error obeys the same step with b = 0, y = 0)
        M = np.zeros((3, 3))
        for j in range(3):
            e0 = np.eye(3)[j]
            # error e = x_true - x_est; with y = x_true the innovation is e[0]
            nxt = fe.rk4_step(tuple(e0), -e0[0], 0.0, t.alpha_h, t.beta_h, g, T)  # type: ignore[arg-type]
            M[:, j] = nxt
        worst = max(worst, float(max(abs(np.linalg.eigvals(M)))))
    assert worst < 1.0
