"""The paper's stick-slip model: exact simulation, bifurcation, Appendices A and B.

A mass on a spring with viscous damping, pressed on a moving belt (Ruzek et al.,
"Stick-slip behavior in a human knee"). See ``docs/model.md``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from vag.model.bifurcation import (
        critical_angular_velocity_deg_s,
        critical_velocity_bisect_m_s,
        critical_velocity_m_s,
        critical_velocity_map_m_s,
        critical_velocity_ratio,
    )
    from vag.model.contact_force import ContactForces, contact_force, contact_force_from_config
    from vag.model.exact import ExactSolution, LimitCycle, limit_cycle, simulate_exact
    from vag.model.fit_shock import ShockFit, fit_shock
    from vag.model.friction import FRICTION_REGISTRY, friction_coefficient
    from vag.model.ivp import IvpSolution, simulate_ivp
    from vag.model.params import (
        FRICTION_LAWS,
        ModelParams,
        StickSlipState,
        angular_velocity_deg_s,
        sliding_velocity_mm_s,
    )

#: Public name -> the submodule that defines it. Imported on first use (PEP 562), so that
#: `vag process`, which needs the bifurcation only, does not load the exact solver, the
#: IVP integrator and the shock fit (~10 ms of every run).
_HOME = {
    **dict.fromkeys(("critical_angular_velocity_deg_s", "critical_velocity_bisect_m_s",
                     "critical_velocity_m_s", "critical_velocity_map_m_s",
                     "critical_velocity_ratio"), "bifurcation"),
    **dict.fromkeys(("ContactForces", "contact_force", "contact_force_from_config"),
                    "contact_force"),
    **dict.fromkeys(("ExactSolution", "LimitCycle", "limit_cycle", "simulate_exact"), "exact"),
    **dict.fromkeys(("ShockFit", "fit_shock"), "fit_shock"),
    **dict.fromkeys(("FRICTION_REGISTRY", "friction_coefficient"), "friction"),
    **dict.fromkeys(("IvpSolution", "simulate_ivp"), "ivp"),
    **dict.fromkeys(("FRICTION_LAWS", "ModelParams", "StickSlipState", "angular_velocity_deg_s",
                     "sliding_velocity_mm_s"), "params"),
}


def __getattr__(name: str) -> Any:
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{home}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_HOME})


__all__ = [
    "FRICTION_LAWS",
    "FRICTION_REGISTRY",
    "ContactForces",
    "ExactSolution",
    "IvpSolution",
    "LimitCycle",
    "ModelParams",
    "ShockFit",
    "StickSlipState",
    "angular_velocity_deg_s",
    "contact_force",
    "contact_force_from_config",
    "critical_angular_velocity_deg_s",
    "critical_velocity_bisect_m_s",
    "critical_velocity_m_s",
    "critical_velocity_map_m_s",
    "critical_velocity_ratio",
    "fit_shock",
    "friction_coefficient",
    "limit_cycle",
    "simulate_exact",
    "simulate_ivp",
    "sliding_velocity_mm_s",
]
