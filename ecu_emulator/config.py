"""Parameter sets of the ECU algorithms: ``printed`` (the paper literally) and ``default`` (working).

A user can start from either and override any key from a TOML file with the sections
``[observer]``, ``[controller]`` and ``[ecu]``; an unknown section or key, or a value of the wrong
type, is an error that names it. Every deviation of ``default`` from ``printed`` is listed in
``DEVIATIONS`` with the evidence for it (reproduced by ``aseha paper`` and the tests).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal

FilterDisc = Literal["pfoh", "zoh", "euler"]
GainLaw = Literal["binomial"]


@dataclass(frozen=True, slots=True)
class ObserverParams:
    """Shared by SESO, VBESO and PABESO (paper section 5.1: only the bandwidth law differs)."""

    w_min: float = 15.0  # rad/s
    w_max: float = 40.0  # rad/s
    l: tuple[float, float, float, float] = (4.0, 6.0, 4.0, 1.0)  # binomial coefficients C(4, i)
    # PABESO (eqs. 7-8)
    P_nom: float = 2.82e6  # Pa
    delta_P: float = 1e6  # Pa
    eta: float = 3.0
    P_max: float = 1e7  # Pa
    tau: float = 0.2  # s
    K_f: float = 0.01
    # SESO (ref. 36): switch to h * w_min when |e1| > eps
    seso_eps: float = 1.25e-6  # m
    seso_h: float = 40.0 / 15.0
    # VBESO (ref. 31): w_min + (w_max - w_min) (2/pi) atan(k (|e1| - delta)) outside the deadzone
    vbeso_delta: float = 1e-6  # m
    vbeso_k: float = 1e4  # 1/m


@dataclass(frozen=True, slots=True)
class ControllerParams:
    K1: float = 50.0
    K2: float = 80.0
    K3: float = 300.0
    zeta1: float = 0.7
    zeta2: float = 0.7
    wn1: float = 50.0  # rad/s
    wn2: float = 50.0  # rad/s
    rho1: float = 5.0
    rho2: float = 10.0
    # disturbance-adaptive boundary k(t) = k0 exp(-lambda_c t) + mu_c |z4| + k_inf (eq. 12)
    k0: float = 0.05  # m
    lambda_c: float = 5.0  # 1/s
    mu_c: float = 1e-4  # m per m/s^3
    k_inf: float = 0.008  # m
    k_fixed: float = 0.02  # m, FBLF's static barrier
    theta_max: float = 1.5  # rad, guard of pi xi1^2 / (2 k^2) below pi/2
    u_max: float = 0.05  # A, valve current limit of the controller output (the paper states none)
    filter_disc: FilterDisc = "pfoh"  # discretization of the command filters and compensators
    # CNISMC (ref. 37, reconstructed; see ecu/mil/controllers.py)
    c1: float = 300.0
    c2: float = 160.0
    smc_k1: float = 1e4
    smc_k2: float = 1e4
    smc_alpha: float = 0.5
    smc_beta: float = 0.05


@dataclass(frozen=True, slots=True)
class EcuParams:
    T: float = 1e-3  # s, ECU sample period
    # Delay compensation and degraded modes (docs/delay-compensation.md)
    delay_comp: bool = True  # predict across the measured sampling-to-actuation delay
    d0_us: int = 0  # us, delay assumed until the plant's echo has measured one (0: act as undelayed)
    fast_pole: float = 300.0  # rad/s, triple error pole of the delay compensator's estimator
    n_fault: int = 20  # missed slots (bridged in DEGRADED) before FAULT
    m_recover: int = 20  # consecutive samples in FAULT before RUN again
    u_safe: float = 0.0  # A, the valve command in FAULT (0: closed centre, the valve holds the piston)


@dataclass(frozen=True, slots=True)
class ParamSet:
    name: str
    observer: ObserverParams = field(default_factory=ObserverParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    ecu: EcuParams = field(default_factory=EcuParams)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


PRINTED = ParamSet("printed")

# Deviations of the working set from the paper, with the evidence (reproduced by the tests named).
DEVIATIONS: dict[str, str] = {
    "controller.wn1, controller.wn2 = 1000 rad/s (printed 50)": (
        "With 50 rad/s command filters DBLF-CFBC is linearly unstable: the barrier gain "
        "Xi ~ pi/(2 k^2) makes the position loop ~ sqrt(Xi) = 157 rad/s at k = 0.008 m, faster than "
        "the filters that shape its command. The printed set leaves the stroke within 0.4 s on the "
        "step case (`aseha run --params printed`, tests/test_closed_loop.py). At the 1 ms ECU period "
        "700-2000 rad/s work (docs/reconstruction.md, section 3); 1000 is the middle of that range."
    ),
}

DEFAULT = ParamSet("default", controller=ControllerParams(wn1=1000.0, wn2=1000.0))

SETS: dict[str, ParamSet] = {"printed": PRINTED, "default": DEFAULT}


class ConfigError(ValueError):
    """A parameter file or value that cannot be used; the message names the offending key."""


_SECTIONS: dict[str, type] = {"observer": ObserverParams, "controller": ControllerParams, "ecu": EcuParams}


def _coerce(section: str, key: str, value: Any, current: Any) -> Any:
    where = f"[{section}] {key}"
    if isinstance(current, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true/false, got {value!r}")
        return value
    if isinstance(current, int):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ConfigError(f"{where}: expected a whole number >= 0, got {value!r}")
        return value
    if isinstance(current, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        v = float(value)
        if not math.isfinite(v):
            raise ConfigError(f"{where}: must be finite, got {value!r}")
        return v
    if isinstance(current, tuple):
        if not isinstance(value, list) or len(value) != len(current):
            raise ConfigError(f"{where}: expected a list of {len(current)} numbers, got {value!r}")
        return tuple(_coerce(section, f"{key}[{i}]", v, 0.0) for i, v in enumerate(value))
    if isinstance(current, str):
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    raise ConfigError(f"{where}: unsupported type")


def apply_overrides(base: ParamSet, data: dict[str, Any], name: str | None = None) -> ParamSet:
    """``base`` with the sections/keys of ``data`` replaced; unknown names raise ConfigError."""
    changes: dict[str, Any] = {}
    for section, values in data.items():
        if section == "base":
            continue
        cls = _SECTIONS.get(section)
        if cls is None:
            raise ConfigError(f"unknown section [{section}] (expected one of {', '.join(_SECTIONS)})")
        if not isinstance(values, dict):
            raise ConfigError(f"[{section}] must be a table")
        current = getattr(base, section)
        known = {f.name for f in fields(cls)}
        upd: dict[str, Any] = {}
        for key, value in values.items():
            if key not in known:
                raise ConfigError(f"[{section}] unknown key {key!r} (known: {', '.join(sorted(known))})")
            upd[key] = _coerce(section, key, value, getattr(current, key))
        new = replace(current, **upd)
        _validate(section, new)
        changes[section] = new
    return replace(base, name=name or base.name, **changes)


def _validate(section: str, obj: Any) -> None:
    if section == "observer":
        if not 0.0 < obj.w_min <= obj.w_max:
            raise ConfigError("[observer] w_min/w_max: need 0 < w_min <= w_max")
        if obj.tau <= 0.0 or not 0.0 <= obj.K_f < 1.0:
            raise ConfigError("[observer] tau must be > 0 and 0 <= K_f < 1")
    elif section == "controller":
        for k in ("K1", "K2", "K3", "wn1", "wn2", "zeta1", "zeta2", "rho1", "rho2", "k_inf", "k_fixed"):
            if getattr(obj, k) <= 0.0:
                raise ConfigError(f"[controller] {k} must be > 0")
        if obj.filter_disc not in ("pfoh", "zoh", "euler"):
            raise ConfigError(f"[controller] filter_disc: {obj.filter_disc!r} is not pfoh | zoh | euler")
        if not 0.0 < obj.theta_max < math.pi / 2:
            raise ConfigError("[controller] theta_max must lie in (0, pi/2)")
    elif section == "ecu" and obj.T <= 0.0:
        raise ConfigError("[ecu] T must be > 0")


def load_params(spec: str) -> ParamSet:
    """``printed`` | ``default`` | a path to a TOML file (its optional ``base`` key picks the set)."""
    if spec in SETS:
        return SETS[spec]
    path = Path(spec)
    if not path.is_file():
        raise ConfigError(f"--params {spec!r}: not a parameter set ({', '.join(SETS)}) nor a file")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from exc
    base_name = data.get("base", "default")
    if base_name not in SETS:
        raise ConfigError(f"{path}: base = {base_name!r} is not one of {', '.join(SETS)}")
    return apply_overrides(SETS[base_name], data, name=path.stem)
