"""Segment parameters of the arm from stature and body mass: de Leva (1996), Table 4.

Reference
---------
de Leva, P. (1996). Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters.
Journal of Biomechanics, 29(9), 1223-1230. Table 4 ("adjusted" parameters).

The values used (Table 4; lengths in mm, the rest in % of body mass or of the segment's length,
centre of mass measured from the proximal end point):

=========  =====  ======  ======  =======  ======  ======  =======  ======
segment    sex    length  mass    CM pos.  r sag.  r tra.  r long.  ends
=========  =====  ======  ======  =======  ======  ======  =======  ======
upper arm  m      281.7   2.71    57.72    28.5    26.9    15.8     SJC-EJC
upper arm  f      275.1   2.55    57.54    27.8    26.0    14.8     SJC-EJC
forearm    m      268.9   1.62    45.74    27.6    26.5    12.1     EJC-WJC
forearm    f      264.3   1.38    45.59    26.1    25.7    9.4      EJC-WJC
hand       m      86.2    0.61    79.00    62.8    51.3    40.1     WJC-MET3
hand       f      78.0    0.56    74.74    53.1    45.4    33.5     WJC-MET3
=========  =====  ======  ======  =======  ======  ======  =======  ======

Reference subjects of the table: males of stature 1741 mm and mass 73.0 kg, females of 1735 mm and
61.9 kg (Zatsiorsky-Seluyanov's samples of young adults). SJC, EJC, WJC: shoulder, elbow and wrist
joint centres; MET3: the third metacarpale. The radii of gyration are about the segment's centre
of mass.

Choices made here (documented in docs/arm.md):

* **Which radius of gyration.** The planar arm rotates both joints about their flexion axes, the
  axis normal to the sagittal plane in the anatomical position (medio-lateral). Table 4's
  "transverse" column is used: it is the radius about that axis (the "sagittal" column is about
  the antero-posterior axis: it is the larger one for the hand, wide medio-laterally, and the
  smaller one for the head, deep antero-posteriorly). Using the "sagittal" column instead would
  raise I1 (about the shoulder) by 2.2 % (male) or 2.4 % (female) and I2 (about the elbow) by
  1.3 % or 0.5 %, for the reference subjects.
* **The hand.** Forearm and hand form one rigid link (the wrist does not move, as when gripping a
  manipulandum handle). The hand is a segment of its own, with its mass, centre of mass and
  radius of gyration from the table, rigidly attached at the wrist. Link 2 ends at the hand's
  centre of mass (the grip point, the "hand" whose path armtraj computes): ``L2`` = forearm length
  + the hand's centre-of-mass distance from the wrist.
* **Lengths.** From the table as fractions of stature (segment length / reference stature), or
  measured joint-centre distances when given. The centre-of-mass positions and radii of gyration
  are fractions of the segment length actually used; the masses are fractions of body mass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from armtraj._errors import InputError

__all__ = ["Segment", "DE_LEVA_1996", "REFERENCE_SUBJECT", "SEXES", "anthropometric_links"]


@dataclass(frozen=True)
class Segment:
    """One row of de Leva (1996), Table 4.

    Attributes
    ----------
    length_mm : float
        Mean segment length of the reference sample, mm (between the end points named in the table).
    mass_pct : float
        Segment mass, % of body mass.
    com_pct : float
        Centre of mass, % of the segment length from the proximal end point.
    r_sagittal_pct, r_transverse_pct, r_longitudinal_pct : float
        Radii of gyration about the centre of mass, % of the segment length, about the
        antero-posterior ("sagittal"), medio-lateral ("transverse") and longitudinal axes.
    """

    length_mm: float
    mass_pct: float
    com_pct: float
    r_sagittal_pct: float
    r_transverse_pct: float
    r_longitudinal_pct: float


#: de Leva (1996), Table 4: ``DE_LEVA_1996[sex][segment]`` for sex ``"male"``/``"female"`` and
#: segment ``"upper_arm"`` (SJC-EJC), ``"forearm"`` (EJC-WJC), ``"hand"`` (WJC-MET3).
DE_LEVA_1996: dict[str, dict[str, Segment]] = {
    "male": {
        "upper_arm": Segment(281.7, 2.71, 57.72, 28.5, 26.9, 15.8),
        "forearm": Segment(268.9, 1.62, 45.74, 27.6, 26.5, 12.1),
        "hand": Segment(86.2, 0.61, 79.00, 62.8, 51.3, 40.1),
    },
    "female": {
        "upper_arm": Segment(275.1, 2.55, 57.54, 27.8, 26.0, 14.8),
        "forearm": Segment(264.3, 1.38, 45.59, 26.1, 25.7, 9.4),
        "hand": Segment(78.0, 0.56, 74.74, 53.1, 45.4, 33.5),
    },
}

#: Stature (m) and body mass (kg) of the table's reference samples.
REFERENCE_SUBJECT: dict[str, tuple[float, float]] = {"male": (1.741, 73.0), "female": (1.735, 61.9)}

#: Accepted spellings of ``sex``.
SEXES = {"male": "male", "m": "male", "female": "female", "f": "female"}

# Plausible ranges of the inputs (an adult or a child; the table itself describes young adults).
_HEIGHT_RANGE = (0.5, 2.6)  # m
_BODY_MASS_RANGE = (5.0, 400.0)  # kg
_MAX_SEGMENT_LENGTH = 1.0  # m, a measured upper arm, forearm or hand


def _number(name: str, value, unit: str, lo: float, hi: float, *, open_low: bool = False) -> float:
    """``value`` as a float in [lo, hi] ((lo, hi] with ``open_low``), or :class:`InputError`."""
    if isinstance(value, bool):
        raise InputError(f"{name}: expected a number in {unit}, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number in {unit}, got {value!r}") from None
    if not math.isfinite(x) or x > hi or x < lo or (open_low and x == lo):
        low = f"above {lo:g}" if open_low else f"from {lo:g}"
        raise InputError(f"{name}: expected a value {low} to {hi:g} {unit}, got {x!r}")
    return x


def anthropometric_links(
    height, mass, sex: str = "male", *, upper_arm_length=None, forearm_length=None, hand_length=None
) -> dict[str, float]:
    """The two links' parameters of a subject, from de Leva (1996), Table 4.

    Parameters
    ----------
    height : float
        Stature, m (0.5 to 2.6).
    mass : float
        Body mass, kg (5 to 400).
    sex : {"male", "female"}
        Which half of the table ("m"/"f" accepted).
    upper_arm_length, forearm_length, hand_length : float, optional
        Measured segment lengths, m: shoulder to elbow joint centre, elbow to wrist joint centre,
        wrist joint centre to the third metacarpale. Each one not given is the table's length
        scaled by ``height`` / the reference stature.

    Returns
    -------
    dict
        ``M1 M2`` (kg), ``L1 L2 S1 S2`` (m), ``I1 I2`` (kg·m², about the proximal joint) and, for
        reference, ``I1_com I2_com`` (kg·m², about each link's centre of mass), ``forearm_length``
        and ``hand_length`` (m). Link 2 is forearm + hand, ending at the hand's centre of mass.

    Raises
    ------
    InputError
        If an argument is not a finite number in its range, or ``sex`` is unknown.
    """
    height = _number("height", height, "m", *_HEIGHT_RANGE)
    mass = _number("mass", mass, "kg", *_BODY_MASS_RANGE)
    key = sex.strip().lower() if isinstance(sex, str) else sex
    if key not in SEXES:
        raise InputError(f"sex: unknown value {sex!r}; expected 'male' or 'female'")
    rows = DE_LEVA_1996[SEXES[key]]
    stature = REFERENCE_SUBJECT[SEXES[key]][0]

    def length(name, given, row):
        if given is None:
            return row.length_mm / 1000.0 / stature * height
        return _number(name, given, "m", 0.0, _MAX_SEGMENT_LENGTH, open_low=True)

    lu = length("upper_arm_length", upper_arm_length, rows["upper_arm"])
    lf = length("forearm_length", forearm_length, rows["forearm"])
    lh = length("hand_length", hand_length, rows["hand"])
    ua, fa, ha = rows["upper_arm"], rows["forearm"], rows["hand"]

    # Upper arm: one segment, about the shoulder by the parallel-axis theorem.
    m1 = ua.mass_pct / 100.0 * mass
    s1 = ua.com_pct / 100.0 * lu
    i1_com = m1 * (ua.r_transverse_pct / 100.0 * lu) ** 2
    # Forearm and hand, rigidly joined; distances from the elbow.
    mf, mh = fa.mass_pct / 100.0 * mass, ha.mass_pct / 100.0 * mass
    sf = fa.com_pct / 100.0 * lf
    sh = lf + ha.com_pct / 100.0 * lh  # the hand's centre of mass = the end of link 2
    if_com = mf * (fa.r_transverse_pct / 100.0 * lf) ** 2
    ih_com = mh * (ha.r_transverse_pct / 100.0 * lh) ** 2
    m2 = mf + mh
    s2 = (mf * sf + mh * sh) / m2
    i2 = if_com + mf * sf**2 + ih_com + mh * sh**2  # about the elbow
    return {
        "M1": m1,
        "M2": m2,
        "L1": lu,
        "L2": sh,
        "S1": s1,
        "S2": s2,
        "I1": i1_com + m1 * s1**2,
        "I2": i2,
        "I1_com": i1_com,
        "I2_com": i2 - m2 * s2**2,
        "forearm_length": lf,
        "hand_length": lh,
    }
