"""Two-link arm parameters: the frozen :class:`Arm`, presets, anthropometric arms and TOML loading.

Every arm is validated when it is built (:func:`_check_parameters`): each parameter finite and
physically plausible, so that no later computation overflows or silently uses an impossible arm.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from armtraj._errors import InputError
from armtraj._model.anthropometry import SEXES, anthropometric_links

__all__ = ["Arm", "PRESETS", "get_arm", "MIN_MASS", "MAX_MASS", "MIN_LENGTH", "MAX_LENGTH", "MAX_VISCOSITY"]

_LINK_FIELDS = ("M1", "M2", "L1", "L2", "S1", "S2", "I1", "I2")
_B_FIELDS = ("B11", "B12", "B21", "B22")
_COM_FIELDS = ("I1_com", "I2_com")
_ANTHRO_KEYS = ("height", "body_mass", "sex", "upper_arm_length", "forearm_length", "hand_length")
_MODIFIER_KEYS = ("mass_factor", "hand_load")
_FRAME_KEYS = ("shoulder", "facing", "side")

#: Largest accepted link mass, kg (and hand load): far above any human segment, small enough
#: that the dynamics cannot overflow.
MAX_MASS = 1000.0
#: Smallest accepted link mass, kg (1 g): smaller ones only serve to underflow.
MIN_MASS = 1e-3
#: Largest accepted link length, m.
MAX_LENGTH = 3.0
#: Smallest accepted link length, m (1 mm).
MIN_LENGTH = 1e-3
#: Largest accepted magnitude of a joint viscosity B_ij, N·m·s/rad (human arms: about 0.1 to 5).
MAX_VISCOSITY = 100.0
# Relative slack of the inertia bounds, for parameters that went through the parallel-axis
# theorem (I = I_com + M S², rounded) or scaling.
_REL_SLACK = 1e-12
# Deepest chain of arm files naming each other as presets.
_MAX_PRESET_DEPTH = 16

_UNITS = {"M": "kg", "L": "m", "S": "m", "I": "kg·m²", "B": "N·m·s/rad"}
_JOINT = {"1": "the shoulder", "2": "the elbow"}


def _num(x: float) -> str:
    """A plain number for messages (``0.245``, ``1e+300``), never ``np.float64(...)``."""
    return repr(float(x))


class _ParamError(InputError):
    """A bad arm parameter; ``detail`` is the message without the "where" prefix.

    :meth:`Arm.from_mapping` re-raises it with its ``source`` (the file and subject) in front.
    """

    def __init__(self, where: str, detail: str):
        super().__init__(f"{where}: {detail}")
        self.detail = detail


def _as_real(where: str, name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise _ParamError(where, f"{name} must be a number, got {v!r}")
    return float(v)


def _check_parameters(p: Mapping[str, float], where: str) -> None:
    """Raise :class:`_ParamError` unless the parameters describe a plausible arm.

    The rules (docs/arm.md): every value finite; ``MIN_MASS <= M_i <= MAX_MASS`` (1 g to 1000 kg);
    ``MIN_LENGTH <= L_i <= MAX_LENGTH`` (1 mm to 3 m); ``0 < S_i <= L_i`` (centre of mass inside the
    link); ``M_i S_i² <= I_i <= M_i L_i²`` (the inertia about the centre of mass is not negative,
    and the link's mass lies within ``L_i`` of its joint); ``|B_ij| <= MAX_VISCOSITY`` with the
    symmetric part of B positive semi-definite (the viscosity dissipates energy).
    """
    # M, L, S before I: an inertia derived from them (parallel axes, scaling) is only as good as they are.
    for f in ("M1", "M2", "L1", "L2", "S1", "S2", *_B_FIELDS):
        if not math.isfinite(p[f]):
            raise _ParamError(where, f"{f} must be a finite number ({_UNITS[f[0]]}), got {_num(p[f])}")
    for i in "12":
        M, L, S = p["M" + i], p["L" + i], p["S" + i]
        if not MIN_MASS <= M <= MAX_MASS:
            raise _ParamError(
                where,
                f"M{i} = {_num(M)} kg is not a plausible link mass; expected {MIN_MASS:g} <= M{i} <= {MAX_MASS:g} kg",
            )
        if not MIN_LENGTH <= L <= MAX_LENGTH:
            raise _ParamError(
                where,
                f"L{i} = {_num(L)} m is not a plausible link length; "
                f"expected {MIN_LENGTH:g} <= L{i} <= {MAX_LENGTH:g} m",
            )
        if not 0.0 < S <= L:
            raise _ParamError(
                where,
                f"S{i} = {_num(S)} m puts the centre of mass outside link {i} "
                "(beyond the link end or behind the joint); "
                f"expected 0 < S{i} <= L{i} = {_num(L)} m",
            )
    for i in "12":
        M, L, S, inertia = p["M" + i], p["L" + i], p["S" + i], p["I" + i]
        if not math.isfinite(inertia):
            raise _ParamError(where, f"I{i} must be a finite number (kg·m²), got {_num(inertia)}")
        lo, hi = M * S * S, M * L * L
        if not inertia > 0.0 or inertia < lo * (1.0 - _REL_SLACK):
            raise _ParamError(
                where,
                f"I{i} = {_num(inertia)} kg·m² (about {_JOINT[i]}) is below M{i}·S{i}² = "
                f"{lo:.6g} kg·m², which would make the inertia about the centre of mass "
                f"negative; expected M{i}·S{i}² <= I{i} <= M{i}·L{i}² = {hi:.6g} kg·m² "
                "(I is about the proximal joint; give I_com keys for inertia about the "
                "centre of mass)",
            )
        if inertia > hi * (1.0 + _REL_SLACK):
            raise _ParamError(
                where,
                f"I{i} = {_num(inertia)} kg·m² (about {_JOINT[i]}) is above M{i}·L{i}² = "
                f"{hi:.6g} kg·m², more than if all of the link's mass were at its end; "
                f"expected M{i}·S{i}² = {lo:.6g} <= I{i} <= {hi:.6g} kg·m²",
            )
    for f in _B_FIELDS:
        if abs(p[f]) > MAX_VISCOSITY:
            raise _ParamError(
                where,
                f"{f} = {_num(p[f])} N·m·s/rad is not a plausible joint viscosity; "
                f"expected |{f}| <= {MAX_VISCOSITY:g} N·m·s/rad",
            )
    b11, b22, b12 = p["B11"], p["B22"], 0.5 * (p["B12"] + p["B21"])
    if b11 < 0.0 or b22 < 0.0 or b11 * b22 - b12 * b12 < -_REL_SLACK * max(b11 * b22, b12 * b12):
        raise _ParamError(
            where,
            f"viscosity B = [[{_num(p['B11'])}, {_num(p['B12'])}], [{_num(p['B21'])}, "
            f"{_num(p['B22'])}]] N·m·s/rad would feed energy into the arm; expected "
            "B11 >= 0, B22 >= 0 and B11·B22 >= ((B12 + B21)/2)²",
        )


@dataclass(frozen=True)
class Arm:
    """Parameters of a planar two-link arm (link 1 upper arm, link 2 forearm).

    All values are SI. Instances are immutable and hashable; derive variants
    with :meth:`replace`, :meth:`scaled` and :meth:`with_load`. Other ways to build one:
    :meth:`from_com_inertia` (inertia about the centre of mass), :meth:`from_anthropometry`
    (from stature and body mass), :meth:`from_toml` and :meth:`from_mapping`.

    Every arm is validated on construction (docs/arm.md): finite values, ``0.001 <= M <= 1000`` kg,
    ``0.001 <= L <= 3`` m, ``0 < S <= L``, ``M S² <= I <= M L²``, ``|B_ij| <= 100`` N·m·s/rad with a
    dissipative (positive semi-definite) symmetric part of B. Anything else raises
    :class:`~armtraj.InputError` naming the parameter.

    Attributes
    ----------
    M1, M2 : float
        Link masses, kg.
    L1, L2 : float
        Link lengths (shoulder to elbow, elbow to hand), m.
    S1, S2 : float
        Distance from the proximal joint of each link to its centre of mass, m.
    I1, I2 : float
        Moment of inertia of each link about its own proximal joint, kg·m²
        (the reading of Eq. 7 of Wada et al. 2001 fixed by docs/conventions.md).
        :attr:`I1_com`, :attr:`I2_com` give them about the centre of mass.
    B11, B12, B21, B22 : float
        Joint viscosity matrix ``B`` (N·m·s/rad): ``B_ij`` is the torque at
        joint ``i`` per unit angular velocity of joint ``j``. This is the
        constant ("table") viscosity; which viscosity a criterion uses is
        chosen at solve time.
    name : str
        A label for reports (not used in computations).
    """

    M1: float = 1.4950
    M2: float = 1.0600
    L1: float = 0.2750
    L2: float = 0.3570
    S1: float = 0.1130
    S2: float = 0.1600
    I1: float = 0.0294
    I2: float = 0.0405
    B11: float = 0.7
    B12: float = 0.18
    B21: float = 0.18
    B22: float = 0.8
    name: str = field(default="wada2004", compare=False)

    def __post_init__(self):
        values = {f: _as_real("arm", f, getattr(self, f)) for f in _LINK_FIELDS + _B_FIELDS}
        _check_parameters(values, "arm")
        for f, v in values.items():
            object.__setattr__(self, f, v)

    @property
    def B(self) -> np.ndarray:
        """The constant viscosity matrix, shape (2, 2), N·m·s/rad."""
        return np.array([[self.B11, self.B12], [self.B21, self.B22]])

    @property
    def reach(self) -> tuple[float, float]:
        """Inner and outer radius (m) of the reachable annulus around the shoulder."""
        return abs(self.L1 - self.L2), self.L1 + self.L2

    @property
    def I1_com(self) -> float:
        """Moment of inertia of link 1 about its centre of mass, kg·m²: ``I1 - M1 S1²``."""
        return self.I1 - self.M1 * self.S1**2

    @property
    def I2_com(self) -> float:
        """Moment of inertia of link 2 about its centre of mass, kg·m²: ``I2 - M2 S2²``."""
        return self.I2 - self.M2 * self.S2**2

    def replace(self, **changes) -> Arm:
        """Return a copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def idealized(cls, base: Arm | None = None, **changes) -> Arm:
        """An arm outside the human range, for mathematical limits (e.g. massless links).

        ``base`` (default the ``wada2004`` preset) with ``changes``, checked only for being
        finite numbers with positive lengths: the plausibility ranges of the constructor
        (masses from 1 g, inertias between M·S² and M·L², a dissipative B) are not applied.
        For tests of limiting cases, such as links with inertia but almost no mass, whose
        torque-change optimum is the angle-jerk quintic; not for modelling a subject.
        """
        base = cls() if base is None else base
        values = {f: getattr(base, f) for f in _LINK_FIELDS + _B_FIELDS}
        values.update(changes)
        arm = object.__new__(cls)
        for f in _LINK_FIELDS + _B_FIELDS:
            v = _as_real("arm", f, values.pop(f))
            if not math.isfinite(v) or (f[0] in "LS" and not v > 0):
                raise _ParamError("arm", f"{f} = {_num(v)} must be finite (and > 0 for a length)")
            object.__setattr__(arm, f, v)
        if values:
            raise _ParamError("arm", f"unknown parameters {sorted(values)}")
        object.__setattr__(arm, "name", "idealized")
        return arm

    @classmethod
    def from_com_inertia(cls, M1, M2, L1, L2, S1, S2, I1_com, I2_com, **others) -> Arm:
        """An arm whose moments of inertia are given about each link's centre of mass.

        Anthropometric tables and OpenSim models give the inertia about the centre of mass;
        the dynamics (Eq. 7 of Wada et al. 2001) use it about the proximal joint. The
        parallel-axis theorem converts: ``I_i = I_i_com + M_i S_i²``.

        Parameters
        ----------
        M1, M2 : float
            Link masses, kg.
        L1, L2, S1, S2 : float
            Link lengths and centre-of-mass distances from the proximal joint, m.
        I1_com, I2_com : float
            Moments of inertia about each link's centre of mass, kg·m², >= 0, about the axis
            normal to the plane of motion.
        **others
            ``B11 B12 B21 B22`` (N·m·s/rad) and ``name``, as for :class:`Arm`.

        Raises
        ------
        InputError
            If ``I_com`` is negative or not a number, or the resulting arm is implausible.
        """
        vals = {"M1": M1, "M2": M2, "S1": S1, "S2": S2, "I1_com": I1_com, "I2_com": I2_com}
        v = {k: _as_real("arm", k, x) for k, x in vals.items()}
        for k in _COM_FIELDS:
            if not math.isfinite(v[k]) or v[k] < 0.0:
                raise _ParamError(
                    "arm",
                    f"{k} = {_num(v[k])} kg·m² must be a finite number >= 0 "
                    "(moment of inertia about the centre of mass)",
                )
        return cls(
            M1=M1,
            M2=M2,
            L1=L1,
            L2=L2,
            S1=S1,
            S2=S2,
            I1=v["I1_com"] + v["M1"] * v["S1"] * v["S1"],
            I2=v["I2_com"] + v["M2"] * v["S2"] * v["S2"],
            **others,
        )

    @classmethod
    def from_anthropometry(
        cls,
        height: float,
        mass: float,
        sex: str = "male",
        *,
        upper_arm_length: float | None = None,
        forearm_length: float | None = None,
        hand_length: float | None = None,
        hand_load: float = 0.0,
        name: str | None = None,
        **viscosity,
    ) -> Arm:
        """A subject's arm from stature and body mass, by de Leva (1996), Table 4.

        de Leva, P. (1996). Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters.
        J. Biomech. 29(9), 1223-1230. Masses are fractions of body mass, lengths fractions of
        stature (or measured), centres of mass and radii of gyration fractions of the segment
        length; the table values used are listed in docs/arm.md and
        :mod:`armtraj._model.anthropometry`.

        Link 1 is the upper arm (shoulder to elbow joint centre). Link 2 is the forearm and the
        hand as one rigid segment (a fixed wrist, as when gripping a handle): the hand keeps
        its own mass, centre of mass and inertia, and link 2 ends at the hand's centre of mass,
        the point whose path armtraj computes. The radii of gyration are the table's
        "transverse" ones, about the medio-lateral (flexion) axis.

        Parameters
        ----------
        height : float
            Stature, m (0.5 to 2.6).
        mass : float
            Body mass, kg (5 to 400).
        sex : {"male", "female"}
            Which half of the table.
        upper_arm_length, forearm_length, hand_length : float, optional
            Measured lengths, m: shoulder to elbow joint centre, elbow to wrist joint centre,
            wrist joint centre to the third metacarpale. Default: the table's, scaled by stature.
        hand_load : float
            A point mass held at the hand (kg, >= 0), folded in with :meth:`with_load`.
        name : str, optional
            Label (default: ``"de Leva 1996, male, 1.8 m, 75 kg"`` and so on).
        **viscosity
            ``B11 B12 B21 B22`` (N·m·s/rad). Default: those of the ``wada2004`` preset; the
            table has no viscosity.

        Returns
        -------
        Arm

        Raises
        ------
        InputError
            If an argument is out of range (the message names it).
        """
        links = anthropometric_links(
            height, mass, sex, upper_arm_length=upper_arm_length, forearm_length=forearm_length, hand_length=hand_length
        )
        label = (
            name
            if name is not None
            else (f"de Leva 1996, {SEXES[str(sex).strip().lower()]}, {float(height):g} m, {float(mass):g} kg")
        )
        arm = cls(**{f: links[f] for f in _LINK_FIELDS}, **viscosity, name=label)
        load = _as_real("arm", "hand_load", hand_load)
        if not (math.isfinite(load) and 0.0 <= load <= MAX_MASS):
            raise _ParamError("arm", f"hand_load = {_num(load)} kg: expected a mass from 0 to {MAX_MASS:g} kg")
        loaded = arm.with_load(load)
        return loaded if name is None else loaded.replace(name=name)

    def scaled(
        self,
        L1: float | None = None,
        L2: float | None = None,
        *,
        M1: float | None = None,
        M2: float | None = None,
        mass_factor: float | None = None,
    ) -> Arm:
        """Scale to a subject's segment lengths and/or masses.

        **Lengths**, by geometric similarity. Each link is assumed to be a uniformly scaled copy of
        the reference link (same shape and density). With ``r = L / L_ref`` per link:
        ``S ∝ r``, ``M ∝ r³``, ``I ∝ r⁵``. This is an assumption, not a
        measurement: real forearms and upper arms do not scale isometrically,
        but it is the rule used to derive per-subject parameters from a
        reference arm (Wada et al. 2001 used the ratio of arm lengths).

        **Masses**, after the lengths: the same geometry with another density. With
        ``k = M_new / M`` per link, ``M`` and ``I`` are multiplied by ``k`` and ``L``, ``S`` are
        kept. Give the target masses ``M1, M2`` or one ``mass_factor`` for both links (e.g. the
        ratio of body masses, subject / reference).

        The viscosity is left unchanged.

        Parameters
        ----------
        L1, L2 : float, optional
            The subject's upper-arm and forearm lengths, m (default: unchanged).
        M1, M2 : float, optional
            The subject's link masses, kg (after length scaling; default: as length scaling gives).
        mass_factor : float, optional
            Factor for both links' masses and inertias (> 0); not together with ``M1``/``M2``.

        Raises
        ------
        InputError
            If a value is not a positive finite number, ``mass_factor`` is combined with
            ``M1``/``M2``, or the result is not a plausible arm.
        """

        def pos(k, v):
            x = _as_real("arm.scaled", k, v)
            if not math.isfinite(x) or x <= 0.0:
                raise _ParamError("arm.scaled", f"{k} must be a positive finite number, got {_num(x)}")
            return x

        if mass_factor is not None and (M1 is not None or M2 is not None):
            raise _ParamError("arm.scaled", "give mass_factor or the masses M1, M2, not both")
        L1 = self.L1 if L1 is None else pos("L1", L1)
        L2 = self.L2 if L2 is None else pos("L2", L2)
        for i, L in (("1", L1), ("2", L2)):  # before the powers below, which would overflow
            if L > MAX_LENGTH:
                raise _ParamError(
                    "arm.scaled",
                    f"L{i} = {_num(L)} m is not a plausible link length; expected 0 < L{i} <= {MAX_LENGTH:g} m",
                )
        r1, r2 = L1 / self.L1, L2 / self.L2
        try:  # the same expressions as ever: scaled arms stay bit-identical
            p = dict(
                L1=L1,
                L2=L2,
                S1=self.S1 * r1,
                S2=self.S2 * r2,
                M1=self.M1 * r1**3,
                M2=self.M2 * r2**3,
                I1=self.I1 * r1**5,
                I2=self.I2 * r2**5,
            )
        except OverflowError:
            raise _ParamError(
                "arm.scaled",
                f"scaling from L = ({_num(self.L1)}, {_num(self.L2)}) m to "
                f"({_num(L1)}, {_num(L2)}) m overflows the masses and inertias",
            ) from None
        label = f"{self.name} scaled to L=({L1:g}, {L2:g}) m"
        if mass_factor is not None:
            k = pos("mass_factor", mass_factor)
            for i in "12":
                if p["M" + i] * k > MAX_MASS:
                    raise _ParamError(
                        "arm.scaled",
                        f"mass_factor = {_num(k)} makes M{i} = {_num(p['M' + i] * k)} kg; "
                        f"expected masses up to {MAX_MASS:g} kg",
                    )
            p.update(M1=p["M1"] * k, M2=p["M2"] * k, I1=p["I1"] * k, I2=p["I2"] * k)
            label += f", masses ×{k:g}"
        for i, target in (("1", M1), ("2", M2)):
            if target is not None:
                m = pos("M" + i, target)
                p["I" + i] = p["I" + i] * (m / p["M" + i])
                p["M" + i] = m
        if M1 is not None or M2 is not None:
            label += f", M=({p['M1']:g}, {p['M2']:g}) kg"
        _check_parameters({**p, **{f: getattr(self, f) for f in _B_FIELDS}}, "arm.scaled")
        return self.replace(**p, name=label)

    def with_load(self, mass: float, distance: float | None = None) -> Arm:
        """Fold a point mass held in the hand into link 2 (exactly).

        A manipulandum handle or a held object moves rigidly with the forearm. As a point mass
        ``m`` at distance ``d`` from the elbow along link 2 it changes link 2 to

        * ``M2' = M2 + m``,
        * ``S2' = (M2 S2 + m d) / M2'``,
        * ``I2' = I2 + m d²`` (about the elbow: inertias about one axis add),

        which leaves Eq. (7) of Wada et al. (2001) exact, gravity included. An object with a
        size of its own adds its inertia about its centre of mass to ``I2'`` as well; give that
        arm with :meth:`from_com_inertia` instead.

        Parameters
        ----------
        mass : float
            The load, kg (>= 0; 0 returns an equal arm).
        distance : float, optional
            Its distance from the elbow along link 2, m, in (0, L2]. Default: ``L2``, the hand.

        Returns
        -------
        Arm
        """
        m = _as_real("arm.with_load", "mass", mass)
        if not math.isfinite(m) or not 0.0 <= m <= MAX_MASS:
            raise _ParamError(
                "arm.with_load", f"mass = {_num(m)} kg (the load): expected a mass from 0 to {MAX_MASS:g} kg"
            )
        d = self.L2 if distance is None else _as_real("arm.with_load", "distance", distance)
        if not math.isfinite(d) or not 0.0 < d <= self.L2:
            raise _ParamError(
                "arm.with_load",
                f"distance = {_num(d)} m (of the load from the elbow): expected 0 < distance <= L2 = {_num(self.L2)} m",
            )
        if m == 0.0:
            return self
        M2 = self.M2 + m
        return self.replace(
            M2=M2,
            S2=(self.M2 * self.S2 + m * d) / M2,
            I2=self.I2 + m * d * d,
            name=f"{self.name} + {m:g} kg in the hand",
        )

    def to_dict(self) -> dict[str, Any]:
        """Parameters as a plain dict (JSON friendly), with ``B`` as a 2×2 list."""
        d = {f: getattr(self, f) for f in _LINK_FIELDS}
        d["B"] = self.B.tolist()
        d["name"] = self.name
        return d

    @classmethod
    def from_toml(cls, path: str | Path, *, _chain: tuple[Path, ...] = ()) -> Arm:
        """Load an arm from a TOML file.

        The keys (top level or inside an ``[arm]`` table) are those of :meth:`from_mapping`; the
        layouts are in docs/arm.md. A ``preset`` naming another TOML file is read relative to
        this file's directory; a preset chain that comes back to a file already being read is an
        input error.

        Raises
        ------
        InputError
            If the file cannot be read, is not valid TOML, or describes no valid arm; the
            message names the file.
        """
        p = Path(path)
        where = f"arm file {str(p)!r}"
        key = p.resolve()
        if key in _chain:
            cycle = " -> ".join(c.name for c in (*_chain, key))
            raise InputError(
                f"{where}: the presets form a cycle ({cycle}); a preset must not name a file that is already being read"
            )
        if len(_chain) >= _MAX_PRESET_DEPTH:
            raise InputError(f"{where}: more than {_MAX_PRESET_DEPTH} arm files name each other as presets")
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as exc:
            raise InputError(f"{where}: cannot read ({exc.strerror})") from None
        except UnicodeDecodeError as exc:
            raise InputError(f"{where}: not UTF-8 text (byte {exc.start})") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"{where}: not valid TOML ({exc})") from None
        if "arm" in data and isinstance(data["arm"], dict):
            data = data["arm"]
        return cls.from_mapping(data, source=where, _chain=(*_chain, key), _base_dir=p.parent)

    @classmethod
    def from_mapping(
        cls,
        data: Mapping[str, Any],
        source: str = "arm",
        *,
        _chain: tuple[Path, ...] = (),
        _base_dir: Path | None = None,
    ) -> Arm:
        """Build an arm from a mapping with the keys of an arm TOML file (docs/arm.md).

        One of three forms, then the modifiers:

        * **full**: ``M1 M2 L1 L2 S1 S2`` and, per link, ``I1``/``I2`` (about the proximal joint)
          or ``I1_com``/``I2_com`` (about the centre of mass, :meth:`from_com_inertia`);
        * **scaled**: the base ``preset`` (default ``wada2004``), scaled by :meth:`scaled` to the
          lengths ``L1, L2`` and/or the masses ``M1, M2`` (each pair complete), or unchanged if
          none is given;
        * **anthropometric**: ``height`` (m) and ``body_mass`` (kg), optional ``sex`` and measured
          ``upper_arm_length, forearm_length, hand_length`` (:meth:`from_anthropometry`);

        then ``mass_factor`` (not with the anthropometric form or with ``M1, M2`` in the scaled
        form), ``B11 B12 B21 B22`` (default: the base preset's) and ``hand_load`` (kg,
        :meth:`with_load`), in this order. ``name`` labels the arm; ``shoulder``, ``facing`` and
        ``side`` (of a subjects file) are ignored.

        Parameters
        ----------
        data : mapping
            The keys and values.
        source : str
            Where the mapping comes from, put in front of every error message (e.g.
            ``"arm file 'a.toml'"`` or ``"arms.toml, subject 'S1'"``).

        Raises
        ------
        InputError
            If a key is unknown, a form is incomplete or mixed, a value is not a number or out of
            range, or a preset is unknown or forms a cycle. The message starts with ``source``.
        """
        try:
            return cls._from_mapping(data, source, _chain, _base_dir)
        except _ParamError as exc:
            raise InputError(f"{source}: {exc.detail}") from None

    @classmethod
    def _from_mapping(cls, data, source, chain, base_dir) -> Arm:
        known = (
            set(_LINK_FIELDS)
            | set(_B_FIELDS)
            | set(_COM_FIELDS)
            | set(_ANTHRO_KEYS)
            | set(_MODIFIER_KEYS)
            | set(_FRAME_KEYS)
            | {"preset", "name"}
        )
        unknown = sorted(set(data) - known, key=str)
        if unknown:
            raise InputError(
                f"{source}: unknown key(s) {', '.join(map(str, unknown))}; expected "
                f"{', '.join(_LINK_FIELDS + _COM_FIELDS + _B_FIELDS)}, or height, body_mass, sex, "
                "upper_arm_length, forearm_length, hand_length; and optional preset, mass_factor, "
                "hand_load, name (docs/arm.md)"
            )
        numeric = set(_LINK_FIELDS) | set(_B_FIELDS) | set(_COM_FIELDS) | set(_ANTHRO_KEYS) | set(_MODIFIER_KEYS)
        numeric -= {"sex"}
        for k in sorted(set(data) & numeric):
            _as_real(source, k, data[k])
        if not set(data) - set(_FRAME_KEYS) - {"name"}:
            raise InputError(
                f"{source}: no arm parameters; give M1 M2 L1 L2 S1 S2 I1 I2, or L1 and L2 to scale "
                "the preset, or height and body_mass (docs/arm.md)"
            )
        name = str(data.get("name", source))
        b = {f: data[f] for f in _B_FIELDS if f in data}
        links = [f for f in _LINK_FIELDS + _COM_FIELDS if f in data]
        anthro = [k for k in _ANTHRO_KEYS if k in data]

        if anthro:
            clash = [k for k in (*links, "preset", "mass_factor") if k in data]
            if clash:
                raise InputError(
                    f"{source}: {', '.join(clash)} cannot be combined with the anthropometric keys "
                    f"({', '.join(anthro)}); the arm comes from height and body_mass alone"
                )
            missing = [k for k in ("height", "body_mass") if k not in data]
            if missing:
                raise InputError(
                    f"{source}: an anthropometric arm needs height (m) and body_mass (kg); missing {', '.join(missing)}"
                )
            try:
                arm = cls.from_anthropometry(
                    data["height"],
                    data["body_mass"],
                    data.get("sex", "male"),
                    **{k: data[k] for k in ("upper_arm_length", "forearm_length", "hand_length") if k in data},
                    **b,
                    name=name,
                )
            except _ParamError:
                raise
            except InputError as exc:  # the argument names of from_anthropometry are the keys, bar one
                raise InputError(f"{source}: {str(exc).replace('mass:', 'body_mass:', 1)}") from None
            return cls._loaded(arm, data, name, source)

        base = cls._preset(data.get("preset", "wada2004"), source, chain, base_dir)
        for i in "12":
            if f"I{i}" in data and f"I{i}_com" in data:
                raise InputError(
                    f"{source}: give I{i} (about {_JOINT[i]}) or I{i}_com (about the centre of mass), not both"
                )
        full = all(f in data for f in ("M1", "M2", "L1", "L2", "S1", "S2")) and all(
            f"I{i}" in data or f"I{i}_com" in data for i in "12"
        )
        if full:
            p = {f: data[f] for f in ("M1", "M2", "L1", "L2", "S1", "S2")}
            for i in "12":  # the parallel-axis theorem for a centre-of-mass inertia
                p[f"I{i}"] = (
                    data[f"I{i}"]
                    if f"I{i}" in data
                    else float(data[f"I{i}_com"]) + float(data[f"M{i}"]) * float(data[f"S{i}"]) * float(data[f"S{i}"])
                )  # S * S: a product overflows to inf, ** raises
                if f"I{i}_com" in data and not (
                    math.isfinite(float(data[f"I{i}_com"])) and float(data[f"I{i}_com"]) >= 0.0
                ):
                    raise _ParamError(
                        source,
                        f"I{i}_com = {_num(data[f'I{i}_com'])} kg·m² must be a finite "
                        "number >= 0 (moment of inertia about the centre of mass)",
                    )
            if "mass_factor" in data:
                k = cls._positive(source, "mass_factor", data["mass_factor"])
                for i in "12":
                    p[f"M{i}"], p[f"I{i}"] = float(p[f"M{i}"]) * k, float(p[f"I{i}"]) * k
            arm = base.replace(**p, **b, name=name)
            return cls._loaded(arm, data, name, source)
        scalable = {"L1", "L2", "M1", "M2"}
        pairs_ok = ("L1" in data) == ("L2" in data) and ("M1" in data) == ("M2" in data)
        if set(links) <= scalable and pairs_ok:
            if "mass_factor" in data and "M1" in data:
                raise InputError(f"{source}: give mass_factor or the masses M1, M2, not both")
            kw = {k: data[k] for k in ("L1", "L2", "M1", "M2", "mass_factor") if k in data}
            arm = base.scaled(**kw) if kw else base
            return cls._loaded(arm.replace(**b, name=name), data, name, source)
        missing = [f for f in _LINK_FIELDS if f not in data and not (f[0] == "I" and f"{f}_com" in data)]
        raise InputError(
            f"{source}: incomplete arm; missing {', '.join(missing)} "
            "(give all of M1 M2 L1 L2 S1 S2 I1 I2 (or I1_com I2_com), or only L1 and L2 and/or M1 "
            "and M2 to scale the preset)"
        )

    @staticmethod
    def _positive(source, k, v) -> float:
        x = _as_real(source, k, v)
        if not math.isfinite(x) or x <= 0.0:
            raise _ParamError(source, f"{k} must be a positive finite number, got {_num(x)}")
        return x

    @classmethod
    def _loaded(cls, arm: Arm, data, name: str, source: str) -> Arm:
        if "hand_load" not in data:
            return arm
        m = float(data["hand_load"])
        if not (math.isfinite(m) and 0.0 <= m <= MAX_MASS):
            raise _ParamError(source, f"hand_load = {_num(m)} kg: expected a mass from 0 to {MAX_MASS:g} kg")
        return arm.with_load(m).replace(name=name)

    @classmethod
    def _preset(cls, preset, source, chain, base_dir) -> Arm:
        if not isinstance(preset, str) or not preset:
            raise InputError(f"{source}: preset must be a preset name or a TOML file name, got {preset!r}")
        if preset in PRESETS:
            return PRESETS[preset]
        path = Path(preset)
        if base_dir is not None and not path.is_absolute():
            path = base_dir / path
        if path.suffix == ".toml" or path.exists():
            return cls.from_toml(path, _chain=chain)
        raise InputError(f"{source}: unknown preset {preset!r}; expected one of {', '.join(PRESETS)} or a .toml file")


#: Named parameter sets. ``wada2004`` is Table 1 of Wada & Kawato (2004).
PRESETS: dict[str, Arm] = {"wada2004": Arm()}


def get_arm(arm: Arm | str | Path | None = None) -> Arm:
    """Resolve an ``arm=`` argument: an :class:`Arm`, a preset name, or a TOML path."""
    if arm is None:
        return PRESETS["wada2004"]
    if isinstance(arm, Arm):
        return arm
    if isinstance(arm, (str, Path)):
        s = str(arm)
        if s in PRESETS:
            return PRESETS[s]
        if s.endswith(".toml") or Path(s).exists():
            return Arm.from_toml(s)
        raise InputError(f"arm: unknown preset {s!r}; expected one of {', '.join(PRESETS)} or a .toml file")
    raise InputError(f"arm: expected an Arm, a preset name or a TOML path, got {type(arm).__name__}")
