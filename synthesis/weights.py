"""Weighting functions of the generalized plant (15), section 4 of the paper.

The paper's weights came from a genetic algorithm and are not published. These are
physically motivated choices, kept in this one place:

- Wzr: a static road scale (m per unit of the normalised disturbance); a static gain keeps
  every weighting-filter state driven by signals the controller knows (plant state x and
  its own force), so the state feedback (17)-(19) can simulate them internally.
- Wzs: comfort weight on the body acceleration zs_ddot, the paper's second-order form
  k (s^2 + 2 xi1 W s + W^2) / (s^2 + 2 xi2 W s + W^2) with W at the body mode (~1.5 Hz) and
  xi1 > xi2, i.e. a resonant emphasis k xi1/xi2 at W (k at DC and high frequency).
- Wzus: road-holding weight on the wheel displacement zus, same form, W at the wheel hop
  (~12 Hz).
- Wu(rho) = rho on the (filtered) damper force u, in units of force_unit (200 N, so that
  Wu(1) makes the rho_max vertex nearly passive), rho in [0.01, 1].
- Input filter wf / (s + wf): the remedy that makes B2 and D12 independent of rho (see
  generalized_plant.py); fast compared to the wheel hop.
- Wv: a small constant penalty on the filter's input (the controller command) so that the
  gains stay bounded (D12 constant, non-zero).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Weights:
    """All weights and design ranges; SI units, generalized-plant forces in force_unit."""

    road_rate: float = 0.2  # road-rate scale [m/s]: unit disturbance = 0.2 m/s
    c_base_scale: float = 0.95  # base damping c_b = c_base_scale * c0
    kzs: float = 2.34  # comfort gain on zs_ddot [1/(m/s^2)]
    fzs: float = 1.6  # comfort weight centre [Hz]
    xi_zs1: float = 1.04
    xi_zs2: float = 0.9
    kzt: float = 6.1  # road-holding gain on the tyre deflection zt [1/m]
    fzt: float = 12.0  # road-holding weight centre [Hz]
    xi_zt1: float = 0.8
    xi_zt2: float = 0.4
    kzdef: float = 31.6  # suspension-travel gain on zdef [1/m]
    fzdef: float = 0.47  # suspension-travel weight corner (first-order low-pass) [Hz]
    f_filter: float = 40.0  # input-filter bandwidth [Hz]
    wv: float = 0.02  # penalty on the force command [1/force unit]
    rho_min: float = 0.15  # the rho_min vertex keeps a force weight (docs/design.md, deviation 2)
    rho_max: float = 1.0
    force_unit: float = 200.0  # [N] per generalized-plant force unit

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    @property
    def w_zs(self) -> float:
        return 2.0 * math.pi * self.fzs

    @property
    def w_zt(self) -> float:
        return 2.0 * math.pi * self.fzt

    @property
    def w_zdef(self) -> float:
        return 2.0 * math.pi * self.fzdef

    @property
    def w_filter(self) -> float:
        return 2.0 * math.pi * self.f_filter


DEFAULT_WEIGHTS = Weights()

# Operating point on the level trade-off (see lpv_hinf.level_scan): gamma(rho_max) is capped at
# LEVEL_CAP x the passive (K = 0) level, and gamma(rho_min) minimised under that cap.
LEVEL_CAP = 1.1
POLE_RADIUS = 600.0  # [rad/s] closed-loop poles in |s| < 600: implementable at a 1 ms step
