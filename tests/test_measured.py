"""Measured data files, the comparison, the catalogue's stack-file form and the diagnose CLI."""

import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from ssstack import example, frequency_response
from ssstack.model import extensions as fx
from ssstack.diagnosis.predict import predict
from ssstack.diagnosis import synthetic as syn
from ssstack.diagnosis.compare import compare
from ssstack.model.errors import SsstackError
from ssstack.io.measured import read_csv, read_measured, read_uff
from ssstack.io.stackfile import dumps, stack_from_dict


def _csv(tmp_path, text, name="d.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_csv_round_trip_with_units_and_coherence(tmp_path):
    st = example("40m-cubes")
    f = np.geomspace(1, 100, 20)
    data = syn.measure(st, ["x_cm/x_g", "z_cm/z_g"], f, noise=0.0, rng=0)
    p = tmp_path / "d.csv"
    data.to_csv(p, ["synthetic"])
    back = read_csv(p, st)
    assert back.names == data.names
    np.testing.assert_array_equal(back.tf("x_cm/x_g").values, data.tf("x_cm/x_g").values)
    # units are checked and converted: mm/m is 1e-3
    rows = ["tf,freq_hz,re,im,unit", "x_cm/x_g,1.0,1000.0,0.0,mm/m", "x_cm/x_g,2.0,500.0,0.0,mm/m"]
    d = read_csv(_csv(tmp_path, "\n".join(rows), "u.csv"), st)
    np.testing.assert_allclose(d.tf("x_cm/x_g").values, [1.0, 0.5])


@pytest.mark.parametrize("rows,msg", [
    (["tf,freq_hz,re,im", "x_cm/q_g,1,1,0"], "no excitation 'q_g'"),
    (["tf,freq_hz,re,im", "zz/x_g,1,1,0"], "no sensor 'zz'"),
    (["tf,freq_hz,re,im", "x_cm/x_g,2,1,0", "x_cm/x_g,1,1,0"], "strictly increasing"),
    (["tf,freq_hz,re,im", "x_cm/x_g,1,nan,0"], "must be finite"),
    (["tf,freq_hz,re,im,unit", "x_cm/x_g,1,1,0,m/N"], "has dimension"),
    (["tf,freq_hz,re,im,coherence", "x_cm/x_g,1,1,0,1.5"], "coherence must be in"),
    (["tf,freq,re,im", "x_cm/x_g,1,1,0"], "expected the columns"),
    (["tf,freq_hz,re,im", "x_cm/x_g,1,abc,0"], "must be numbers"),
])
def test_bad_csv_is_a_clear_error(tmp_path, rows, msg):
    with pytest.raises(SsstackError, match=msg) as e:
        read_csv(_csv(tmp_path, "\n".join(rows)), example("40m-cubes"))
    assert "d.csv" in str(e.value)


def test_uff58_is_read_through_the_stack_files_uff_keys(tmp_path):
    pyuff = pytest.importorskip("pyuff")
    st = example("40m-cubes")
    data = dict(tomllib.loads(dumps(st)))
    for s in data["sensor"]:
        if s["name"] == "x_cm":
            s["uff"] = [10, 1]
    for e in data["excitation"]:
        if e["name"] == "x_g":
            e["uff"] = [1, 1]
    st2 = stack_from_dict(data)
    assert dumps(st2).count("uff") == 2 and stack_from_dict(tomllib.loads(dumps(st2))) == st2
    f = np.geomspace(1, 100, 50)
    H = frequency_response(st, f).tf("x_cm/x_g")
    path = tmp_path / "m.uff"
    u = pyuff.UFF(str(path))
    u.write_sets(pyuff.prepare_58(
        binary=0, id1="x_cm/x_g", id2="", id3="", id4="", id5="", func_type=4, ver_num=0, load_case_id=0,
        rsp_ent_name="top", rsp_node=10, rsp_dir=1, ref_ent_name="ground", ref_node=1, ref_dir=1,
        ord_data_type=6, num_pts=len(f), abscissa_spacing=0, abscissa_min=0.0, abscissa_inc=0.0, z_axis_value=0.0,
        abscissa_spec_data_type=18, abscissa_len_unit_exp=0, abscissa_force_unit_exp=0, abscissa_temp_unit_exp=0,
        abscissa_axis_units_lab="Hz", ordinate_spec_data_type=8, ordinate_len_unit_exp=1, ordinate_force_unit_exp=0,
        ordinate_temp_unit_exp=0, ordinate_axis_units_lab="m", orddenom_spec_data_type=8, orddenom_len_unit_exp=1,
        orddenom_force_unit_exp=0, orddenom_temp_unit_exp=0, orddenom_axis_units_lab="m", z_axis_spec_data_type=0,
        z_axis_len_unit_exp=0, z_axis_force_unit_exp=0, z_axis_temp_unit_exp=0, z_axis_axis_units_lab="",
        data=H, x=f, spec_data_type=0, byte_ordering=1, fp_format=2, n_ascii_lines=11, n_bytes=0), mode="overwrite")
    d = read_uff(path, st2)
    assert d.names == ("x_cm/x_g",)
    np.testing.assert_allclose(d.tf("x_cm/x_g").values, H, rtol=1e-6)
    with pytest.raises(SsstackError, match="maps no sensors"):
        read_uff(path, st)


def test_comparison_is_zero_on_the_model_and_sees_a_scale(tmp_path):
    st = example("40m-cubes")
    f = np.geomspace(1, 100, 100)
    data = syn.measure(st, ["x_cm/x_g", "z_cm/z_g"], f, noise=0.0, rng=0)
    c = compare(st, data)
    assert c.rms_db < 1e-9 and c.phase_rms_deg < 1e-7
    scaled = syn.measure(syn.scaled_elastomers(st, 1.0, 1.0), ["x_cm/x_g"], f, noise=0.0, rng=0)
    c2 = compare(st, type(scaled)(tuple(type(t)(t.name, t.sensor, t.excitation, t.freq_hz, 2 * t.values, None)
                                        for t in scaled.tfs), "x2"))
    assert c2.rms_db == pytest.approx(20 * np.log10(2), rel=1e-3)      # a factor 2 is 6.02 dB
    assert [b[0] for b in c2.tf("x_cm/x_g").bands] == [1.0, 10.0, 100.0]   # 100 Hz opens the third decade


def test_catalogue_effects_in_stack_files_round_trip():
    st = example("40m-cubes")
    ext = st
    for e in (fx.InternalResonance("horseshoe1", 270.0, 0.01, 0.4, "z"), fx.StiffnessScale(1.2),
              fx.DampingScale(1.5), fx.SpringNonuniformity("pad22", 0.8), fx.CmOffset("top", (0.01, 0, 0)),
              fx.SensorOffset("x_cm", (0, 0, 0.02)), fx.NoiseFloor(1e-4), fx.SupportResonance(38.0, 0.05),
              fx.BaseRocking("x_g", 0.3), fx.DriveCrossCoupling("z_g", "x_g", 0.05)):
        ext = fx.extend(ext, e)
    back = stack_from_dict(tomllib.loads(dumps(ext)))
    assert back == ext and len(back.measurement) == 4
    f = np.geomspace(1, 500, 50)
    a = predict(ext, f, ["x_cm/z_g"])["x_cm/z_g"]
    b = predict(back, f, ["x_cm/z_g"])["x_cm/z_g"]
    np.testing.assert_array_equal(a, b)


def test_internal_resonance_leaves_low_frequencies_alone_and_conserves_mass():
    st = example("40m-cubes")
    ext = fx.InternalResonance("horseshoe1", 270.0, 0.01, 0.5, "z").apply(st)
    assert sum(b.mass for b in ext.bodies) == pytest.approx(sum(b.mass for b in st.bodies), rel=1e-12)
    f = np.geomspace(0.5, 5, 20)
    np.testing.assert_allclose(frequency_response(ext, f).tf("z_cm/z_g"), frequency_response(st, f).tf("z_cm/z_g"),
                               rtol=1e-3)


def test_extension_tables_in_a_stack_file(tmp_path):
    text = (example_text := open(str(__import__("ssstack.io.examples", fromlist=["x"]).example_path("40m-cubes"))).read())
    text += '\n[[extension]]\ncause = "internal_resonance"\nbody = "horseshoe1"\nfrequency_hz = 270.0\n' \
            'modal_mass_kg = 0.4\n\n[[measurement]]\ncause = "noise_floor"\nlevel = 1e-4\n'
    p = tmp_path / "x.toml"
    p.write_text(text)
    from ssstack.io.stackfile import StackFileError, read_stack
    st = read_stack(p)
    assert any("~mode270" in b.name for b in st.bodies) and st.measurement[0].level == 1e-4
    p.write_text(example_text + '\n[[extension]]\ncause = "noise_floor"\nlevel = 1e-4\n')
    with pytest.raises(StackFileError, match="measurement effect: put it under"):
        read_stack(p)
    p.write_text(example_text + '\n[[measurement]]\ncause = "noise_floor"\nlevle = 1e-4\n')
    with pytest.raises(StackFileError, match="did you mean 'level'"):
        read_stack(p)


def test_diagnose_cli_done_when_on_the_bundled_air_data(tmp_path):
    """Issue #6: `ssstack diagnose 40m-cubes <bundled air data>` names the internal resonances
    and the acoustic floor with their frequencies and level, and a positive held-out gain."""
    js = tmp_path / "d.json"
    r = subprocess.run([sys.executable, "-m", "ssstack.app.cli", "diagnose", "40m-cubes", "40m-cubes-air", "--json",
                        str(js), "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    d = json.loads(js.read_text())
    assert set(d) >= {"error_before_db", "error_after_db", "findings", "extended_stack"}
    found = {}
    for f in d["findings"]:
        assert set(f) >= {"cause", "parameters", "gain_db", "tfs"} and f["gain_db"] > 0
        found.setdefault(f["cause"], []).append(f["parameters"])
    assert set(found) == {"noise_floor", "internal_resonance"}
    assert found["noise_floor"][0]["level"] == pytest.approx(10 ** (-75 / 20), rel=0.05)
    freqs = sorted(p["frequency_hz"] for p in found["internal_resonance"])
    assert freqs == pytest.approx([65.0, 105.0], rel=0.02)
    assert d["error_after_db"] < d["error_before_db"]
    ext = tmp_path / "out" / "40m-cubes-extended.toml"
    assert str(ext) == d["extended_stack"] and ext.exists()
    assert len(list((tmp_path / "out").glob("compare-*.png"))) == 9
    from ssstack.io.stackfile import read_stack
    st = read_stack(ext)
    assert st.measurement and len(st.bodies) == 5


def test_diagnose_cli_exits_0_without_findings_and_errors_cleanly(tmp_path):
    st = example("40m-cubes")
    p = tmp_path / "clean.csv"
    syn.measure(st, ["x_cm/x_g", "z_cm/z_g"], np.geomspace(1, 300, 200), noise=0.02, rng=1).to_csv(p)
    r = subprocess.run([sys.executable, "-m", "ssstack.app.cli", "diagnose", "40m-cubes", str(p), "--json", "-",
                        "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 0 and json.loads(r.stdout)["findings"] == []
    r = subprocess.run([sys.executable, "-m", "ssstack.app.cli", "diagnose", "40m-cubes", "nope.csv"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "nope.csv: no such file" in r.stderr and "Traceback" not in r.stderr


def test_bundled_data_sets_are_labelled_synthetic():
    from ssstack.io.examples import measured_names, measured_path
    assert set(measured_names()) >= {"40m-cubes-air", "40m-cubes-vacuum", "single-stage-viton-damping"}
    for n in measured_names():
        assert measured_path(n).read_text().startswith("# SYNTHETIC")
        stack = "single-stage-viton" if n.startswith("single") else "40m-cubes"
        assert read_measured(n, example(stack)).tfs
