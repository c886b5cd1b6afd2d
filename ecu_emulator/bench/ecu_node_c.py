"""``CNodePath``: the ECU node's path from a received frame to its ValveCommand in C
(``bench_ecu_node_rx``, firmware/host/bench_ecu_node.c: one cffi call for the firmware's receive
check, the slot, the release, the echo, the task and the packing), bound to one node's SIL CAN
layer, SIL task and reference table.

``c_path`` gives it where the node's configuration is the one that path runs exactly as
``EcuNode``'s Python code does: the SIL task and the SIL CAN layer on one binding of the host
library (PIL's recording stand-ins are two other objects: not bound), released on arrival, no
compute time. The node still takes the Python path for everything else (see ``EcuNode``).
"""

from __future__ import annotations

from typing import Any

from ecu_emulator.bench.slot_reference import SlotReference
from ecu_emulator.ecu.interface import CanLayer, EcuAlgorithm
from ecu_emulator.ecu.sil.can_layer import Q_CMD_AGE, Q_P, Q_X, CCanLayer
from ecu_emulator.ecu.sil.task import SilEcu
from ecu_emulator.options import env_choice

ENV = "ASEHA_ECU_NODE"  # "auto" (default): the C path where it applies; "py": never


class CNodePath:
    def __init__(self, can: CCanLayer, algo: SilEcu, refs: SlotReference) -> None:
        fw = algo.fw
        self.ffi, self.refs, self.can = fw.ffi, refs, can
        m = fw.macros
        self.REJECTED, self.LATE, self.NO_REF = (
            m["BENCH_ECU_NODE_REJECTED"],
            m["BENCH_ECU_NODE_LATE"],
            m["BENCH_ECU_NODE_NO_REF"],
        )
        node: Any = self.ffi.new("bench_ecu_node_t *")
        node.period_us, node.grid_phase_us = refs.period_us, refs.grid_phase_us
        node.q_x, node.q_p, node.q_cmd_age = Q_X, Q_P, Q_CMD_AGE  # the DBC's, as CCanLayer scales them
        self.node = node
        self._window: Any = None  # the reference slots node.ref points into
        self.frame = self.ffi.new("uint8_t[8]")
        self.frame_bytes = self.ffi.buffer(self.frame)  # [:] is the frame as bytes
        self.rx = fw.lib.bench_ecu_node_rx
        self.args = (node, can.ecu, algo.ecu, algo.inp, algo.out)  # the first five arguments
        self.o, self.result = algo._o, algo.result

    def move_window(self, k0: int) -> None:
        """Point the C at the reference of slots ``k0`` .. ``k0 + refs.chunk - 1``."""
        n = self.refs.chunk
        self._window = self.ffi.new("double[]", self.refs.flat(k0, n))
        self.node.ref, self.node.k0, self.node.n_ref = self._window, k0, n


def c_path(can: CanLayer, algo: EcuAlgorithm, refs: SlotReference, release: str, compute_us: int) -> CNodePath | None:
    """The C path for a node of this configuration, or None where it does not apply (see the
    module doc) or ``ASEHA_ECU_NODE=py`` asks for the Python path."""
    if env_choice(ENV, ("auto", "py")) == "py" or release != "arrival" or compute_us != 0:
        return None
    if type(can) is not CCanLayer or type(algo) is not SilEcu:
        return None
    if can.lib is not algo.fw.lib or not hasattr(can.lib, "bench_ecu_node_rx"):
        return None
    return CNodePath(can, algo, refs)
