r"""Free-free modes of an elastic solid, by quadratic hexahedra.

Linear isotropic elasticity on the mesh of :func:`solids.mesh.block_mesh` with 27-node
(triquadratic) hexahedra of scikit-fem; the generalised eigenproblem
:math:`K \phi = \omega^2 M \phi` is solved by shift-invert Lanczos
(:func:`scipy.sparse.linalg.eigsh`) about a *negative* shift, so that the factored matrix
:math:`K + |\sigma| M` is positive definite although :math:`K` is singular, and the six
rigid-body modes come out with the elastic ones. The rigid-body space is checked: its six
eigenvalues must be round-off next to the first elastic one, and the exact rigid fields
(translations, rotations about the centre of mass) must span it. The elastic modes are
made exactly M-orthogonal to those fields and mass-normalised, so a body moving as
``T(r) u + Phi(r) q`` has a block-diagonal mass matrix ``diag(M_rigid, I)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .mesh import Block, SolidError, block_mesh

#: The six rigid eigenvalues must be below this times the first elastic one.
RIGID_RTOL = 1e-8


@dataclass(frozen=True)
class FreeModes:
    """The free-free modes of a solid.

    Attributes
    ----------
    frequency_hz : (q,) elastic natural frequencies, ascending
    shapes : (ndof, q) mass-normalised elastic shapes (interleaved x, y, z per FE node)
    rigid_mass : (6, 6) the FE mass matrix of the rigid fields (translations, rotations about ``cm``)
    cm : (3,) the FE centre of mass
    rigid_residual : max |lambda_rigid| / lambda_first_elastic (round-off for a free solid)
    n_dofs : FE degrees of freedom
    blocks : the solid, as meshed (translated by ``-offset``)
    basis : the scikit-fem basis (to interpolate the shapes at points)
    K, M : the FE stiffness and mass matrices (sparse); ``K`` at the E of the solve, shared by the solids derived
        from it at another E (:meth:`stiffness_matrix` scales it by ``K_scale``)
    elements : ``(dofs, lo, h)``: each element's DOFs in tensor order (81, ne), lowest corner and edges (ne, 3)
    offset : where the meshed solid's origin sits (the cache is by shape, not by position)
    """

    frequency_hz: np.ndarray
    shapes: np.ndarray
    rigid_mass: np.ndarray
    cm: np.ndarray
    rigid_residual: float
    n_dofs: int
    blocks: tuple
    basis: object
    K: object
    M: object
    elements: tuple = ()
    offset: tuple = (0.0, 0.0, 0.0)
    K_scale: float = 1.0
    #: :meth:`point_weights` by point and placement (shared by the solids :func:`dataclasses.replace` derives:
    #: keyed by the offset and checked against the elements it was computed on)
    weights_memo: dict = field(default_factory=dict, compare=False, repr=False)

    def stiffness_matrix(self):
        """The FE stiffness matrix at this solid's E: ``K`` (of the solve it shares) times ``K_scale``."""
        return self.K * self.K_scale if self.K_scale != 1.0 else self.K

    def nearest_material_point(self, points) -> np.ndarray:
        """The point of the solid nearest to each row of ``points`` (n, 3), nudged inside."""
        p = np.atleast_2d(np.asarray(points, float)) - np.asarray(self.offset)
        best = None
        dist = np.full(len(p), np.inf)
        for b in self.blocks:
            lo, hi = np.asarray(b.lo), np.asarray(b.hi)
            eps = 1e-9 * (hi - lo)
            c = np.clip(p, lo + eps, hi - eps)
            d = np.linalg.norm(c - p, axis=1)
            better = d < dist
            best = c if best is None else np.where(better[:, None], c, best)
            dist = np.minimum(d, dist)
        return best

    def point_weights(self, points):
        """The FE DOFs and weights of the displacement at each point, at the solid's point nearest it:
        ``(dofs, w)``, (n, 27, 3) DOF indices (x, y, z of the 27 nodes of the box element holding the point)
        and (n, 27) triquadratic shape-function values (tensor products of 1D ones)."""
        pts = np.ascontiguousarray(np.atleast_2d(np.asarray(points, float)))
        key = (tuple(self.offset), pts.shape, pts.tobytes())
        hit = self.weights_memo.get(key)
        if hit is not None and hit[0] is self.elements:
            return hit[1], hit[2]
        dofs, ws = self._weights(pts)
        dofs.setflags(write=False)
        ws.setflags(write=False)
        if len(self.weights_memo) < 4096:
            self.weights_memo[key] = (self.elements, dofs, ws)
        return dofs, ws

    def _weights(self, points):
        """:meth:`point_weights` computed."""
        p = self.nearest_material_point(points)
        order, lo, h = self.elements
        dofs = np.empty((len(p), 27, 3), dtype=np.int64)
        ws = np.empty((len(p), 27))
        for k, x in enumerate(p):
            inside = np.all((x >= lo - 1e-12 * h) & (x <= lo + h + 1e-12 * h), axis=1)
            e = int(np.nonzero(inside)[0][0])
            xi = (x - lo[e]) / h[e]
            w = [np.array([2 * (t - 0.5) * (t - 1), -4 * t * (t - 1), 2 * t * (t - 0.5)]) for t in xi]
            ws[k] = np.einsum("i,j,k->ijk", *w).ravel()                  # 27, tensor order (x slowest)
            dofs[k] = order[:, e].reshape(27, 3)
        return dofs, ws

    def interpolation(self, points):
        """The sparse map from FE DOFs to the displacement at each point (3 n, ndof),
        rows ``x(p1..pn), y(p1..pn), z(p1..pn)`` (:meth:`point_weights`)."""
        import scipy.sparse as sp

        dofs, ws = self.point_weights(points)
        n = len(ws)
        rows = (np.arange(3)[:, None, None] * n + np.arange(n)[None, :, None]) + np.zeros((1, 1, 27), dtype=np.int64)
        cols = dofs.transpose(2, 0, 1)
        vals = np.broadcast_to(ws, (3, n, 27))
        return sp.csr_matrix((vals.ravel(), (rows.ravel(), cols.ravel())), shape=(3 * n, self.n_dofs))

    def mesh_points(self) -> np.ndarray:
        """The FE nodes in global coordinates (n, 3)."""
        return self.basis.doflocs[:, 0::3].T + np.asarray(self.offset)

    def at(self, points) -> np.ndarray:
        """Elastic shapes at points: (n, 3, q); a point off the solid takes its nearest point's
        (the 27 nodes' shapes gathered and weighted: no copy of the whole shape matrix)."""
        dofs, ws = self.point_weights(np.atleast_2d(np.asarray(points, float)))
        return np.einsum("nk,nkcq->ncq", ws, self.shapes[dofs])


def rigid_fields(doflocs: np.ndarray, cm) -> np.ndarray:
    """The six rigid-body fields at the FE DOFs: translations x, y, z, then small rotations about
    the global axes through ``cm`` (``u = theta x (r - cm)``), as ``point_kinematics``."""
    n = doflocs.shape[1]
    R = np.zeros((n, 6))
    comp = np.arange(n) % 3
    r = doflocs[:, np.arange(n)] - np.asarray(cm)[:, None]
    for c in range(3):
        R[comp == c, c] = 1.0
    for a in range(3):                    # rotation about axis a: u = e_a x r
        e = np.zeros(3)
        e[a] = 1.0
        u = np.cross(e, r.T).T            # (3, n)
        R[:, 3 + a] = u[comp, np.arange(n)]
    return R


#: 1D quadratic Lagrange matrices on a unit interval (nodes 0, 1/2, 1): mass, stiffness and
#: ``C[i, j] = int phi_i' phi_j``; a box element's matrices are their tensor products.
_M1 = np.array([[4.0, 2.0, -1.0], [2.0, 16.0, 2.0], [-1.0, 2.0, 4.0]]) / 30.0
_K1 = np.array([[7.0, -8.0, 1.0], [-8.0, 16.0, -8.0], [1.0, -8.0, 7.0]]) / 3.0
_C1 = np.array([[-3.0, -4.0, 1.0], [4.0, 0.0, -4.0], [-1.0, 4.0, 3.0]]) / 6.0


def _derivative_blocks(h: np.ndarray) -> np.ndarray:
    """``D[e, a, b, p, q] = int d_a phi_p d_b phi_q`` over each box element (edges ``h``, (ne, 3)),
    for the 27 triquadratic shape functions in tensor order (x slowest)."""
    ne = h.shape[0]
    D = np.empty((ne, 3, 3, 27, 27))
    for a in range(3):
        for b in range(3):
            f = []
            for c in range(3):
                if c == a and c == b:
                    f.append(_K1[None] / h[:, c, None, None])
                elif c == a:
                    f.append(np.broadcast_to(_C1, (ne, 3, 3)))
                elif c == b:
                    f.append(np.broadcast_to(_C1.T, (ne, 3, 3)))
                else:
                    f.append(_M1[None] * h[:, c, None, None])
            D[:, a, b] = np.einsum("eij,ekl,emn->eikmjln", *f).reshape(ne, 27, 27)
    return D


def _local_order(basis, mesh) -> tuple[np.ndarray, np.ndarray]:
    """Each element's global DOFs in the tensor order of :func:`_derivative_blocks` (3 p + i), and edges."""
    dofs = basis.element_dofs                                  # (81, ne)
    corners = mesh.p[:, mesh.t]                                # (3, 8, ne)
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    pos = basis.doflocs[:, dofs]                               # (3, 81, ne)
    idx = np.rint(2 * (pos - lo[:, None]) / (hi - lo)[:, None]).astype(int)
    local = 3 * (9 * idx[0] + 3 * idx[1] + idx[2]) + dofs % 3  # (81, ne)
    order = np.empty_like(dofs)
    np.put_along_axis(order, local, dofs, axis=0)
    return order, (hi - lo).T


def matrices(mesh, rho, E: float, nu: float):
    """The stiffness and mass matrices of triquadratic box elements, assembled from exact tensor-product
    element matrices (every element of a block mesh is an axis-aligned box); the scikit-fem basis gives
    the DOF numbering and the interpolation at points. The mass matrix couples only like components
    (``M_e = M_s (x) I_3``), so it is assembled on that third of the pattern (its products, one per
    Lanczos step, cost a third); both are returned in CSR form with 32-bit indices."""
    from skfem import Basis, ElementHex2, ElementVector

    basis = Basis(mesh, ElementVector(ElementHex2()), intorder=2)
    lam = E * nu / ((1 + nu) * (1 - 2 * nu))
    mu = E / (2 * (1 + nu))
    order, h = _local_order(basis, mesh)
    D = _derivative_blocks(h)
    ne = h.shape[0]
    lap = D[:, 0, 0] + D[:, 1, 1] + D[:, 2, 2]
    Ke = np.zeros((ne, 27, 3, 27, 3))
    for i in range(3):
        for j in range(3):
            Ke[:, :, i, :, j] = mu * D[:, j, i] + lam * D[:, i, j] + (mu * lap if i == j else 0.0)
    Ms = np.einsum("eij,ekl,emn->eikmjln", *[_M1[None] * h[:, c, None, None] for c in range(3)]).reshape(ne, 27, 27)
    Ms *= np.asarray(rho, float)[:, None, None]
    n = basis.N
    dofs = order.T.astype(np.int32)                               # (ne, 81)
    K = _summed(Ke.reshape(ne, 81, 81), dofs, n)
    comp = dofs.reshape(ne, 27, 3).transpose(2, 0, 1).reshape(3 * ne, 27)
    M = _summed(np.broadcast_to(Ms[None], (3, ne, 27, 27)).reshape(3 * ne, 27, 27), comp, n)
    return basis, K, M


def _summed(Ae: np.ndarray, dofs: np.ndarray, n: int):
    """The sparse (CSR) sum of element matrices ``Ae`` (ne, k, k) on their global ``dofs`` (ne, k)."""
    import scipy.sparse as sp

    k = dofs.shape[1]
    rows = np.broadcast_to(dofs[:, :, None], (len(dofs), k, k)).ravel()
    cols = np.broadcast_to(dofs[:, None, :], (len(dofs), k, k)).ravel()
    return sp.csr_matrix((Ae.ravel(), (rows, cols)), shape=(n, n))


def skfem_matrices(mesh, rho, E: float, nu: float):
    """The same matrices by scikit-fem's own assembly (slow; a check of :func:`matrices`)."""
    from skfem import Basis, BilinearForm, ElementHex2, ElementVector, asm
    from skfem.helpers import ddot, dot, sym_grad, trace

    basis = Basis(mesh, ElementVector(ElementHex2()), intorder=5)
    lam = E * nu / ((1 + nu) * (1 - 2 * nu))
    mu = E / (2 * (1 + nu))

    @BilinearForm
    def stiffness(u, v, w):
        eu, ev = sym_grad(u), sym_grad(v)
        return 2 * mu * ddot(eu, ev) + lam * trace(eu) * trace(ev)

    @BilinearForm
    def mass(u, v, w):
        return w.rho * dot(u, v)

    nqp = basis.X.shape[1]
    return asm(stiffness, basis).tocsc(), asm(mass, basis, rho=np.repeat(rho[:, None], nqp, axis=1)).tocsc()


def _eigs(K, M, fmax_hz: float, n0: int):
    """The eigenpairs of (K, M) up to beyond ``fmax_hz`` (at least ``n0``), by shift-invert about a
    negative shift factored once."""
    n = K.shape[0]
    wmax2 = (2 * np.pi * fmax_hz) ** 2
    diag_ratio = float(np.max(K.diagonal() / M.diagonal()))
    # a shift of a tenth of the band keeps the transformed spectrum spread (faster Lanczos convergence)
    sigma = -0.1 * min(wmax2, diag_ratio)
    A = K - sigma * M                                   # symmetric: its CSR arrays are its CSC arrays
    lu = spla.splu(sp.csc_matrix((A.data, A.indices, A.indptr), shape=A.shape), permc_spec="MMD_AT_PLUS_A",
                   options={"SymmetricMode": True})
    op = spla.LinearOperator(K.shape, matvec=lu.solve, dtype=float)
    k = min(n0, n - 2)
    v0 = np.random.default_rng(0).standard_normal(n)        # a fixed start: the same modes in every run
    while True:
        lam, vec = spla.eigsh(K, k=k, M=M, sigma=sigma, which="LM", OPinv=op, v0=v0)
        order = np.argsort(lam)
        lam, vec = lam[order], vec[:, order]
        if lam[-1] > wmax2 or k >= n - 2:
            return lam, vec
        # the count of modes grows as a power of frequency (1/2 beams, 1 plates, 3 solids): extrapolate it
        f = np.sqrt(np.maximum(lam[6:], 1e-300))
        half = len(f) // 2
        slope = np.polyfit(np.log(f[half:]), np.log(np.arange(half, len(f)) + 1.0), 1)[0] if len(f) > 3 else 3.0
        need = 6 + len(f) * (np.sqrt(wmax2) / f[-1]) ** float(np.clip(slope, 0.5, 3.0))
        k = int(min(max(2 * k, 1.2 * need + 8), n - 2))


def _elastic(lam, vec, M, R):
    """The elastic modes: made M-orthogonal to the exact rigid fields and mass-normalised."""
    Mr = R.T @ (M @ R)
    phi = vec[:, 6:]
    phi = phi - R @ np.linalg.solve(Mr, R.T @ (M @ phi))
    phi = phi / np.sqrt(np.einsum("ij,ij->j", phi, M @ phi))
    return lam[6:], phi, Mr


def _mode_count_guess(blocks, E, nu, fmax_hz, size, n_fine: int) -> int:
    """How many eigenpairs to ask the fine mesh for: the count below ``fmax_hz`` on a mesh of twice the
    element edge (a conforming FE is stiffer, so it undercounts a little), plus a margin; one Lanczos
    run on the fine mesh instead of a growing sequence of them."""
    from .mesh import default_size

    if n_fine < 6000:
        return 6 + 12
    mesh, rho = block_mesh(blocks, 2 * (default_size(blocks) if size is None else size), 1)
    _, K, M = matrices(mesh, rho, E, nu)
    lam, _ = _eigs(K, M, fmax_hz, 6 + 12)
    return int(1.25 * np.count_nonzero(lam <= (2 * np.pi * fmax_hz) ** 2) + 10)


@lru_cache(maxsize=32)
def _cached(blocks: tuple, E: float, nu: float, fmax_hz: float, size, divisions: int) -> FreeModes:
    mesh, rho = block_mesh(blocks, size, divisions)
    basis, K, M = matrices(mesh, rho, E, nu)
    order, h = _local_order(basis, mesh)
    elements = (order, mesh.p[:, mesh.t].min(axis=1).T, h)
    mass = sum(b.density * b.volume for b in blocks)
    doflocs = basis.doflocs
    ones = np.zeros(K.shape[0])
    ones[0::3] = 1.0
    m_fe = ones @ (M @ ones)
    xs = np.zeros(K.shape[0])
    cm = np.zeros(3)
    for c in range(3):
        xs[:] = 0.0
        xs[0::3] = doflocs[c, 0::3]
        cm[c] = xs @ (M @ ones) / m_fe
    if abs(m_fe - mass) > 1e-8 * mass:
        raise SolidError(f"the mesh's mass {m_fe:.6g} kg differs from the blocks' {mass:.6g} kg (overlapping blocks?)")
    lam, vec = _eigs(K, M, fmax_hz, _mode_count_guess(blocks, E, nu, fmax_hz, size, K.shape[0]))
    R = rigid_fields(doflocs, cm)
    lam_e, phi, Mr = _elastic(lam, vec, M, R)
    if len(lam_e) == 0:
        raise SolidError("the mesh is too coarse for any elastic mode")
    rigid_residual = float(np.max(np.abs(lam[:6])) / lam_e[0])
    # the rigid eigenvectors must lie in the span of the exact rigid fields
    V = vec[:, :6]
    off = V - R @ np.linalg.solve(Mr, R.T @ (M @ V))
    span = float(np.sqrt(np.max(np.einsum("ij,ij->j", off, M @ off))))
    if rigid_residual > RIGID_RTOL or span > 1e-6:
        raise SolidError(f"the six rigid-body modes are not recovered (|lambda| / lambda_7 = {rigid_residual:.3g}, "
                         f"off the rigid fields by {span:.3g}): is the solid in one piece?")
    keep = lam_e <= (2 * np.pi * fmax_hz) ** 2
    f = np.sqrt(np.maximum(lam_e[keep], 0.0)) / (2 * np.pi)
    return FreeModes(f, phi[:, keep], Mr, cm, rigid_residual, K.shape[0], blocks, basis, K, M, elements)


def free_modes(blocks, E: float, nu: float, fmax_hz: float, *, size: float | None = None,
               divisions: int = 2) -> FreeModes:
    """The elastic free-free modes of a solid up to ``fmax_hz``, cached by geometry and material.

    Parameters
    ----------
    blocks : sequence of Block
    E : float
        Young's modulus (Pa).
    nu : float
        Poisson's ratio, in (-1, 0.5).
    fmax_hz : float
        Keep the modes up to this frequency.
    size, divisions
        Mesh controls (:func:`solids.mesh.block_mesh`).

    Returns
    -------
    FreeModes

    Raises
    ------
    SolidError
        Bad material, a mesh too fine, or rigid-body modes not recovered.
    """
    if not (math.isfinite(E) and E > 0):
        raise SolidError(f"E must be positive, got {E!r}")
    if not (-1.0 < nu < 0.5):
        raise SolidError(f"nu must be in (-1, 0.5), got {nu!r}")
    if not (math.isfinite(fmax_hz) and fmax_hz > 0):
        raise SolidError(f"fmax must be positive, got {fmax_hz!r}")
    blocks = tuple(blocks)
    shift = np.min([b.lo for b in blocks], axis=0)
    local = tuple(Block(tuple(np.round(np.subtract(b.lo, shift), 12)), tuple(np.round(np.subtract(b.hi, shift), 12)),
                        b.density) for b in blocks)
    fm = _by_shape(local, float(E), float(nu), float(fmax_hz), None if size is None else float(size), int(divisions))
    return replace(fm, offset=tuple(shift), cm=fm.cm + shift)


#: Solved solids by shape, Poisson ratio and mesh: ``(FreeModes, E, fmax / sqrt(E))``, the last the reach.
_SOLVED: dict = {}


@lru_cache(maxsize=64)
def _by_shape(blocks: tuple, E: float, nu: float, fmax_hz: float, size, divisions: int) -> FreeModes:
    """The modes of a solid from a solve of the same shape at another ``E`` when it reaches far enough:
    ``K`` is linear in ``E`` at fixed ``nu``, so the shapes are the same and the frequencies scale as
    ``sqrt(E)`` (a material sweep costs one finite-element solve)."""
    key = (blocks, nu, size, divisions)
    hit = _SOLVED.get(key)
    if hit is not None and fmax_hz / math.sqrt(E) <= hit[2]:
        fm0, E0 = hit[0], hit[1]
        f = fm0.frequency_hz * math.sqrt(E / E0)
        n = int(np.count_nonzero(f <= fmax_hz))            # ascending: a prefix (views, no copies in the cache)
        return replace(fm0, frequency_hz=f[:n], shapes=fm0.shapes[:, :n], K_scale=fm0.K_scale * (E / E0))
    fm = _cached(blocks, E, nu, fmax_hz, size, divisions)
    if len(_SOLVED) >= 32:
        _SOLVED.pop(next(iter(_SOLVED)))
    _SOLVED[key] = (fm, E, fmax_hz / math.sqrt(E))
    return fm


def clear_cache() -> None:
    """Forget every solved solid (the next :func:`free_modes` of each solves its finite elements again)."""
    _cached.cache_clear()
    _by_shape.cache_clear()
    _SOLVED.clear()
