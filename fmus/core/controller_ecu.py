"""The controller ECU: what the LpvFtcController FMU runs at each sample.

Pure numerical core (stdlib + numpy). Two configurations of the same LPV law
(fmus/core/lpv_controller.py):

- ``state`` (the paper's configuration, section 4: state feedback on the true state): the
  plant's true zs, zs_dot, zus, zus_dot and the road height zr are given, so x = [zs - zus,
  zs_dot, zus - zr, zus_dot]; the comfort filter runs on the mean body acceleration over the
  last sample period, (zs_dot(t) - zs_dot(t - h)) / h. Only signals without direct
  feed-through from any input (states, the road) enter: so every co-simulation host,
  whatever order it transfers a communication point in, feeds the controller the same
  values;
- ``sensors`` (the realistic configuration): only the three sensor samples (zdef_m,
  zs_ddot_m, zus_ddot_m) are given; x comes from the controller's own observer
  (fmus/core/suspension_observer.py) and the comfort filter runs on the measured zs_ddot_m.

Both sample like an ECU: ``sample`` takes the newest inputs, and the request it computes is
held until the next sample (no direct feed-through from any input).
"""

from __future__ import annotations

from .lpv_controller import LpvController
from .model import QuarterCarParameters
from .suspension_observer import SuspensionObserver

CONFIGS = {1: "state", 2: "sensors"}


class ControllerEcu:
    """Observer (``sensors``) + LPV law; see the module docstring."""

    def __init__(self, law: LpvController, p: QuarterCarParameters, config: str,
                 observer: SuspensionObserver | None = None):
        if config not in CONFIGS.values():
            raise ValueError(f"measurements = {config!r} is not allowed: must be one of "
                             f"{sorted(CONFIGS.values())}")
        self.law, self.p, self.config = law, p, config
        self.observer = observer if observer is not None else (
            SuspensionObserver(p) if config == "sensors" else None)
        self.x_hat = (0.0, 0.0, 0.0, 0.0)
        self.zs_dot_prev: float | None = None

    def sample_state(self, h: float, zs: float, zs_dot: float, zus: float, zus_dot: float,
                     zr: float, alpha_hat: float) -> None:
        """``state``: the true state and road; zs_ddot the mean over the last sample."""
        prev = self.zs_dot_prev
        zs_ddot = 0.0 if prev is None else (zs_dot - prev) / h
        self.x_hat = (zs - zus, zs_dot, zus - zr, zus_dot)
        self.law.step(h, self.x_hat, zs_ddot, alpha_hat)
        self.zs_dot_prev = float(zs_dot)

    def sample_sensors(self, h: float, zdef_m: float, zs_ddot_m: float, zus_ddot_m: float,
                       alpha_hat: float) -> None:
        """``sensors``: the observer's estimate from the three samples."""
        self.x_hat = self.observer.update(h, zdef_m, zs_ddot_m, zus_ddot_m)
        self.law.step(h, self.x_hat, zs_ddot_m, alpha_hat, self.observer.rate_variance)

    def get_state(self) -> dict:
        return {"law": self.law.get_state(), "x_hat": list(self.x_hat),
                "zs_dot_prev": self.zs_dot_prev,
                "observer": self.observer.get_state() if self.observer else None}

    def set_state(self, d: dict) -> None:
        x = [float(v) for v in d["x_hat"]]
        if len(x) != 4:
            raise ValueError("controller state: x_hat must have 4 entries")
        if self.observer is not None:
            self.observer.set_state(d["observer"])
        self.law.set_state(d["law"])
        self.x_hat = tuple(x)
        prev = d["zs_dot_prev"]
        self.zs_dot_prev = None if prev is None else float(prev)
