import dataclasses

import numpy as np
import pytest

import armtraj
from armtraj import Arm, InputError


def test_default_is_table1_of_wada2004():
    a = armtraj.get_arm("wada2004")
    assert (a.M1, a.M2, a.L1, a.L2) == (1.4950, 1.0600, 0.2750, 0.3570)
    assert (a.S1, a.S2, a.I1, a.I2) == (0.1130, 0.1600, 0.0294, 0.0405)
    np.testing.assert_array_equal(a.B, [[0.7, 0.18], [0.18, 0.8]])
    assert armtraj.get_arm(None) == a


def test_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        Arm().M1 = 2.0


def test_scaling_by_geometric_similarity():
    a = Arm()
    s = a.scaled(0.55, 0.357 * 1.1)
    r1, r2 = 2.0, 1.1
    assert s.L1 == 0.55 and s.S1 == pytest.approx(a.S1 * r1) and s.S2 == pytest.approx(a.S2 * r2)
    assert s.M1 == pytest.approx(a.M1 * r1**3) and s.M2 == pytest.approx(a.M2 * r2**3)
    assert s.I1 == pytest.approx(a.I1 * r1**5) and s.I2 == pytest.approx(a.I2 * r2**5)
    assert a.scaled(a.L1, a.L2) == a


def test_toml_full_and_lengths_only(tmp_path):
    f = tmp_path / "arm.toml"
    f.write_text("M1 = 2.0\nM2 = 1.0\nL1 = 0.3\nL2 = 0.35\nS1 = 0.12\nS2 = 0.15\nI1 = 0.03\nI2 = 0.04\nB11 = 1.0\n")
    a = Arm.from_toml(f)
    assert a.M1 == 2.0 and a.B11 == 1.0 and a.B22 == 0.8
    g = tmp_path / "subject.toml"
    g.write_text("L1 = 0.30\nL2 = 0.34\nshoulder = [0.1, -0.2]\n")
    b = armtraj.get_arm(str(g))
    assert b == Arm().scaled(0.30, 0.34).replace(name=b.name)


@pytest.mark.parametrize(
    "text, match",
    [
        ("M1 = 1.0\nL1 = 0.3\n", "incomplete"),
        ("L1 = 0.3\nL2 = \n", "not valid TOML"),
        ("L1 = 0.3\nL2 = 'long'\n", "must be a number"),
        ("L1 = 0.3\nL2 = 0.3\nlength = 3\n", "unknown key"),
        ("L1 = -0.3\nL2 = 0.3\n", "positive"),
    ],
)
def test_bad_toml(tmp_path, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(InputError, match=match):
        Arm.from_toml(f)


def test_unknown_preset_and_bad_values():
    with pytest.raises(InputError, match="unknown preset"):
        armtraj.get_arm("gorilla")
    with pytest.raises(InputError, match="arm: M1 must be a finite number"):
        Arm(M1=float("nan"))
    with pytest.raises(InputError, match="centre of mass"):
        Arm(S1=0.5)


# -- centre-of-mass inertia (parallel-axis theorem) ---------------------------------------------


def test_com_inertia_by_parallel_axis_theorem():
    # Uniform rods: I_com = M L²/12 about the middle, M L²/3 about the end.
    M1, L1, M2, L2 = 2.0, 0.3, 1.5, 0.36
    a = Arm.from_com_inertia(
        M1=M1, M2=M2, L1=L1, L2=L2, S1=L1 / 2, S2=L2 / 2, I1_com=M1 * L1**2 / 12, I2_com=M2 * L2**2 / 12, B11=0.5
    )
    assert a.I1 == pytest.approx(M1 * L1**2 / 3, rel=1e-15) and a.I2 == pytest.approx(M2 * L2**2 / 3, rel=1e-15)
    assert a.I1_com == pytest.approx(M1 * L1**2 / 12, rel=1e-14) and a.B11 == 0.5
    # The default arm: Table 1 gives I about the joint; about the centre of mass it is I - M S².
    d = Arm()
    assert d.I1_com == pytest.approx(0.0294 - 1.495 * 0.113**2, rel=1e-15)
    assert d.I2_com == pytest.approx(0.0405 - 1.06 * 0.16**2, rel=1e-15)
    # A point mass (I_com = 0) is the lower bound; a negative I_com is an error.
    assert Arm.from_com_inertia(1.0, 1.0, 0.3, 0.3, 0.1, 0.1, 0.0, 0.0).I1 == pytest.approx(0.01)
    with pytest.raises(InputError, match="I2_com = -0.001"):
        Arm.from_com_inertia(1.0, 1.0, 0.3, 0.3, 0.1, 0.1, 0.0, -0.001)


def test_com_inertia_in_toml(tmp_path):
    f = tmp_path / "com.toml"
    f.write_text("M1 = 2.0\nM2 = 1.5\nL1 = 0.3\nL2 = 0.36\nS1 = 0.15\nS2 = 0.18\nI1_com = 0.015\nI2 = 0.0648\n")
    a = Arm.from_toml(f)
    assert a.I1 == pytest.approx(0.015 + 2.0 * 0.15**2, rel=1e-15) and a.I2 == 0.0648
    g = tmp_path / "both.toml"
    g.write_text(
        "M1 = 2.0\nM2 = 1.5\nL1 = 0.3\nL2 = 0.36\nS1 = 0.15\nS2 = 0.18\nI1_com = 0.015\nI1 = 0.06\nI2 = 0.0648\n"
    )
    with pytest.raises(InputError, match=r"both.toml.*I1 \(about the shoulder\) or I1_com"):
        Arm.from_toml(g)


# -- a load in the hand -------------------------------------------------------------------------


def test_hand_load_against_rod_plus_point_mass():
    M, L, m = 1.2, 0.35, 0.8  # forearm as a uniform rod, a point mass at its end
    rod = Arm.from_com_inertia(M1=1.5, M2=M, L1=0.3, L2=L, S1=0.13, S2=L / 2, I1_com=0.01, I2_com=M * L**2 / 12)
    a = rod.with_load(m)
    s = (M * L / 2 + m * L) / (M + m)
    assert a.M2 == pytest.approx(M + m, rel=1e-15)
    assert a.S2 == pytest.approx(s, rel=1e-15)
    assert a.I2 == pytest.approx(M * L**2 / 3 + m * L**2, rel=1e-15)  # about the elbow
    assert a.I2_com == pytest.approx(M * L**2 / 12 + M * (s - L / 2) ** 2 + m * (L - s) ** 2, rel=1e-13)
    assert (a.M1, a.S1, a.I1, a.L2) == (rod.M1, rod.S1, rod.I1, rod.L2)
    # At another distance, and a zero load changes nothing.
    b = rod.with_load(m, distance=0.2)
    assert b.I2 == pytest.approx(M * L**2 / 3 + m * 0.04, rel=1e-15)
    assert rod.with_load(0.0) == rod
    for bad, match in ((-1.0, "mass = -1.0"), (float("inf"), "mass = inf"), (1e300, "mass = 1e"), ("1", "number")):
        with pytest.raises(InputError, match=match):
            rod.with_load(bad)
    with pytest.raises(InputError, match="distance = 0.5"):
        rod.with_load(1.0, distance=0.5)


def test_hand_load_gravity_torque():
    # Held still in the sagittal plane, the load adds m g L2 sin(theta1 + theta2) at the elbow.
    a, m = Arm(), 0.5
    th = np.array([[0.7, 1.1]])
    zero = np.zeros((1, 2))
    tau0 = armtraj.inverse_dynamics(a, th, zero, zero, "sagittal")
    tau1 = armtraj.inverse_dynamics(a.with_load(m), th, zero, zero, "sagittal")
    extra = m * 9.8 * a.L2 * np.sin(th[0, 0] + th[0, 1])
    np.testing.assert_allclose(tau1[0, 1] - tau0[0, 1], extra, rtol=1e-12)
    np.testing.assert_allclose(tau1[0, 0] - tau0[0, 0], extra + m * 9.8 * a.L1 * np.sin(th[0, 0]), rtol=1e-12)


def test_hand_load_and_mass_scaling_in_toml(tmp_path):
    f = tmp_path / "load.toml"
    f.write_text('L1 = 0.30\nL2 = 0.33\nmass_factor = 1.2\nhand_load = 0.4\nname = "S1 with handle"\n')
    a = Arm.from_toml(f)
    want = Arm().scaled(0.30, 0.33, mass_factor=1.2).with_load(0.4)
    assert a == want and a.name == "S1 with handle"
    g = tmp_path / "preset_only.toml"
    g.write_text("hand_load = 0.4\n")
    assert Arm.from_toml(g) == Arm().with_load(0.4)
    h = tmp_path / "masses.toml"
    h.write_text("L1 = 0.30\nL2 = 0.33\nM1 = 2.0\nM2 = 1.4\n")
    assert Arm.from_toml(h) == Arm().scaled(0.30, 0.33, M1=2.0, M2=1.4)
    k = tmp_path / "both.toml"
    k.write_text("L1 = 0.30\nL2 = 0.33\nM1 = 2.0\nM2 = 1.4\nmass_factor = 2\n")
    with pytest.raises(InputError, match="mass_factor or the masses"):
        Arm.from_toml(k)


def test_mass_scaling():
    a = Arm()
    s = a.scaled(mass_factor=1.25)
    assert (s.L1, s.L2, s.S1, s.S2) == (a.L1, a.L2, a.S1, a.S2)
    assert s.M1 == pytest.approx(1.25 * a.M1) and s.I2 == pytest.approx(1.25 * a.I2)
    assert s.I1_com == pytest.approx(1.25 * a.I1_com)
    t = a.scaled(0.55, a.L2, M1=3.0)
    r = 2.0
    assert t.M1 == 3.0 and t.I1 == pytest.approx(a.I1 * r**5 * 3.0 / (a.M1 * r**3)) and t.M2 == a.M2
    assert t.S1 == pytest.approx(a.S1 * r)
    with pytest.raises(InputError, match="mass_factor or the masses"):
        a.scaled(mass_factor=2.0, M1=1.0)
    with pytest.raises(InputError, match="mass_factor = 1e\\+300 makes M1"):
        a.scaled(mass_factor=1e300)
    with pytest.raises(InputError, match="mass_factor must be a positive finite number, got -1.0"):
        a.scaled(mass_factor=-1)


# -- validation: plausible parameters, one-line errors naming file, subject and parameter ----------


@pytest.mark.parametrize(
    "changes, match",
    [
        (dict(M1=1e300), r"arm: M1 = 1e\+300 kg is not a plausible link mass; expected 0.001 <= M1 <= 1000 kg"),
        (dict(M2=0.0), r"M2 = 0.0 kg"),
        (dict(M2=1e-9), r"M2 = 1e-09 kg"),  # would only underflow
        (dict(L1=1e-300, S1=1e-301), r"L1 = 1e-300 m"),
        (dict(L1=1e300), r"L1 = 1e\+300 m"),
        (dict(L2=-0.3), r"L2 = -0.3 m"),
        (dict(S2=0.4), r"S2 = 0.4 m puts the centre of mass outside link 2"),
        (dict(S1=-0.1), r"S1 = -0.1 m"),
        (dict(I1=0.01), r"I1 = 0.01 kg·m² \(about the shoulder\) is below M1·S1²"),
        (dict(I2=0.2), r"I2 = 0.2 kg·m² \(about the elbow\) is above M2·L2²"),
        (dict(I1=float("inf")), r"I1 must be a finite number \(kg·m²\), got inf"),
        (dict(B11=-0.1), r"viscosity B = \[\[-0.1, 0.18\]"),
        (dict(B12=2.0, B21=2.0), r"feed energy"),
        (dict(B22=1e300), r"B22 = 1e\+300 N·m·s/rad"),
        (dict(M1=np.float64(1e300)), r"M1 = 1e\+300 kg"),  # a plain number, not np.float64(...)
        (dict(M1="heavy"), r"M1 must be a number, got 'heavy'"),
        (dict(M1=True), r"M1 must be a number, got True"),
    ],
)
def test_implausible_parameters(changes, match):
    with pytest.raises(InputError, match=match) as err:
        Arm(**changes)
    assert "\n" not in str(err.value) and "np.float64" not in str(err.value)


def test_derived_inertia_names_its_cause():
    # A centre of mass far outside the link: the message names S1, not the inertia derived from it.
    with pytest.raises(InputError, match=r"^x: S1 = 1e\+300 m puts the centre of mass outside link 1"):
        Arm.from_mapping(dict(M1=1.0, M2=1.0, L1=0.3, L2=0.3, S1=1e300, S2=0.1, I1_com=0.0, I2=0.01), source="x")
    with pytest.raises(InputError, match=r"S1 = 1e\+300 m"):
        Arm.from_com_inertia(1.0, 1.0, 0.3, 0.3, 1e300, 0.1, 0.0, 0.0)


def test_plausible_edges_accepted():
    # The bounds themselves: all mass at the end (I = M L²), a point mass at the COM (I = M S²).
    Arm(M1=1000.0, L1=3.0, S1=3.0, I1=1000.0 * 9.0, B12=0.0, B21=0.0)
    Arm(I1=1.495 * 0.113**2, I2=1.06 * 0.357**2)
    Arm(B11=0.0, B12=0.0, B21=0.0, B22=0.0)
    Arm(B12=0.74, B21=0.74)  # B11 B22 = 0.56 >= 0.74² = 0.5476: still dissipative
    with pytest.raises(InputError, match="feed energy"):
        Arm(B12=0.75, B21=0.75)  # 0.5625 > 0.56


FULL = "M1 = 2.0\nM2 = 1.0\nL1 = 0.3\nL2 = 0.35\nS1 = 0.12\nS2 = 0.15\nI1 = 0.03\nI2 = 0.04\n"


def test_errors_name_the_source_and_parameter(tmp_path):
    f = tmp_path / "huge.toml"
    f.write_text(FULL.replace("M1 = 2.0", "M1 = 1e300"))
    with pytest.raises(InputError) as err:
        Arm.from_toml(f)
    assert str(err.value) == (
        f"arm file {str(f)!r}: M1 = 1e+300 kg is not a plausible link mass; expected 0.001 <= M1 <= 1000 kg"
    )
    # The source given by the caller (compare names the subject this way).
    with pytest.raises(InputError, match=r"^arms.toml \[S1\]: L2 = 1e\+300 m is not a plausible link length"):
        Arm.from_mapping({"L1": 0.3, "L2": 1e300}, source="arms.toml [S1]")
    with pytest.raises(InputError, match=r"^arms.toml \[S1\]: B12 must be a finite number \(N·m·s/rad\), got nan"):
        Arm.from_mapping({"L1": 0.3, "L2": 0.3, "B12": float("nan")}, source="arms.toml [S1]")
    with pytest.raises(InputError, match=r"^arms.toml \[S1\]: hand_load = -2.0 kg"):
        Arm.from_mapping({"L1": 0.3, "L2": 0.3, "hand_load": -2.0}, source="arms.toml [S1]")
    with pytest.raises(InputError, match=r"^S2: no arm parameters"):
        Arm.from_mapping({"name": "x"}, source="S2")


def test_subjects_file_names_file_and_subject(tmp_path):
    from armtraj.analysis import recordings as R

    p = tmp_path / "arms.toml"
    p.write_text("[S1]\nL1 = 0.3\nL2 = 0.3\nmass_factor = 1e300\n")
    with pytest.raises(InputError, match=r"arms.toml.*S1.*mass_factor = 1e\+300"):
        R.read_arms(p)


def test_preset_cycles_are_errors_not_recursion(tmp_path):
    a = tmp_path / "self.toml"
    a.write_text('preset = "self.toml"\nL1 = 0.3\nL2 = 0.3\n')
    with pytest.raises(InputError, match=r"self.toml'?: the presets form a cycle \(self.toml -> self.toml\)"):
        Arm.from_toml(a)
    (tmp_path / "b.toml").write_text('preset = "c.toml"\n')
    (tmp_path / "c.toml").write_text('preset = "b.toml"\n')
    with pytest.raises(InputError, match=r"cycle \(b.toml -> c.toml -> b.toml\)"):
        armtraj.get_arm(str(tmp_path / "b.toml"))


def test_preset_file_relative_to_the_file(tmp_path, monkeypatch):
    sub = tmp_path / "arms"
    sub.mkdir()
    (sub / "base.toml").write_text(FULL)
    (sub / "subject.toml").write_text('preset = "base.toml"\nL1 = 0.33\nL2 = 0.35\nhand_load = 0.2\n')
    monkeypatch.chdir(tmp_path)  # not the files' directory
    got = Arm.from_toml(sub / "subject.toml")
    assert got == Arm.from_toml(sub / "base.toml").scaled(0.33, 0.35).with_load(0.2)
    # A chain of presets that does not loop is fine, however it is spelled.
    (sub / "again.toml").write_text('preset = "./subject.toml"\n')
    assert Arm.from_toml(sub / "again.toml") == got


def test_cli_bad_arm_file_is_one_line(tmp_path, capsys):
    from armtraj.cli.app import main

    f = tmp_path / "huge.toml"
    f.write_text(FULL.replace("M2 = 1.0", "M2 = 1e300"))
    code = main(
        ["solve", "--criterion", "hj", "--start=-0.1,0.35", "--end", "0.2,0.45", "--duration", "0.6", "--arm", str(f)]
    )
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "huge.toml" in err and "M2 = 1e+300 kg" in err


def test_idealized_arm_skips_the_plausibility_ranges_but_not_finiteness():
    light = armtraj.Arm.idealized(M1=1e-12, M2=1e-12)
    assert light.M1 == 1e-12 and light.I1 == armtraj.Arm().I1 and light.name == "idealized"
    with pytest.raises(armtraj.InputError, match="M1"):
        armtraj.Arm().replace(M1=1e-12)  # the constructor keeps its ranges
    for bad in (dict(M1=float("nan")), dict(L1=0.0), dict(S2=-0.1), dict(X=1.0), dict(I1="a")):
        with pytest.raises(armtraj.InputError):
            armtraj.Arm.idealized(**bad)
