"""From a scenario's ``[[fault]]`` tables (``scenario.FaultSpec``) and a run's bus options to the
fault models of the bench: what each receiving node's pipeline does (``canbus.faults``) and what the
other nodes on the bus send (foreign traffic, babbling idiot: ``bench/foreign_node.py``).

Streams: a DBC message name acts on that message at its receiver (``PlantSensors`` at the ECU,
``ValveCommand`` at the plant); a node name (``ECU``, ``PLANT``) acts on every frame that node
receives, and for ``busoff`` takes the node off the bus: it receives nothing and no other node
hears the messages it sends (its frames still occupy the medium: the bench does not stop its
transmissions). Messages without a receiver on the bench (the status frames) are refused.

Each table becomes the keywords of the ``aseha_fault`` interface (``FAULT_KEYWORDS``, one model)
and through ``parse_fault_kwargs`` its model, so both paths share one validation. The models of
one receiver run in the canonical order of ``parse_fault_kwargs`` (bus-off, loss, burst loss,
frozen and skipped counter, corruption, duplicate, latency, reorder), tables of one kind in the
order they are written.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Final

from ecu_emulator.canbus import codec
from ecu_emulator.canbus.faults import (
    Babble,
    BurstLoss,
    BusOff,
    Corruption,
    Duplicate,
    FaultConfigError,
    FaultModel,
    ForeignTraffic,
    FrozenCounter,
    Latency,
    Loss,
    Reorder,
    SkippedCounter,
    parse_fault_kwargs,
)
from ecu_emulator.scenario import FaultSpec, ScenarioError

NODES: Final = ("ECU", "PLANT")

# kind -> (keyword prefix of the aseha_fault interface, {table parameter: keyword})
_KEYWORDS: Final[Mapping[str, tuple[str, Mapping[str, str]]]] = {
    "latency": ("latency", {"ms": "latency_ms", "uniform_ms": "latency_uniform_ms", "sigma_ms": "latency_sigma_ms"}),
    "jitter": ("latency", {"ms": "latency_ms", "uniform_ms": "latency_uniform_ms", "sigma_ms": "latency_sigma_ms"}),
    "loss": ("loss", {"p": "loss"}),
    "burst_loss": (
        "burst",
        {"p_gb": "burst_p_gb", "p_bg": "burst_p_bg", "loss_good": "burst_loss_good", "loss_bad": "burst_loss_bad"},
    ),
    "corruption": ("corrupt", {"p": "corrupt", "bits": "corrupt_bits"}),
    "duplicate": ("duplicate", {"p": "duplicate"}),
    "reorder": ("reorder", {"p": "reorder", "max_ms": "reorder_max_ms"}),
    "frozen_counter": ("freeze", {"p": "freeze", "recrc": "recrc"}),
    "skipped_counter": ("skip", {"p": "skip", "max_skip": "skip_max", "recrc": "recrc"}),
    "busoff": ("busoff", {}),
    "foreign": ("foreign", {"load": "foreign_load", "id_range": "foreign_id_range"}),
    "babble": ("babble", {"hz": "babble_hz", "id": "babble_id", "dlc": "babble_dlc"}),
}

_ORDER: Final = (BusOff, Loss, BurstLoss, FrozenCounter, SkippedCounter, Corruption, Duplicate, Latency, Reorder)


def canonical_order(models: Sequence[FaultModel]) -> list[FaultModel]:
    """Stages in the order ``parse_fault_kwargs`` applies them (stable), sources last."""

    def rank(m: FaultModel) -> int:
        for i, cls in enumerate(_ORDER):
            if isinstance(m, cls):
                return i
        return len(_ORDER)

    return sorted(models, key=rank)


@dataclass
class FaultPlan:
    """The fault models of one run: per receiving node, and the other nodes' traffic."""

    rx: dict[str, list[FaultModel]] = field(default_factory=lambda: {n: [] for n in NODES})
    sources: list[FaultModel] = field(default_factory=list)


def _senders_ids(node: str) -> frozenset[int]:
    return frozenset(m.frame_id for m in codec.DB.messages if node in m.senders)


def _stream(where: str, stream: str) -> tuple[str, frozenset[int] | None]:
    """(receiving node, ids or None for every id) of a stream name."""
    if stream.upper() in NODES:
        return stream.upper(), None
    try:
        msg = codec.message(stream)
    except codec.CodecError:
        known = ", ".join(m.name for m in codec.DB.messages)
        raise ScenarioError(
            f"{where}.stream: {stream!r} is not a DBC message ({known}) nor a node (ECU, PLANT)"
        ) from None
    receivers = [n for n in NODES if n in msg.receivers]
    if not receivers:
        raise ScenarioError(
            f"{where}.stream: {stream!r} has no receiver on the bench (its frames are for other listeners)"
        )
    return receivers[0], frozenset({msg.frame_id})


def spec_kwargs(spec: FaultSpec, ids: frozenset[int] | None, bitrate: int = codec.BITRATE) -> dict[str, object]:
    """The ``aseha_fault`` keywords of one table (one model)."""
    prefix, names = _KEYWORDS[spec.kind]
    kw: dict[str, object] = {names[k]: v for k, v in spec.params}
    if spec.kind == "frozen_counter":
        kw.setdefault("freeze", 1.0)
    if spec.kind == "foreign":
        kw["foreign_bitrate"] = bitrate
    if spec.window is not None:
        kw[f"{prefix}_window_s"] = spec.window
    if ids is not None:
        kw[f"{prefix}_ids"] = sorted(ids)
    return kw


def _models(where: str, kw: Mapping[str, object]) -> list[FaultModel]:
    try:
        return parse_fault_kwargs(kw)
    except FaultConfigError as exc:
        raise ScenarioError(f"{where}: {exc}") from None


def plan_faults(specs: Sequence[FaultSpec], bitrate: int = codec.BITRATE) -> FaultPlan:
    """The models of a scenario's ``[[fault]]`` tables; a bad stream or value raises
    ``ScenarioError`` naming the table (``fault[i]``)."""
    plan = FaultPlan()
    for i, spec in enumerate(specs):
        where = f"fault[{i}]"
        if spec.kind in ("foreign", "babble"):
            plan.sources += _models(where, spec_kwargs(spec, None, bitrate))
            continue
        node, ids = _stream(where, spec.stream)
        if spec.kind == "busoff" and ids is None:
            # the node is off the bus: it hears nothing, and nobody hears what it sends
            plan.rx[node] += _models(where, spec_kwargs(spec, None))
            sent = _senders_ids(node)
            for other in NODES:
                if other != node and sent:
                    plan.rx[other] += _models(where, spec_kwargs(spec, sent))
            continue
        plan.rx[node] += _models(where, spec_kwargs(spec, ids))
    return plan


def split_sources(models: Sequence[FaultModel]) -> tuple[list[FaultModel], list[FaultModel]]:
    """(per-frame stages, generators): foreign traffic and babble are bus nodes on the bench."""
    stages: list[FaultModel] = [m for m in models if not isinstance(m, ForeignTraffic | Babble)]
    sources: list[FaultModel] = [m for m in models if isinstance(m, ForeignTraffic | Babble)]
    return stages, sources
