"""The cells of ``notebooks/08-flexible-bodies.ipynb`` (written by ``make_notebooks.py``)."""

NB08 = [
    ("md", """\
# 08 — Flexible bodies: the horseshoes' internal modes, predicted

The 40 m report (40m-stack-characterization.txt) ends: *"to properly model the dynamic behavior of the
stack above 30 Hz, it is necessary to include the internal modes of the horseshoes and possibly the top
plate"*. Its Fig. 6 shows power spectra of freely suspended horseshoes, and its stack TFs show horseshoe
features near **65, 270, 300, 420 and 430 Hz**. It proposes a design rule: masses whose internal modes are
above 400 Hz keep the lumped model valid.

`40m-cubes-flexible` is `40m-cubes` with both lead horseshoes and the aluminium top plate flexible
(`flexible = { E, nu, damping_ratio, fmax }` in the stack file; docs/flexible-bodies.md): each keeps its six
rigid DOFs and gains its free-free elastic modes up to 2 kHz, from quadratic hexahedra of its shape."""),
    ("code", """\
import numpy as np
import matplotlib.pyplot as plt

import ssstack
from ssstack.frequency.flexible import body_modes

flexible = ssstack.load("40m-cubes-flexible")
rigid = ssstack.load("40m-cubes")
hs = body_modes(flexible, "horseshoe1")     # free-free, rigid-body modes left out
print(hs)"""),
    ("md", """\
The free horseshoe beside the report's features (the report gives no mode shapes; the nearest predicted
mode is listed). The effective masses are the apparent modal masses at the pad points,
``1 / max_p phi(r_p)^2``: a small one couples the mode strongly to the pads."""),
    ("code", """\
report_hz = [65, 270, 300, 420, 430]
f_free = hs.frequency_hz
for f in report_hz:
    k = int(np.argmin(abs(f_free - f)))
    print(f"report {f:4d} Hz   nearest free mode {k + 1:2d}: {f_free[k]:6.1f} Hz ({f_free[k] / f - 1:+.1%})   {hs.labels[k]}")
print(f"first internal mode {f_free[0]:.1f} Hz: below the report's 400 Hz rule, so the lumped model is not valid above ~30 Hz")"""),
    ("code", """\
f = np.logspace(np.log10(1), np.log10(1000), 500)
F = ssstack.frequency_response(flexible, f)
R = ssstack.frequency_response(rigid, f)
fig, axes = plt.subplots(1, 2, figsize=(11, 4))
for ax, tf in zip(axes, ["x_cm/x_g", "z_cm/z_g"]):
    ax.loglog(f, abs(R.tf(tf)), label="rigid (40m-cubes)")
    ax.loglog(f, abs(F.tf(tf)), label="flexible bodies", lw=1)
    for x in report_hz:
        ax.axvline(x, color="0.8", lw=0.8)
    ax.set_title(tf); ax.set_xlabel("Hz"); ax.legend()
plt.tight_layout()"""),
    ("code", """\
m = ssstack.modes(flexible)
internal = [(fq, lab) for fq, lab in zip(m.frequency_hz, m.labels) if "internal" in lab]
print("in-stack internal modes below 500 Hz:")
for fq, lab in internal:
    if fq < 500:
        print(f"  {fq:7.1f} Hz  {lab}")
mr = ssstack.modes(rigid)
shift = m.frequency_hz[:12] / mr.frequency_hz[:12] - 1
print("the 12 stack modes below 25 Hz move by", f"{shift.min():+.2%} .. {shift.max():+.2%}", "(the horseshoes' static flexibility)")
k100 = np.argmin(abs(f - 100))
for tf in ["x_cm/x_g", "z_cm/z_g"]:
    print(tf, "at 100 Hz: flexible / rigid =", f"{abs(F.tf(tf)[k100] / R.tf(tf)[k100]):.3g}")"""),
    ("md", """\
The stack's first horseshoe1 internal mode in 3D: the mode plots draw a flexible body deformed (a grid on
each face of its outline moved by its rigid motion and its elastic modes), over the undeformed stack."""),
    ("code", """\
from ssstack.app.mode_plots import mode_shape_plot

k = next(j for j, lab in enumerate(m.labels) if "horseshoe1 internal" in lab)
fig = mode_shape_plot(flexible, m, k, amplitude=0.1)"""),
    ("code", """\
near = lambda x: f_free[np.argmin(abs(f_free - x))]
assert abs(near(65) / 65 - 1) < 0.03                      # report: horseshoe feature near 65 Hz
assert abs(near(300) / 300 - 1) < 0.03                    # ... near 300 Hz
assert abs(near(420) / 420 - 1) < 0.03 and abs(near(430) / 430 - 1) < 0.03
assert f_free[0] < 400                                    # the report's 400 Hz rule fails for these horseshoes
assert np.max(abs(shift)) < 5e-3                          # below 25 Hz the bodies are (nearly) rigid"""),
    ("md", """\
## The 400 Hz rule as a study

The bundled sweep spec `flexible-rule` (`ssstack sweep 40m-cubes-flexible --spec flexible-rule`) crosses
the horseshoes' thickness with their specific stiffness E/rho; here a part of it (thickness x1 and x2;
the full grid is in docs/flexible-bodies.md). A change of E alone costs no new finite-element solve (the
frequencies scale as sqrt(E)). `rigid_ratio` is |T_flexible / T_rigid| at 100 Hz against the same variant
with rigid bodies: the lumped model's error."""),
    ("code", """\
from dataclasses import replace
from ssstack.studies.spec import read_spec
from ssstack.studies.sweep import sweep

spec = read_spec("flexible-rule")
thick, stiff = spec.parameters
spec = replace(spec, parameters=(replace(thick, grid=(1.0, 2.0)), stiff))
table = sweep("40m-cubes-flexible", spec)
table"""),
    ("code", """\
f1 = table["horseshoe_f1_hz"]
err = abs(table["x_cm_x_g_100hz_flexible_over_rigid"] - 1)
print("first internal mode above 400 Hz: lumped-model error at 100 Hz <=", f"{err[f1 > 400].max():.2%}")
print("first internal mode below 100 Hz: lumped-model error at 100 Hz >=", f"{err[f1 < 100].min():.2%}")
assert err[f1 > 400].max() < 0.02          # where the report's rule holds, the rigid model is right at 100 Hz
assert err[f1 < 100].min() > 0.1           # the report's horseshoes (51 Hz) are far from it"""),
    ("md", """\
The report's 270 Hz feature has no free mode within 3 % (the nearest are 196 and 297 Hz): it may be a mode
of the stack (a horseshoe mode shifted by the pads), of the bottom plate, or of the real horseshoes'
geometry (holes, chamfers) that the 11 in U of the model does not have."""),
]
