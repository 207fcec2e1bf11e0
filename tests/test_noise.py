"""Ground-noise budgets."""

import csv

import numpy as np
import pytest

from ssstack import example, frequency_response
from ssstack.app.cli import main
from ssstack.frequency.noise import (ligo_ham4, noise_budget, pendulum, peterson_acceleration_db,
                           peterson_displacement_asd, read_asd_csv)


def test_peterson_models_at_their_published_end_points():
    """Peterson (1993) Tables 3 and 4 at 0.1 s: A + B log10(0.1)."""
    assert peterson_acceleration_db(0.1, "nlnm")[0] == pytest.approx(-162.36 - 5.64)
    assert peterson_acceleration_db(0.1, "nhnm")[0] == pytest.approx(-108.73 + 17.23)
    assert np.isnan(peterson_acceleration_db(0.05, "nlnm")[0])
    # NLNM below NHNM everywhere they are defined
    f = np.logspace(-4, 1, 200)
    assert np.all(peterson_displacement_asd(f, "nlnm") < peterson_displacement_asd(f, "nhnm"))


def test_bundled_ligo_spectrum():
    """shared/data/README.md: about 4e-6 m/sqrt(Hz) at the 0.15 Hz microseism, 7e-10 at 10 Hz."""
    _, a = ligo_ham4([0.15, 10.0])
    assert a[0] == pytest.approx(3.7e-6, rel=0.1) and a[1] == pytest.approx(7e-10, rel=0.05)


def test_budget_is_transfer_times_ground_and_worst_case_bounds_it():
    st = example("40m-cubes")
    f = np.logspace(-1, 1, 80)
    nb = noise_budget(st, f, "nlnm")
    g = peterson_displacement_asd(f, "nlnm")
    frf = frequency_response(st, f)
    expected = g * np.sqrt(sum(np.abs(frf.tf(f"x_cm/{d}_g")) ** 2 for d in "xyz"))
    np.testing.assert_allclose(nb.asd[:, nb.sensors.index("x_cm")], expected, rtol=1e-12)
    for i, name in enumerate(nb.sensors):
        assert np.all(nb.asd[:, i] <= nb.worst_case * np.sqrt(3) * (1 + 1e-12))


def test_pendulum_stage():
    f = np.logspace(-2, 2, 100)
    P = pendulum(f, 1.0, 1e3)
    f0 = np.sqrt(9.80665) / (2 * np.pi)
    assert abs(P[0]) == pytest.approx(1.0, rel=1e-3)
    assert abs(pendulum([100 * f0], 1.0)[0]) == pytest.approx(1 / (100 ** 2 - 1), rel=1e-3)
    nb = noise_budget(example("40m-cubes"), f[f > 0.1], "ligo-ham4", pendulum_on="x_cm")
    i, j = nb.sensors.index("x_cm:test_mass"), nb.sensors.index("x_cm")
    np.testing.assert_allclose(nb.asd[:, i], np.abs(pendulum(nb.freq_hz, 1.0)) * nb.asd[:, j], rtol=1e-12)


def test_noise_cli_and_user_spectrum(tmp_path, capsys):
    spec = tmp_path / "g.csv"
    spec.write_text("freq_hz,asd\n0.01,1e-6\n100,1e-10\n")
    f, a = read_asd_csv(spec)
    assert len(f) == 2
    out = tmp_path / "n.csv"
    assert main(["noise", "40m-cubes", "--ground", str(spec), "--out", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    assert {"freq_hz", "ground_asd", "x_cm", "isotropic_worst_case"} <= set(rows[0])
    assert "x_cm: rms" in capsys.readouterr().out
    bad = tmp_path / "b.csv"
    bad.write_text("freq_hz,asd\n1,1e-6\n0.5,1e-7\n")
    assert main(["noise", "40m-cubes", "--ground", str(bad)]) == 2
