"""Time integrators. Each one shares the interface of :class:`base.Integrator`
and is chosen by ``time.integrator`` in the scene."""

from .base import Integrator, Stats  # noqa: F401
from .euler import Euler
from .rkc import RKC2
from .rosw import ROSW

REGISTRY: dict[str, Integrator] = {}


def register(integrator: Integrator) -> Integrator:
    REGISTRY[integrator.name] = integrator
    return integrator


register(Euler())
register(RKC2())
register(ROSW())


def describe() -> list[str]:
    """One line per integrator: name, order, explicit/implicit, adaptive or fixed step."""
    lines = []
    for it in REGISTRY.values():
        kind = "explicit" if it.explicit else "implicit"
        step = "adaptive" if it.adaptive else "fixed step"
        lines.append(f"{it.name:<10} order {it.order}  {kind:<8}  {step:<10}  {it.summary}")
    return lines
