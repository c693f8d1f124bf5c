"""Arm.from_anthropometry against de Leva (1996), Table 4, computed here by hand from the table's numbers."""

import numpy as np
import pytest

import armtraj
from armtraj import Arm, InputError
from armtraj._model.anthropometry import DE_LEVA_1996, REFERENCE_SUBJECT

# de Leva (1996), Table 4, typed again from the paper (independently of the module's table):
# length mm, mass %, CM % from the proximal end, transverse radius of gyration %.
TABLE = {
    "male": {
        "upper_arm": (281.7, 2.71, 57.72, 26.9),
        "forearm": (268.9, 1.62, 45.74, 26.5),
        "hand": (86.2, 0.61, 79.00, 51.3),
        "stature": 1741.0,
    },
    "female": {
        "upper_arm": (275.1, 2.55, 57.54, 26.0),
        "forearm": (264.3, 1.38, 45.59, 25.7),
        "hand": (78.0, 0.56, 74.74, 45.4),
        "stature": 1735.0,
    },
}


def by_hand(sex, height, mass, lengths=None):
    t = TABLE[sex]
    lu, lf, lh = lengths or [t[k][0] / t["stature"] * height for k in ("upper_arm", "forearm", "hand")]
    mu, mf, mh = (t[k][1] / 100 * mass for k in ("upper_arm", "forearm", "hand"))
    su, sf, sh = t["upper_arm"][2] / 100 * lu, t["forearm"][2] / 100 * lf, lf + t["hand"][2] / 100 * lh
    ku, kf, kh = t["upper_arm"][3] / 100 * lu, t["forearm"][3] / 100 * lf, t["hand"][3] / 100 * lh
    M2 = mf + mh
    return dict(
        M1=mu,
        L1=lu,
        S1=su,
        I1=mu * (ku**2 + su**2),
        M2=M2,
        L2=sh,
        S2=(mf * sf + mh * sh) / M2,
        I2=mf * (kf**2 + sf**2) + mh * (kh**2 + sh**2),
    )


@pytest.mark.parametrize("sex", ["male", "female"])
def test_reference_subject_matches_the_table(sex):
    height, mass = REFERENCE_SUBJECT[sex]
    a = Arm.from_anthropometry(height, mass, sex)
    want = by_hand(sex, height, mass)
    for k, v in want.items():
        assert getattr(a, k) == pytest.approx(v, rel=1e-13), k
    # The reference subject has the table's own lengths, in m.
    assert a.L1 == pytest.approx(TABLE[sex]["upper_arm"][0] / 1000, rel=1e-14)
    assert a.L2 == pytest.approx(
        (TABLE[sex]["forearm"][0] + TABLE[sex]["hand"][2] / 100 * TABLE[sex]["hand"][0]) / 1000, rel=1e-14
    )
    assert a.M1 == pytest.approx(TABLE[sex]["upper_arm"][1] / 100 * mass, rel=1e-15)
    # Viscosity: the wada2004 preset's (the table has none).
    np.testing.assert_array_equal(a.B, Arm().B)


def test_male_numbers():
    # A male of 1.80 m, 80 kg, written out: M1 = 0.0271 * 80 = 2.168 kg, L1 = 0.2817 * 1.80 / 1.741 m.
    a = Arm.from_anthropometry(1.80, 80.0)
    assert a.M1 == pytest.approx(2.168, rel=1e-14)
    assert a.M2 == pytest.approx((0.0162 + 0.0061) * 80, rel=1e-14)
    assert a.L1 == pytest.approx(0.2817 * 1.80 / 1.741, rel=1e-14)
    assert a.S1 == pytest.approx(0.5772 * a.L1, rel=1e-14)
    assert a.I1_com == pytest.approx(2.168 * (0.269 * a.L1) ** 2, rel=1e-13)
    assert a.name == "de Leva 1996, male, 1.8 m, 80 kg"


def test_scaling_with_stature_and_mass():
    a = Arm.from_anthropometry(1.60, 60.0, "f")
    b = Arm.from_anthropometry(1.60 * 1.1, 60.0 * 1.3, "female")
    assert b.L1 == pytest.approx(1.1 * a.L1) and b.L2 == pytest.approx(1.1 * a.L2)
    assert b.S2 == pytest.approx(1.1 * a.S2)
    assert b.M1 == pytest.approx(1.3 * a.M1) and b.M2 == pytest.approx(1.3 * a.M2)
    assert b.I1 == pytest.approx(1.3 * 1.1**2 * a.I1) and b.I2 == pytest.approx(1.3 * 1.1**2 * a.I2)


def test_measured_lengths():
    lengths = (0.31, 0.27, 0.09)
    a = Arm.from_anthropometry(
        1.75, 70.0, upper_arm_length=lengths[0], forearm_length=lengths[1], hand_length=lengths[2]
    )
    want = by_hand("male", 1.75, 70.0, lengths)
    for k, v in want.items():
        assert getattr(a, k) == pytest.approx(v, rel=1e-13), k
    # Only one measured: the others from stature.
    b = Arm.from_anthropometry(1.75, 70.0, forearm_length=0.27)
    assert b.L1 == pytest.approx(0.2817 / 1.741 * 1.75) and b.L2 == pytest.approx(0.27 + 0.79 * 0.0862 / 1.741 * 1.75)


def test_hand_load_and_viscosity():
    a = Arm.from_anthropometry(1.75, 70.0, hand_load=0.5, B11=1.0, name="S3")
    base = Arm.from_anthropometry(1.75, 70.0)
    assert a.M2 == pytest.approx(base.M2 + 0.5) and a.I2 == pytest.approx(base.I2 + 0.5 * base.L2**2)
    assert a.B11 == 1.0 and a.B22 == Arm().B22 and a.name == "S3"


def test_module_table_is_the_papers():
    for sex, rows in TABLE.items():
        for seg in ("upper_arm", "forearm", "hand"):
            r = DE_LEVA_1996[sex][seg]
            assert (r.length_mm, r.mass_pct, r.com_pct, r.r_transverse_pct) == rows[seg]
    assert DE_LEVA_1996["male"]["hand"].r_sagittal_pct == 62.8
    assert DE_LEVA_1996["female"]["forearm"].r_longitudinal_pct == 9.4


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(height=float("nan"), mass=70), r"^height: expected a value from 0.5 to 2.6 m, got nan$"),
        (dict(height=1e300, mass=70), r"^height: .* got 1e\+300$"),
        (dict(height=1.8, mass=1e300), r"^mass: expected a value from 5 to 400 kg, got 1e\+300$"),
        (dict(height=1.8, mass=-70), r"^mass: "),
        (dict(height="tall", mass=70), r"^height: expected a number in m, got 'tall'$"),
        (dict(height=1.8, mass=70, sex="x"), r"^sex: unknown value 'x'"),
        (dict(height=1.8, mass=70, forearm_length=0.0), r"^forearm_length: expected a value above 0 to 1 m, got 0.0$"),
        (dict(height=1.8, mass=70, hand_length=np.float64(5.0)), r"^hand_length: .* got 5.0$"),
        (dict(height=1.8, mass=70, hand_load=-1), r"hand_load = -1.0 kg"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(InputError, match=match):
        Arm.from_anthropometry(**kwargs)


def test_toml_anthropometric_form(tmp_path):
    f = tmp_path / "s1.toml"
    f.write_text(
        'height = 1.62\nbody_mass = 55.0\nsex = "female"\nforearm_length = 0.25\nhand_load = 0.3\nname = "S1"\n'
    )
    a = Arm.from_toml(f)
    assert a == Arm.from_anthropometry(1.62, 55.0, "female", forearm_length=0.25, hand_load=0.3)
    assert a.name == "S1"
    g = tmp_path / "mixed.toml"
    g.write_text("height = 1.62\nbody_mass = 55.0\nL1 = 0.3\n")
    with pytest.raises(InputError, match=r"mixed.toml.*L1 cannot be combined with the anthropometric keys"):
        Arm.from_toml(g)
    h = tmp_path / "bad.toml"
    h.write_text("height = 1.62\nbody_mass = 5500.0\n")
    with pytest.raises(InputError, match=r"bad.toml'?: body_mass: expected a value from 5 to 400 kg, got 5500.0"):
        Arm.from_toml(h)
    k = tmp_path / "half.toml"
    k.write_text("height = 1.62\n")
    with pytest.raises(InputError, match=r"half.toml.*missing body_mass"):
        Arm.from_toml(k)


def test_solves_with_an_anthropometric_arm():
    # A closed-form criterion (fast): the movement ends where it was asked to, with this arm's lengths.
    arm = Arm.from_anthropometry(1.70, 65.0, "female", hand_load=0.2)
    r = armtraj.solve("hj", start=(-0.1, 0.35), end=(0.2, 0.40), duration=0.6, arm=arm, samples=11)
    np.testing.assert_allclose(r.hand[[0, -1]], [[-0.1, 0.35], [0.2, 0.40]], atol=1e-12)
    np.testing.assert_allclose(armtraj.forward_kinematics(arm, r.theta), r.hand, atol=1e-12)
    assert r.arm == arm
