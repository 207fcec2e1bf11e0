"""reduction.bordered: ``S Z^-1 R`` of many sum-of-terms systems by bordered elimination (the
numba kernel) and by numpy's LAPACK solve, against a plain solve of each system (the closed
form ``S Z^-1 R``), on systems that need pivoting (zero diagonals), symmetric and not."""

import numpy as np
import pytest

from reduction.bordered import kernel, split_terms, tile_width, transfer

ENGINES = ["lapack"] + (["kernel"] if kernel() is not None else [])


def _case(rng, nv=5, nf=37, n=9, q=3, p=2, symmetric=False, zero_diagonal=False):
    mats = [rng.standard_normal((nv, n, n)) for _ in range(3)]
    if symmetric:
        mats = [m + np.swapaxes(m, 1, 2) for m in mats]
    if zero_diagonal:        # a saddle-point pattern: pivoting is needed at every step
        for m in mats:
            m[:, np.arange(n), np.arange(n)] = 0.0
    coeffs = rng.standard_normal((3, nf)) + 1j * rng.standard_normal((3, nf))
    rhs = [rng.standard_normal((nv, n, q)) for _ in range(2)]
    rc = rng.standard_normal((2, nf)) + 1j * rng.standard_normal((2, nf))
    S = rng.standard_normal((p, n))
    Z = np.einsum("tk,tvij->vkij", coeffs, np.array(mats))
    R = np.einsum("tk,tvij->vkij", rc, np.array(rhs))
    return (mats, coeffs, rhs, rc, S), S @ np.linalg.solve(Z, R)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("symmetric,zero_diagonal,p,q", [(False, False, 2, 3), (True, True, 1, 4), (True, False, 4, 1),
                                                         (False, True, 3, 3)])
def test_transfer_is_s_z_inverse_r(engine, symmetric, zero_diagonal, p, q):
    rng = np.random.default_rng(7)
    args, ref = _case(rng, p=p, q=q, symmetric=symmetric, zero_diagonal=zero_diagonal)
    Y = transfer(*args, symmetric=symmetric, engine=engine)
    assert Y.shape == ref.shape
    np.testing.assert_allclose(Y, ref, rtol=0, atol=1e-11 * np.abs(ref).max())


@pytest.mark.skipif(kernel() is None, reason="numba is not installed")
def test_kernel_threads_and_tiles_give_the_same_numbers():
    rng = np.random.default_rng(3)
    args, ref = _case(rng, nv=7, nf=301, n=12, q=2, p=1)
    one = transfer(*args, engine="kernel")
    two = transfer(*args, engine="kernel", threads=2)
    np.testing.assert_array_equal(one, two)        # the same tiles, bit for bit
    np.testing.assert_allclose(one, ref, rtol=0, atol=1e-11 * np.abs(ref).max())


@pytest.mark.parametrize("engine", ENGINES)
def test_a_singular_system_is_refused(engine):
    rng = np.random.default_rng(1)
    (mats, coeffs, rhs, rc, S), _ = _case(rng, nv=3, nf=4, n=5)
    mats = [m.copy() for m in mats]
    for m in mats:
        m[1, :, 2] = 0.0          # variant 1: column 2 of Z zero at every point
    with pytest.raises(np.linalg.LinAlgError):
        transfer(mats, coeffs, rhs, rc, S, engine=engine)


def test_split_terms_and_tile_width():
    rng = np.random.default_rng(2)
    X = rng.standard_normal((2, 3, 3)) + 1j * rng.standard_normal((2, 3, 3))
    Y = rng.standard_normal((2, 3, 3))
    c, d = np.array([1.0 + 2j, 3j]), np.array([0.5, -1.0 + 1j])
    mats, cs = split_terms([X, Y, np.zeros((2, 3, 3))], [c, d, c])
    assert len(mats) == 3 and cs.shape == (3, 2)
    built = np.einsum("tk,tvij->kvij", cs, np.array(mats))
    np.testing.assert_allclose(built, c[:, None, None, None] * X + d[:, None, None, None] * Y, rtol=1e-15)
    for nf in (1, 7, 200, 1000):
        w = tile_width(nf, 19, 19, cache=2**21)
        assert w % 4 == 0 and 4 <= w <= 128 and 2 * 16 * 19 * 19 * w <= 2**21 + 2 * 16 * 19 * 19 * 4
