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
    with pytest.raises(Exception):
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


@pytest.mark.parametrize("text, match", [
    ("M1 = 1.0\nL1 = 0.3\n", "incomplete"),
    ("L1 = 0.3\nL2 = \n", "not valid TOML"),
    ("L1 = 0.3\nL2 = 'long'\n", "must be a number"),
    ("L1 = 0.3\nL2 = 0.3\nlength = 3\n", "unknown key"),
    ("L1 = -0.3\nL2 = 0.3\n", "positive"),
])
def test_bad_toml(tmp_path, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(InputError, match=match):
        Arm.from_toml(f)


def test_unknown_preset_and_bad_values():
    with pytest.raises(InputError, match="unknown preset"):
        armtraj.get_arm("gorilla")
    with pytest.raises(InputError, match="arm.M1"):
        Arm(M1=float("nan"))
    with pytest.raises(InputError, match="centre of mass"):
        Arm(S1=0.5)
