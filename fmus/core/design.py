"""The synthesis artifact (``artifact.json``) as the cores take it: typed views of its
``parameters``, ``controller`` and ``observer`` records.

Pure stdlib + numpy. :meth:`Design.from_dict` reads the JSON document once; a missing or
malformed entry is a ValueError naming it. The synthesis writes the same records
(:func:`synthesis.pipeline.controller_design`, :mod:`synthesis.estimator_design`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .model import QuarterCarParameters


def _entry(d: dict, key: str, where: str):
    if not isinstance(d, dict) or key not in d:
        raise ValueError(f"synthesis artifact: {where} has no {key!r}")
    return d[key]


def _array(d: dict, key: str, where: str) -> np.ndarray:
    try:
        return np.array(_entry(d, key, where), dtype=float)
    except (TypeError, ValueError) as e:
        raise ValueError(f"synthesis artifact: {where}.{key} is not a numeric array "
                         f"({e})") from None


def _tuning(d: dict, where: str) -> dict[str, float]:
    t = _entry(d, "tuning", where)
    if not isinstance(t, dict):
        raise ValueError(f"synthesis artifact: {where}.tuning is not a mapping")
    return {str(k): float(v) for k, v in t.items()}


@dataclass(frozen=True, eq=False)  # numpy fields: compared by identity
class ControllerDesign:
    """The LPV/H-inf state feedback of LMI (18) at the two rho vertices, in scaled force
    units, with the weighting filters it runs on (``artifact["controller"]``,
    fmus/core/lpv_controller.py)."""

    state_order: tuple[str, ...]  # the generalized plant's state: x (4), then eta
    force_unit: float  # [N] per unit of the scaled force
    rho_min: float  # the scheduling range the gains are designed for
    rho_max: float
    c_base: float  # [N s/m] the base damping of the design
    c0: float  # [N s/m] the passive reference damper
    A_eta: np.ndarray  # the weighting filters' state matrix
    B_eta: np.ndarray  # their input matrix: columns x (4), measured zs_ddot
    B_eta_v: np.ndarray  # their input from the scaled force
    K_rho_min: np.ndarray  # the gain at rho_min, one row over state_order
    K_rho_max: np.ndarray  # the gain at rho_max
    gamma_bound: tuple[float, float]  # the certified H-inf levels at the two vertices

    @classmethod
    def from_dict(cls, d: dict) -> ControllerDesign:
        w = "controller"
        return cls(
            state_order=tuple(str(s) for s in _entry(d, "state_order", w)),
            force_unit=float(_entry(d, "force_unit", w)),
            rho_min=float(_entry(d, "rho_min", w)), rho_max=float(_entry(d, "rho_max", w)),
            c_base=float(_entry(d, "c_base", w)), c0=float(_entry(d, "c0", w)),
            A_eta=_array(d, "A_eta", w), B_eta=_array(d, "B_eta", w),
            B_eta_v=_array(d, "B_eta_v", w), K_rho_min=_array(d, "K_rho_min", w),
            K_rho_max=_array(d, "K_rho_max", w),
            gamma_bound=tuple(float(g) for g in _entry(d, "gamma_bound", w)))

    def as_dict(self) -> dict:
        """The ``artifact["controller"]`` record (arrays as arrays)."""
        return asdict(self)


@dataclass(frozen=True)
class SensorsObserverDesign:
    """The sensors-mode estimator's design (``artifact["observer"]["sensors"]``,
    fmus/core/fafe_sensors.py): its method and default tuning."""

    method: str
    tuning: dict[str, float]

    @classmethod
    def from_dict(cls, d: dict) -> SensorsObserverDesign:
        w = "observer.sensors"
        return cls(method=str(_entry(d, "method", w)), tuning=_tuning(d, w))


@dataclass(frozen=True)
class ObserverDesign:
    """The FAFE estimator's design (``artifact["observer"]``, fmus/core/fafe.py): the
    paper mode's method and default tuning, and the sensors mode's."""

    method: str
    tuning: dict[str, float]
    sensors: SensorsObserverDesign

    @classmethod
    def from_dict(cls, d: dict) -> ObserverDesign:
        w = "observer"
        return cls(method=str(_entry(d, "method", w)), tuning=_tuning(d, w),
                   sensors=SensorsObserverDesign.from_dict(_entry(d, "sensors", w)))


@dataclass(frozen=True)
class Design:
    """What the FMUs and the reference loop take from the synthesis artifact: the model
    parameters (Table 1) it was designed for, the controller and the estimator."""

    parameters: QuarterCarParameters
    controller: ControllerDesign
    observer: ObserverDesign

    @classmethod
    def from_dict(cls, d: dict) -> Design:
        """The views of an ``artifact.json`` document (its other records are ignored)."""
        p = _entry(d, "parameters", "the document")
        try:
            parameters = QuarterCarParameters(**p)
        except TypeError as e:
            raise ValueError(f"synthesis artifact: parameters: {e}") from None
        return cls(parameters, ControllerDesign.from_dict(_entry(d, "controller", "the document")),
                   ObserverDesign.from_dict(_entry(d, "observer", "the document")))
