"""``PlantCPath``: the plant node's usual ValveCommand in C (``bench_plant_command``,
firmware/host/bench_plant_node.c): the frame's check, its alive counter and the plant's advance to
its arrival in one cffi call, on one node's ``CPlant`` and ``CPlantCodec``.

``plant_c_path`` gives it where the plant integrates in C with its profiles evaluated in C and its
codec is the C one, both on one binding of the host library. ``command`` then stands for
``CPlantCodec.decode_command`` followed by ``PlantNode.advance_to`` for a frame whose counter is
the one expected (E2E OK, nothing lost: the usual case), doing what they do after their C calls
(the codec's E2E state, the plant's state, time and start rate); for any other frame it changes
nothing and answers None, and the node takes its Python path. ``ASEHA_PLANT_NODE=py`` turns it
off; tests/test_plant_node_c.py shows both give the same runs.
"""

from __future__ import annotations

from typing import Any

from ecu_emulator.bench.plant_c import CPlant
from ecu_emulator.bench.plant_codec import _E2E_OK, Command, CPlantCodec
from ecu_emulator.canbus import codec
from ecu_emulator.options import env_choice
from plant_sim.plant import PlantLimitError

ENV = "ASEHA_PLANT_NODE"  # "auto" (default): the C path where it applies; "py": never


class PlantCPath:
    def __init__(self, plant: CPlant, pc: CPlantCodec) -> None:
        self.plant, self.pc = plant, pc
        ffi = plant._ffi
        self._f = pc.lib.bench_plant_command
        self._applied = 0  # BENCH_PLANT_CMD_APPLIED
        self._u = ffi.new("int32_t *")
        self._fields = ffi.new("uint8_t[3]")
        self._fields_bytes = ffi.buffer(self._fields)
        self._rx = pc._valve_rx

    def command(self, data: bytes, u_held: float, h: float, n: int) -> Command | None:
        """The ValveCommand ``data`` just arrived, with the plant advanced to then by ``n`` RK4
        steps of ``h`` under ``u_held`` (the step of the caller's advance_to, which does the
        node's part of its bookkeeping); None: not the usual case, nothing changed."""
        p, rx = self.plant, self._rx
        last = rx.last_valid_counter
        sb, tb, rate = p._sbuf, p._tbuf, p._rate
        if p.s is not p._s_out:  # CPlant.advance's load of the state, its twin
            sb[0:5] = p.s
        tb[0] = p.t
        if self._f(
            p._c,
            p._d,
            sb,
            tb,
            u_held,
            h,
            n,
            rate,
            data,
            len(data),
            -1 if last is None else (last + 1) % codec.COUNTER_MODULO,
            self._u,
            self._fields,
        ):
            return None
        # CPlantCodec.decode_command's delta-1 case, its twin
        mode, sc, ctr = self._fields_bytes[:]
        rx.last_valid_counter, rx.lost_data, rx.status = ctr, 0, _E2E_OK
        # CPlant.advance's end, its twin
        p.start_rate = tuple(rate)
        p.s = p._s_out = s = list(sb)
        p.t = t = tb[0]
        if abs(s[0]) > p._x_stroke:
            raise PlantLimitError(f"piston left its stroke: x_L = {s[0]:.4f} m at t = {t:.4f} s")
        return float(self._u[0] * self.pc._u_scale + self.pc._u_offset), mode, sc, 0


def plant_c_path(plant: object, pc: object) -> PlantCPath | None:
    """The C path for this plant and codec, or None where it does not apply (see the module doc)
    or ``ASEHA_PLANT_NODE=py`` asks for the Python path."""
    if env_choice(ENV, ("auto", "py")) == "py" or type(plant) is not CPlant or type(pc) is not CPlantCodec:
        return None
    lib: Any = pc.lib
    if plant._d is None or plant._ffi is not pc.ffi or not hasattr(lib, "bench_plant_command"):
        return None
    return PlantCPath(plant, pc)
