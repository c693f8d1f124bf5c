r"""Everything about an optimality criterion, in one place.

Four criteria (Wada et al. 2001), each with a canonical name, accepted
aliases, a table label, the units of its cost, how it is solved and which
viscosity it uses by default:

=========================  =====  ===========  ==============  =================  ================
name                       label  cost units   solved by       default viscosity  viscosity
=========================  =====  ===========  ==============  =================  ================
hand-jerk                  HJ     m²/s⁵        closed form     none               reported torques
angle-jerk                 AJ     rad²/s⁵      closed form     none               reported torques
torque-change              TC     N²·m²/s      Euler–Poisson   none               B = 0 by definition
commanded-torque-change    CTC    N²·m²/s      Euler–Poisson   gomi-osu           any
=========================  =====  ===========  ==============  =================  ================

The costs are ½∫(x⃛² + y⃛²)dt (hand jerk), ½∫Σθᵢ⁽³⁾²dt (angle jerk) and
½∫Στ̇ᵢ²dt with the torques of Eq. (7) (B = 0 for torque change, the joint
viscosity B for commanded torque change); see docs/conventions.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armtraj._errors import InputError
from armtraj._model.viscosity import resolve_viscosity
from armtraj._validate import choice

__all__ = [
    "Criterion",
    "CRITERIA",
    "CRITERION_INFO",
    "COST_UNITS",
    "LABELS",
    "CRITERION_HELP",
    "canonical_criterion",
    "criterion_label",
    "criterion_viscosity",
    "solved_by_euler_poisson",
]


@dataclass(frozen=True)
class Criterion:
    """One criterion: its names, the units of its cost, and how it is solved.

    Attributes
    ----------
    name : str
        Canonical name (``hand-jerk``, ``angle-jerk``, ``torque-change``, ``commanded-torque-change``).
    short : str
        Short alias (``hj``, ``aj``, ``tc``, ``ctc``).
    label : str
        Label of the papers' tables (``HJ``, ``AJ``, ``TC``, ``CTC``).
    cost_units : str
        Units of the cost, ASCII (``m^2/s^5``, ``rad^2/s^5``, ``N^2*m^2/s``).
    euler_poisson : bool
        True when solved by the Euler–Poisson solver core, False for a closed form.
    default_viscosity : str
        The ``viscosity=`` used when none is given.
    """

    name: str
    short: str
    label: str
    cost_units: str
    euler_poisson: bool
    default_viscosity: str


CRITERION_INFO = {
    c.name: c
    for c in (
        Criterion("hand-jerk", "hj", "HJ", "m^2/s^5", False, "none"),
        Criterion("angle-jerk", "aj", "AJ", "rad^2/s^5", False, "none"),
        Criterion("torque-change", "tc", "TC", "N^2*m^2/s", True, "none"),
        Criterion("commanded-torque-change", "ctc", "CTC", "N^2*m^2/s", True, "gomi-osu"),
    )
}

#: Accepted criterion names and aliases -> canonical name.
CRITERIA = {
    "hand-jerk": "hand-jerk",
    "hj": "hand-jerk",
    "minimum-hand-jerk": "hand-jerk",
    "angle-jerk": "angle-jerk",
    "aj": "angle-jerk",
    "minimum-angle-jerk": "angle-jerk",
    "torque-change": "torque-change",
    "tc": "torque-change",
    "commanded-torque-change": "commanded-torque-change",
    "ctc": "commanded-torque-change",
}

#: Cost units by canonical name.
COST_UNITS = {c.name: c.cost_units for c in CRITERION_INFO.values()}

#: Table labels by canonical name.
LABELS = {c.name: c.label for c in CRITERION_INFO.values()}

#: The criteria as a command-line help text lists them.
CRITERION_HELP = ", ".join(f"{c.name} ({c.short})" for c in CRITERION_INFO.values())


def canonical_criterion(criterion: str) -> str:
    """The canonical name of any accepted spelling (raises :class:`InputError` naming ``criterion``)."""
    return choice("criterion", criterion, CRITERIA)


def criterion_label(criterion: str) -> str:
    """``HJ``, ``AJ``, ``TC`` or ``CTC`` for any accepted spelling of a criterion."""
    return LABELS[canonical_criterion(criterion)]


def solved_by_euler_poisson(criterion: str) -> bool:
    """True for the torque-change criteria (the Euler–Poisson solver core), False for the closed forms."""
    return CRITERION_INFO[canonical_criterion(criterion)].euler_poisson


def criterion_viscosity(crit: str, viscosity, arm):
    """(kind, B) for a criterion and a ``viscosity=`` argument, with the criterion's default.

    Torque change has B = 0 by definition (only ``"none"`` or a zero matrix is
    accepted); commanded torque change defaults to the Gomi–Osu rule; for the
    kinematic criteria B only affects the reported torques (default none).
    """
    info = CRITERION_INFO[crit]
    if crit == "torque-change":
        if viscosity is not None:
            kind, B = resolve_viscosity(viscosity, arm)
            if kind != "constant" or np.any(B != 0):
                raise InputError(
                    "viscosity: the torque-change criterion has B = 0 by definition; "
                    "use commanded-torque-change for a non-zero viscosity"
                )
        spec = info.default_viscosity
    else:
        spec = info.default_viscosity if viscosity is None else viscosity
    return resolve_viscosity(spec, arm)
