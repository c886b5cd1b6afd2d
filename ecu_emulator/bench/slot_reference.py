"""``SlotReference``: the reference trajectory at the sampling instants of a slot grid, computed
once per slot and kept in order, for whoever needs it at a slot: the ECU node's release (Python,
or its C path, which copies a window of it) and the bench's trace (x_d of a row).

Slot k's instant is ``grid_phase_us + k period_us`` (us); its reference is ``reference`` at that
instant in seconds, ``(grid_phase_us + k period_us) * 1e-6``: the very call, on the very double,
the node made before (``EcuNode``: ``reference(sample_us * 1e-6)``), so every value is the same.
Slots are computed ``chunk`` at a time, on the first request beyond the table.
"""

from __future__ import annotations

from collections.abc import Callable

from ecu_emulator.ecu.interface import Reference

CHUNK = 256  # slots computed per extension


class SlotReference:
    def __init__(
        self, reference: Callable[[float], Reference], grid_phase_us: int, period_us: int, chunk: int = CHUNK
    ) -> None:
        if period_us <= 0 or chunk <= 0:
            raise ValueError(f"period_us and chunk must be positive, got {period_us} and {chunk}")
        self.function = reference
        self.grid_phase_us, self.period_us, self.chunk = grid_phase_us, period_us, chunk
        self.refs: list[Reference] = []  # slot k's Reference at index k

    def __len__(self) -> int:
        """Slots computed so far."""
        return len(self.refs)

    def extend_to(self, k: int) -> None:
        """Compute the slots up to the end of the chunk holding slot ``k`` (``k`` >= 0)."""
        if k < 0:
            raise ValueError(f"no reference before slot 0 (slot {k})")
        n = len(self.refs)
        if k < n:
            return
        end = (k // self.chunk + 1) * self.chunk
        f, g, T = self.function, self.grid_phase_us, self.period_us
        self.refs.extend([f((g + j * T) * 1e-6) for j in range(n, end)])

    def at(self, k: int) -> Reference:
        """Slot ``k``'s reference (``k`` >= 0)."""
        if k >= len(self.refs) or k < 0:
            self.extend_to(k)
        return self.refs[k]

    def flat(self, k0: int, n: int) -> list[float]:
        """x, v, a, j of slots ``k0`` .. ``k0 + n - 1`` in turn (``k0`` >= 0)."""
        self.extend_to(k0 + n - 1)
        return [v for r in self.refs[k0 : k0 + n] for v in (r.x, r.v, r.a, r.j)]
