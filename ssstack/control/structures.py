"""Fixed-structure controllers: a parameter vector, its frequency response in CasADi, its realization.

Two structures, both with the convention ``u = K y`` (the sign is in K):

* :class:`FilterController` — per-loop filters between named sensor/actuator pairs,
  ``k(s) = g g0 F(s) / |F(i w_ref)|`` with ``F = prod(1 + s/z) / prod(1 + s/p)`` times
  notches ``(s^2 + 2 zeta_z w s + w^2) / (s^2 + 2 zeta_p w s + w^2)``; corner frequencies
  are ``10^theta`` Hz, so every filter is stable and minimum phase (lead-lag, leaky
  integrators, PI/PID with roll-off are special cases). ``g0`` scales the gain by the
  loop's plant, so ``g`` is of order one. With ``shared`` one filter serves every loop.
* :class:`StateSpaceController` — a MIMO state space of order k in real modal form:
  ``A = blockdiag(-e^a, ..., [[s, w], [-w, s]])`` with ``s = -e^a``, ``w = e^b`` (stable),
  free ``B``, ``C`` and (unless strictly proper, the default) ``D``, scaled by ``g0``, with
  poles below the design grid's top frequency. Any controller with distinct stable poles
  has this form. (With a free ``D`` and poles up to 30 kHz, designs on the 40 m stack put a
  positive static gain in the loop: poles at +9e5 1/s, far above the grid where ``|S|`` is
  checked.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def cmul(a, b):
    """Complex product of (re, im) pairs (numbers, numpy or CasADi)."""
    return a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0]


def cdiv(a, b):
    d = b[0] * b[0] + b[1] * b[1]
    return (a[0] * b[0] + a[1] * b[1]) / d, (a[1] * b[0] - a[0] * b[1]) / d


def _filter_response(theta, nz, npl, notches, w):
    """``F(i w)`` as (re, im) for parameters theta = [log10 zeros (Hz), log10 poles,
    (log10 zeta_z, log10 zeta_p) per notch]."""
    out = (1.0, 0.0)
    for i in range(nz):
        out = cmul(out, (1.0, w / (2 * np.pi * 10 ** theta[i])))
    for j in range(npl):
        out = cdiv(out, (1.0, w / (2 * np.pi * 10 ** theta[nz + j])))
    for m, fn in enumerate(notches):
        wn = 2 * np.pi * fn
        zz, zp = 10 ** theta[nz + npl + 2 * m], 10 ** theta[nz + npl + 2 * m + 1]
        out = cmul(out, cdiv((wn * wn - w * w, 2 * zz * wn * w), (wn * wn - w * w, 2 * zp * wn * w)))
    return out


def _abs(c):
    return (c[0] * c[0] + c[1] * c[1]) ** 0.5


@dataclass(frozen=True)
class FilterController:
    """Per-loop filters; see the module docstring.

    Parameters
    ----------
    loops : tuple of (sensor index, actuator index)
    ny, nu : int
    zeros, poles : int
        Real zeros and poles per filter.
    notches : tuple of float
        Notch frequencies (Hz), the same in every filter.
    shared : bool
    g0 : tuple of float
        Gain scale of each loop.
    f_ref : float
        Frequency (Hz) where ``|F|`` is normalised to one.
    """

    loops: tuple
    ny: int
    nu: int
    zeros: int = 1
    poles: int = 2
    notches: tuple = ()
    shared: bool = True
    g0: tuple = ()
    f_ref: float = 10.0
    sign: str = "negative"

    @property
    def per_filter(self) -> int:
        return 1 + self.zeros + self.poles + 2 * len(self.notches)

    @property
    def n_params(self) -> int:
        return self.per_filter * (1 if self.shared else len(self.loops))

    @property
    def order(self) -> int:
        return len(self.loops) * (max(self.zeros, self.poles) + 2 * len(self.notches))

    def _split(self, x, loop):
        k = 0 if self.shared else loop
        p = x[k * self.per_filter:(k + 1) * self.per_filter]
        return p[0], p[1:]

    def response(self, x, w):
        """``K(i w)`` as (re, im) lists of lists (ny columns, nu rows); x numeric or CasADi."""
        zero = 0 * x[0]
        re = [[zero] * self.ny for _ in range(self.nu)]
        im = [[zero] * self.ny for _ in range(self.nu)]
        for loop, (s, a) in enumerate(self.loops):
            g, theta = self._split(x, loop)
            F = _filter_response(theta, self.zeros, self.poles, self.notches, w)
            Fr = _filter_response(theta, self.zeros, self.poles, self.notches, 2 * np.pi * self.f_ref)
            scale = g * self.g0[loop] / _abs(Fr)
            re[a][s] = re[a][s] + scale * F[0]
            im[a][s] = im[a][s] + scale * F[1]
        return re, im

    def initial(self, rng=None, f_low: float = 0.3, f_high: float = 100.0) -> np.ndarray:
        """A start: gain 1 (negative feedback), zeros and poles spread from f_low to f_high."""
        theta = []
        nz, npl = self.zeros, self.poles
        poles = np.geomspace(f_low, f_high, npl) if npl > 1 else np.array([f_high])[:npl]
        zeros = np.geomspace(f_low * 3, f_high / 3, nz) if nz > 1 else np.array([np.sqrt(f_low * f_high)])[:nz]
        theta = list(np.log10(zeros)) + list(np.log10(poles)) + [np.log10(0.01), np.log10(0.5)] * len(self.notches)
        s = -1.0 if self.sign != "positive" else 1.0
        one = np.array([s] + theta)
        x = np.tile(one, 1 if self.shared else len(self.loops))
        if rng is not None:
            x = x + rng.normal(0, 0.3, x.shape)
            x[::self.per_filter] = s * np.exp(rng.normal(-1.0, 1.0, len(x[::self.per_filter])))
        return x

    def bounds(self):
        """Gain within +-1e3 of its scale, of the chosen sign (negative feedback by default:
        ``u = -|k| y``, what a collocated force/velocity loop needs); corners 3 mHz to 30 kHz."""
        g_lo = {"negative": -1e3, "positive": 0.0, "free": -1e3}[self.sign]
        g_hi = {"negative": 0.0, "positive": 1e3, "free": 1e3}[self.sign]
        lo = np.tile([g_lo] + [-2.5] * (self.zeros + self.poles) + [-4, -4] * len(self.notches),
                     1 if self.shared else len(self.loops))
        hi = np.tile([g_hi] + [4.5] * (self.zeros + self.poles) + [0.5, 0.5] * len(self.notches),
                     1 if self.shared else len(self.loops))
        return lo, hi

    def realization(self, x):
        """``(A, B, C, D)`` of the controller (block diagonal over loops)."""
        import scipy.signal

        As, Bs, Cs, D = [], [], [], np.zeros((self.nu, self.ny))
        for loop, (s, a) in enumerate(self.loops):
            g, theta = self._split(np.asarray(x, float), loop)
            num, den = np.array([1.0]), np.array([1.0])
            for i in range(self.zeros):
                num = np.polymul(num, [1 / (2 * np.pi * 10 ** theta[i]), 1])
            for j in range(self.poles):
                den = np.polymul(den, [1 / (2 * np.pi * 10 ** theta[self.zeros + j]), 1])
            for m, fn in enumerate(self.notches):
                wn = 2 * np.pi * fn
                zz, zp = 10 ** theta[self.zeros + self.poles + 2 * m], 10 ** theta[self.zeros + self.poles + 2 * m + 1]
                num = np.polymul(num, [1, 2 * zz * wn, wn * wn])
                den = np.polymul(den, [1, 2 * zp * wn, wn * wn])
            Fr = _filter_response(theta, self.zeros, self.poles, self.notches, 2 * np.pi * self.f_ref)
            num = num * (g * self.g0[loop] / _abs(Fr))
            A, B, C, Dl = scipy.signal.tf2ss(num, den)
            As.append(A)
            Bm = np.zeros((A.shape[0], self.ny))
            Bm[:, s] = B[:, 0]
            Cm = np.zeros((self.nu, A.shape[0]))
            Cm[a] = C[0]
            Bs.append(Bm)
            Cs.append(Cm)
            D[a, s] += Dl[0, 0]
        import scipy.linalg
        A = scipy.linalg.block_diag(*As) if As else np.zeros((0, 0))
        return A, np.vstack(Bs), np.hstack(Cs), D


@dataclass(frozen=True)
class StateSpaceController:
    """MIMO state space of order ``order`` in real modal form; see the module docstring."""

    ny: int
    nu: int
    order: int = 4
    complex_pairs: int = 0
    g0: float = 1.0
    strictly_proper: bool = True
    f_max: float = 3e4

    @property
    def n_real(self) -> int:
        return self.order - 2 * self.complex_pairs

    @property
    def n_params(self) -> int:
        k = self.order
        return self.n_real + 2 * self.complex_pairs + k * self.ny + self.nu * k + self.nu * self.ny

    def _parts(self, x):
        k, nr, npair = self.order, self.n_real, self.complex_pairs
        i = 0
        a_real = x[i:i + nr]
        i += nr
        a_pair = x[i:i + 2 * npair]
        i += 2 * npair
        B = [[x[i + r * self.ny + c] for c in range(self.ny)] for r in range(k)]
        i += k * self.ny
        C = [[x[i + r * k + c] for c in range(k)] for r in range(self.nu)]
        i += self.nu * k
        D = [[x[i + r * self.ny + c] for c in range(self.ny)] for r in range(self.nu)]
        return a_real, a_pair, B, C, D

    def _hz(self, v):
        return 2 * np.pi * 10 ** v

    def response(self, x, w):
        a_real, a_pair, B, C, D = self._parts(x)
        zero = 0 * x[0]
        # X = (i w I - A)^-1 B, row blocks
        X = []   # list of (re, im) rows, each a list over ny
        for i in range(self.n_real):
            lam = -self._hz(a_real[i])
            inv = cdiv((1.0, 0.0), (-lam + 0 * w, w))
            X.append([cmul(inv, (B[i][c], zero)) for c in range(self.ny)])
        for p in range(self.complex_pairs):
            s, om = -self._hz(a_pair[2 * p]), self._hz(a_pair[2 * p + 1])
            r0 = self.n_real + 2 * p
            jw_s = (-s + 0 * w, w)                      # i w - s
            det = cmul(jw_s, jw_s)
            det = (det[0] + om * om, det[1])
            # inv = 1/det [[iw - s, om], [-om, iw - s]]
            for row, (c1, c2) in enumerate(((jw_s, (om, zero)), ((-om, zero), jw_s))):
                X.append([cdiv((cmul(c1, (B[r0][c], zero))[0] + cmul(c2, (B[r0 + 1][c], zero))[0],
                                cmul(c1, (B[r0][c], zero))[1] + cmul(c2, (B[r0 + 1][c], zero))[1]), det)
                          for c in range(self.ny)])
        re = [[zero] * self.ny for _ in range(self.nu)]
        im = [[zero] * self.ny for _ in range(self.nu)]
        for r in range(self.nu):
            for c in range(self.ny):
                acc_re, acc_im = self.g0 * D[r][c], zero
                for k in range(self.order):
                    acc_re = acc_re + self.g0 * C[r][k] * X[k][c][0]
                    acc_im = acc_im + self.g0 * C[r][k] * X[k][c][1]
                re[r][c], im[r][c] = acc_re, acc_im
        return re, im

    def initial(self, rng=None, f_low: float = 0.3, f_high: float = 100.0) -> np.ndarray:
        rng = rng or np.random.default_rng(0)
        f_high = min(f_high, self.f_max)
        fr = np.log10(np.geomspace(f_low, f_high, max(self.n_real, 1)))[:self.n_real]
        fp = []
        for f in np.geomspace(f_low, f_high, max(self.complex_pairs, 1))[:self.complex_pairs]:
            fp += [np.log10(0.5 * f), np.log10(f)]
        k = self.order
        B = rng.normal(0, 1, (k, self.ny)) / np.sqrt(k)
        C = -np.abs(rng.normal(0, 1, (self.nu, k))) / np.sqrt(k) * 0.1
        D = np.zeros((self.nu, self.ny)) if self.strictly_proper else -0.1 * np.eye(self.nu, self.ny)
        x = np.concatenate([fr, fp, B.ravel(), C.ravel(), D.ravel()])
        lo, hi = self.bounds()
        return np.clip(x, lo, hi)

    def bounds(self):
        """Poles from 3 mHz up to ``f_max`` (the design's roll-off requirement keeps the loop
        gain small at the grid's top, so no encirclement hides above it), ``D = 0`` when
        strictly proper."""
        n = self.n_real + 2 * self.complex_pairs
        top = np.log10(self.f_max)
        lo = np.concatenate([np.full(n, -2.5), np.full(self.n_params - n, -1e4)])
        hi = np.concatenate([np.full(n, top), np.full(self.n_params - n, 1e4)])
        if self.strictly_proper:
            nd = self.nu * self.ny
            lo[-nd:] = 0.0
            hi[-nd:] = 0.0
        return lo, hi

    def trust_steps(self, x):
        """Step scales of a trust region around ``x``: 0.3 decade for the poles, the entry's
        size (at least 0.3 of the typical entry) for ``B``, ``C`` and ``D``."""
        x = np.asarray(x, float)
        n = self.n_real + 2 * self.complex_pairs
        rest = np.abs(x[n:])
        typical = float(np.sqrt(np.mean(rest[rest > 0] ** 2))) if np.any(rest > 0) else 1.0
        return np.concatenate([np.full(n, 0.3), np.maximum(rest, 0.3 * typical)])

    def realization(self, x):
        x = np.asarray(x, float)
        a_real, a_pair, B, C, D = self._parts(x)
        A = np.zeros((self.order, self.order))
        for i in range(self.n_real):
            A[i, i] = -self._hz(a_real[i])
        for p in range(self.complex_pairs):
            r0 = self.n_real + 2 * p
            s, om = -self._hz(a_pair[2 * p]), self._hz(a_pair[2 * p + 1])
            A[r0:r0 + 2, r0:r0 + 2] = [[s, om], [-om, s]]
        return A, np.array(B, float), self.g0 * np.array(C, float), self.g0 * np.array(D, float)


def _components(A, tol=0.0):
    """Index groups of the block-diagonal structure of ``A`` (connected components of its pattern)."""
    n = A.shape[0]
    link = (np.abs(A) > tol) | (np.abs(A.T) > tol)
    seen, groups = np.zeros(n, bool), []
    for i in range(n):
        if seen[i]:
            continue
        stack, g = [i], []
        seen[i] = True
        while stack:
            j = stack.pop()
            g.append(j)
            for k in np.nonzero(link[j] & ~seen)[0]:
                seen[k] = True
                stack.append(k)
        groups.append(sorted(g))
    return groups


def real_modal_form(A, B, C):
    """A realization in real modal form: ``(real poles, complex poles (Im > 0), Bm, Cm)``.

    The states of ``Bm``/``Cm`` are ordered as :class:`StateSpaceController` expects: one per
    real pole, then a pair ``(Re v, Im v)`` per complex pole, where ``A`` acts on the pair as
    ``[[s, w], [-w, s]]``. Block-diagonal parts of ``A`` are diagonalised separately, so
    repeated poles of identical loops (a shared filter) are no obstacle.

    Raises
    ------
    ValueError
        When a block is not diagonalisable (a repeated pole inside one loop's filter).
    """
    A, B, C = (np.asarray(M, float) for M in (A, B, C))
    real, pairs = [], []
    for g in _components(A):
        lam, V = np.linalg.eig(A[np.ix_(g, g)])
        if np.linalg.cond(V) > 1e10:
            raise ValueError("a repeated pole: the controller has no modal form")
        Vi = np.linalg.inv(V)
        Bg, Cg = Vi @ B[g], C[:, g] @ V
        for i, l in enumerate(lam):
            if abs(l.imag) <= 1e-12 * max(abs(l), 1.0):
                # a real eigenvector: scale so that Vi row / V column are real
                real.append((l.real, np.real(Bg[i]), np.real(Cg[:, i])))
            elif l.imag < 0:
                # states (Re, Im) of the complex coordinate q of l = s - i w: q' = l q + b y,
                # u = 2 Re(c q); A acts on (Re q, Im q) as [[s, w], [-w, s]]
                b, c = Bg[i], Cg[:, i]
                pairs.append((np.conj(l), np.vstack([b.real, b.imag]), np.column_stack([2 * c.real, -2 * c.imag])))
    Bm = np.vstack([r[1][None] for r in real] + [p[1] for p in pairs]) if real or pairs else np.zeros((0, B.shape[1]))
    Cm = np.hstack([r[2][:, None] for r in real] + [p[2] for p in pairs]) if real or pairs else np.zeros((C.shape[0], 0))
    return np.array([r[0] for r in real]), np.array([p[0] for p in pairs]), Bm, Cm


def state_space_parameters(ctrl: StateSpaceController, A, B, C, D, rng=None):
    """The parameter vector of ``ctrl`` that realises ``(A, B, C, D)`` (a warm start).

    States beyond the given controller's are added with poles spread over the band, small
    input gains and zero output gains (so the start is the given controller exactly).
    """
    lam_r, lam_c, Bm, Cm = real_modal_form(A, B, C)
    nr, npair = len(lam_r), len(lam_c)
    if nr > ctrl.n_real or npair > ctrl.complex_pairs:
        raise ValueError(f"the start has {nr} real and {npair} complex poles; the structure allows "
                         f"{ctrl.n_real} and {ctrl.complex_pairs}")
    rng = rng or np.random.default_rng(0)
    lo, hi = ctrl.bounds()
    top = hi[0]
    ex_r, ex_c = ctrl.n_real - nr, ctrl.complex_pairs - npair
    a_real = list(np.log10(-lam_r / (2 * np.pi))) + list(np.linspace(0.0, top - 0.5, max(ex_r, 1))[:ex_r])
    a_pair = []
    for l in lam_c:
        a_pair += [np.log10(-l.real / (2 * np.pi)), np.log10(l.imag / (2 * np.pi))]
    for f in np.linspace(0.0, top - 0.5, max(ex_c, 1))[:ex_c]:
        a_pair += [f - 0.3, f]
    ny, nu = ctrl.ny, ctrl.nu
    # rows of B / columns of C in the structure's order: real states, then pairs
    Bn = np.zeros((ctrl.order, ny))
    Cn = np.zeros((nu, ctrl.order))
    Bn[:nr], Cn[:, :nr] = Bm[:nr], Cm[:, :nr]
    Bn[nr:ctrl.n_real] = 1e-2 * rng.normal(size=(ex_r, ny))
    j = ctrl.n_real
    Bn[j:j + 2 * npair], Cn[:, j:j + 2 * npair] = Bm[nr:], Cm[:, nr:]
    Bn[j + 2 * npair:] = 1e-2 * rng.normal(size=(2 * ex_c, ny))
    # balance each state's input and output gains (the modal form's free scaling)
    # (one factor per real state, one per complex pair: the pair's block is a rotation)
    groups = [[i] for i in range(ctrl.n_real)] + [[j, j + 1] for j in range(ctrl.n_real, ctrl.order, 2)]
    for g in groups:
        nb, nc = np.linalg.norm(Bn[g]), np.linalg.norm(Cn[:, g]) / ctrl.g0
        if nb > 0 and nc > 0:
            s = np.sqrt(nc / nb)
            Bn[g] *= s
            Cn[:, g] /= s
    x = np.concatenate([a_real, a_pair, Bn.ravel(), (Cn / ctrl.g0).ravel(), (np.asarray(D, float) / ctrl.g0).ravel()])
    return np.clip(x, lo, hi)
