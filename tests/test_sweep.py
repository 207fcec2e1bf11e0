"""Design studies: key-path changes, metrics, identical results on every backend, optimization."""

import dataclasses
import subprocess
import sys
import tomllib

import numpy as np
import pandas as pd
import pytest

from ssstack import example, frequency_response, modes
from ssstack.model.errors import SsstackError
from ssstack.io.examples import example_path
from ssstack.io.stackfile import stack_from_dict
from ssstack.studies.sweep import apply_change, evaluate_chunk, optimize, read_spec, sweep, write_table


def _data(name="40m-cubes"):
    return tomllib.loads(example_path(name).read_text())


def test_key_paths_change_one_pad_and_keep_units():
    d = _data()
    apply_change(d, "spring[pad11].kz.scale", "scale", 1.2)          # copied from the spring_type first
    apply_change(d, "spring[pad12].at[0]", "offset", "1 mm")          # the file is in inches
    st, st0 = stack_from_dict(d), example("40m-cubes")
    k = {s.name: s.axes[2].stiffness.dc().real for s in st.springs}
    k0 = {s.name: s.axes[2].stiffness.dc().real for s in st0.springs}
    assert k["pad11"] == pytest.approx(1.2 * k0["pad11"], rel=1e-12)
    assert all(k[n] == k0[n] for n in k if n != "pad11")
    assert st.spring("pad12").point_a[0] == pytest.approx(st0.spring("pad12").point_a[0] + 1e-3, rel=1e-12)
    assert st.spring("pad12").point_a[1] == st0.spring("pad12").point_a[1]
    apply_change(d, "body[top].density", "set", "2800 kg/m^3")
    assert stack_from_dict(d).body("top").mass == pytest.approx(example("40m-cubes").body("top").mass * 28 / 27)
    for key, msg in (("spring[pad99].kz", "no spring named 'pad99'"), ("stack.nope", "no 'nope'"),
                     ("spring[pad11].at[5]", "out of range"), ("stack.name", "not a number")):
        with pytest.raises(SsstackError, match=msg):
            apply_change(_data(), key, "scale", 1.1)


def test_key_path_values_are_read_by_the_one_quantity_parser():
    """Spec values and stack-file values go through ssstack.model.units: its unit check
    applies (the sweep's own regexes are gone) and errors name the parameter."""
    d = _data()
    with pytest.raises(SsstackError, match="parameter 'spring\\[pad12\\].at\\[0\\]': 'nope' is not a unit"):
        apply_change(d, "spring[pad12].at[0]", "offset", "1 nope")
    with pytest.raises(SsstackError, match="is not a number, quantity or vector"):
        apply_change({"stack": {"mass": "3 k$g"}}, "stack.mass", "scale", 1.1)
    apply_change(d, "spring[pad12].at[0]", "set", 0.0254)            # SI in, the file's inches out
    assert d["spring"][[s.get("name") for s in d["spring"]].index("pad12")]["at"].startswith("[1.0, ")


def test_metrics_match_the_direct_computations():
    spec = read_spec("pad-tolerance")
    row = evaluate_chunk(_data(), (), spec.metrics, spec.freq_hz, [{}])[0]
    st = example("40m-cubes")
    z = [r["frequency_hz"] for r in modes(st).table() if r["label"].startswith("z")]
    assert row["f_z1_hz"] == z[0] and row["f_z2_hz"] == z[1]
    assert row["x_cm_per_x_g_10hz"] == pytest.approx(abs(frequency_response(st, [10.0]).tf("x_cm/x_g")[0]), rel=1e-12)
    f = spec.freq_hz
    H = frequency_response(st, f).tf("x_cm/z_g")
    assert row["x_cm_per_z_g_worst"] == pytest.approx(np.abs(H[(f >= 1) & (f <= 100)]).max(), rel=1e-12)
    assert row["x_cm_rms_m"] > 0


@pytest.fixture(scope="module")
def small_spec():
    return dataclasses.replace(read_spec("pad-tolerance"), samples=8, chunk=2)


def test_same_table_in_process_in_a_pool_and_on_a_local_dask_cluster(small_spec, monkeypatch):
    distributed = pytest.importorskip("distributed")
    from ssstack.studies import backends
    a = sweep("40m-cubes", small_spec)
    b = sweep("40m-cubes", small_spec, workers=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        c = sweep("40m-cubes", small_spec, scheduler=cl.scheduler_address)
        with distributed.Client(cl, set_as_default=False) as client:       # a client shared by sweeps
            d = sweep("40m-cubes", small_spec, scheduler=client)
            e = sweep("40m-cubes", dataclasses.replace(small_spec, chunk=3), scheduler=client, threads=2)
            monkeypatch.setattr(backends, "GROUP_BYTES", 1)             # one chunk per submission
            g = sweep("40m-cubes", small_spec, scheduler=client)
            h = sweep("40m-cubes", small_spec, scheduler=client, progress=True)     # results as they complete
            assert client.status == "running"
    assert a.shape == (8, 48 + 5)
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    pd.testing.assert_frame_equal(a, c, check_exact=True)
    pd.testing.assert_frame_equal(a, d, check_exact=True)
    pd.testing.assert_frame_equal(a, e, check_exact=True)      # chunks of 3 (the last one short), 2 threads
    pd.testing.assert_frame_equal(a, g, check_exact=True)
    pd.testing.assert_frame_equal(a, h, check_exact=True)      # in chunk order, whatever order they complete in
    assert a["f_z1_hz"].std() > 0          # the tolerances do something


def test_the_sweep_cli_with_a_local_dask_scheduler(tmp_path):
    """Issue #8: `ssstack sweep 40m-cubes --spec pad-tolerance` gives the same table in process and
    on a local Dask scheduler (`--scheduler tcp://127.0.0.1:PORT`)."""
    distributed = pytest.importorskip("distributed")
    p1, p2 = tmp_path / "a.csv", tmp_path / "b.parquet"
    base = [sys.executable, "-m", "ssstack.app.cli", "sweep", "40m-cubes", "--spec", "pad-tolerance", "--samples", "6"]
    subprocess.run(base + ["--out", str(p1)], check=True, capture_output=True)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  host="127.0.0.1") as cl:
        r = subprocess.run(base + ["--scheduler", cl.scheduler_address, "--out", str(p2)], capture_output=True,
                           text=True)
    assert r.returncode == 0, r.stderr
    pd.testing.assert_frame_equal(pd.read_csv(p1), pd.read_parquet(p2), check_exact=False, rtol=1e-15)


def test_optimization_of_the_pad_layout_lowers_cross_coupling_without_raising_resonances():
    res = optimize("40m-cubes", read_spec("pad-layout"))
    assert res.success
    assert res.after["x_cm_per_z_g_worst"] < 0.2 * res.before["x_cm_per_z_g_worst"]
    for k in ("f_z1_hz", "f_z2_hz"):
        assert res.after[k] <= res.before[k] * (1 + 1e-6)
    for name, v in res.parameters.items():
        assert (-0.0381 - 1e-12 <= v <= 0.0381 + 1e-12) if name.startswith("stage") else (0.7 <= v <= 1.0)


def test_bad_specs_are_clear_errors(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('[[parameter]]\nkey = "stiffness.compression.k1"\n')
    with pytest.raises(SsstackError, match="give one of scale, offset or set"):
        read_spec(p)
    p.write_text('[[metric]]\nname = "a"\nkind = "nope"\n')
    with pytest.raises(SsstackError, match="kind in"):
        read_spec(p)
    with pytest.raises(SsstackError, match="bundled specs: flexible-rule, pad-layout, pad-tolerance"):
        read_spec("nope")


def test_table_writes_csv_and_parquet(tmp_path, small_spec):
    t = sweep("40m-cubes", dataclasses.replace(small_spec, samples=2))
    write_table(t, tmp_path / "t.csv")
    write_table(t, tmp_path / "t.parquet")
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "t.parquet"), t)
    assert list(pd.read_csv(tmp_path / "t.csv").columns) == list(t.columns)


def test_trend_plot(tmp_path, small_spec):
    import matplotlib
    matplotlib.use("Agg")
    from ssstack.app.plots import trend_plot
    t = sweep("40m-cubes", dataclasses.replace(small_spec, samples=4))
    fig = trend_plot(t, "pad11.kz", "f_z1_hz")
    fig.savefig(tmp_path / "t.png")
    assert fig.axes[0].get_xlabel() == "pad11.kz" and (tmp_path / "t.png").stat().st_size > 1000
