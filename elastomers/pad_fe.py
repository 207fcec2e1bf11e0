r"""Axial and shear stiffness of a rubber pad bonded between rigid plates, by finite elements.

The seed (isolation-stack-modeling.txt, section 2) takes the VITON springs' stiffness from
fine-mesh NASTRAN models and warns that a coarse model of two 20-node bricks over-estimates
the axial stiffness of the nearly incompressible rubber (nu = 0.499) by more than 2x. Here:

* a **locking-free** mixed displacement–pressure formulation (Taylor–Hood: quadratic
  displacements, linear pressure, ``p = -lambda div u`` enforced weakly with the
  ``1/lambda`` term, so nu = 0.5 is allowed), solved with scikit-fem;
* **axisymmetric** meshes for cylinders and cone frusta (with or without a central hole):
  Fourier harmonic 0 for the axial stiffness and harmonic 1 for the shear stiffness (the
  exact 3D problem for an axisymmetric body under a lateral load, reduced to the meridian
  plane);
* **3D** tetrahedral meshes (a quarter, by symmetry) for rectangular blocks and pyramid
  frusta, and to cross-check the axisymmetric shear;
* the **coarse model**: two 20-node serendipity bricks, pure displacement (it locks).

Boundary conditions as in the seed's Figs. 2 and 3: the base is fixed; the top plate moves
by a unit displacement, axially (axial stiffness) or laterally without moving up/down or
rocking (shear stiffness). The stiffness is ``x^T S x`` at the solution (twice the strain
energy per unit displacement squared), exactly the reaction force.

Both stiffnesses are linear in the Young's modulus at fixed Poisson ratio, so one solve per
shape gives the stiffness at any (complex, frequency-dependent) modulus.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


class PadError(ValueError):
    """A pad geometry or material that cannot be modelled (names what and why)."""


#: The pad shapes.
SHAPES = ("cylinder", "cone", "block", "pyramid")
#: The sizes each shape is given by, besides ``height`` (all) and an optional ``hole``.
SHAPE_DIMENSIONS = {"cylinder": ("diameter",), "cone": ("d_bottom", "d_top"), "pyramid": ("d_bottom", "d_top"),
                    "block": ("width", "depth")}


class PadDimensionError(PadError):
    """A dimension a pad shape needs and was not given, or one it does not take.

    Attributes
    ----------
    shape : str
    dimension : str
        The dimension at fault, e.g. ``"d_top"``.
    problem : {"required", "missing", "extra"}
        ``height`` not given, a size of the shape not given, a size the shape does not take.
    """

    def __init__(self, shape: str, dimension: str, problem: str):
        self.shape, self.dimension, self.problem = shape, dimension, problem
        super().__init__(self.describe())

    def describe(self, name=str) -> str:
        """The message, each input named by ``name(input)``: a command-line flag
        (``lambda d: "--" + d.replace("_", "-")``) or a file's key (the default)."""
        if self.problem == "required":
            return f"{name(self.dimension)} is required"
        verb = "needs" if self.problem == "missing" else "does not take"
        return f"{name('shape')} {self.shape} {verb} {name(self.dimension)}"


@dataclass(frozen=True)
class PadGeometry:
    """A pad bonded between two rigid plates.

    Parameters
    ----------
    shape : {"cylinder", "cone", "block", "pyramid"}
        ``cone`` is a circular cone frustum (``d_bottom`` at the fixed base, ``d_top`` at
        the moving plate); ``pyramid`` a square frustum (sides ``d_bottom``, ``d_top``);
        ``block`` a rectangular block ``width`` x ``depth``.
    height : float
        m.
    d_bottom, d_top : float
        Diameters (cylinder, cone) or square sides (pyramid), m. A cylinder has
        ``d_top = d_bottom``.
    width, depth : float
        Block sides, m.
    hole : float
        Diameter of a central through hole (cylinder, cone), m; 0 for none.
    """

    shape: str
    height: float
    d_bottom: float = 0.0
    d_top: float = 0.0
    width: float = 0.0
    depth: float = 0.0
    hole: float = 0.0

    @classmethod
    def from_dimensions(cls, shape: str, **dims: float) -> "PadGeometry":
        """The geometry from a shape and the dimensions a person gives: the one check of
        which dimensions each shape needs (:data:`SHAPE_DIMENSIONS`) and takes.

        Parameters
        ----------
        shape : str
            One of :data:`SHAPES`.
        **dims : float
            ``height`` and the shape's sizes (m): ``diameter`` (cylinder), ``d_bottom`` and
            ``d_top`` (cone, pyramid), ``width`` and ``depth`` (block); optional ``hole``.

        Raises
        ------
        PadDimensionError
            ``height`` or a size of the shape not given, or a size the shape does not take
            (the first such, in the order above; the extra ones alphabetically).
        PadError
            An unknown shape, or sizes that do not make a pad.
        """
        if shape not in SHAPES:
            raise PadError(f"pad shape '{shape}': expected one of {', '.join(SHAPES)}")
        if "height" not in dims:
            raise PadDimensionError(shape, "height", "required")
        need = SHAPE_DIMENSIONS[shape]
        for name in need:
            if name not in dims:
                raise PadDimensionError(shape, name, "missing")
        extra = sorted(set(dims) - set(need) - {"height", "hole"})
        if extra:
            raise PadDimensionError(shape, extra[0], "extra")
        if "diameter" in dims:
            dims = dict(dims)
            dims["d_bottom"] = dims["d_top"] = dims.pop("diameter")
        return cls(shape, **dims)

    def __post_init__(self):
        if self.shape not in SHAPES:
            raise PadError(f"pad shape '{self.shape}': expected one of {', '.join(SHAPES)}")
        if self.shape == "cylinder" and not self.d_top:
            object.__setattr__(self, "d_top", self.d_bottom)
        need = {**SHAPE_DIMENSIONS, "cylinder": ("d_bottom",)}[self.shape] + ("height",)
        for name in need:
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise PadError(f"pad ({self.shape}): {name} must be a positive length, got {v!r}")
        if self.hole:
            if self.shape not in ("cylinder", "cone"):
                raise PadError(f"pad ({self.shape}): a central hole is supported for cylinders and cones only")
            if not 0 < self.hole < min(self.d_bottom, self.d_top):
                raise PadError(f"pad ({self.shape}): hole diameter {self.hole!r} must be between 0 and the "
                               f"smaller end diameter {min(self.d_bottom, self.d_top)!r}")

    @property
    def axisymmetric(self) -> bool:
        return self.shape in ("cylinder", "cone")

    def loaded_area(self) -> float:
        """Area of the bonded face at mid-height."""
        if self.shape == "block":
            return self.width * self.depth
        d = 0.5 * (self.d_bottom + self.d_top)
        if self.shape == "pyramid":
            return d * d
        return np.pi / 4 * (d * d - self.hole ** 2)

    def shape_factor(self) -> float:
        """Loaded area over free (bulging) area, at mid-height: ``d / 4h`` for a solid cylinder."""
        if self.shape == "block":
            return self.width * self.depth / (2 * (self.width + self.depth) * self.height)
        d = 0.5 * (self.d_bottom + self.d_top)
        if self.shape == "pyramid":
            return d / (4 * self.height)
        return (d * d - self.hole ** 2) / (4 * (d + self.hole) * self.height)


def _lame(E, nu):
    if not (np.isfinite(E) and E > 0):
        raise PadError(f"Young's modulus must be positive, got {E!r}")
    if not (0 <= nu <= 0.5):
        raise PadError(f"Poisson ratio must be in [0, 0.5], got {nu!r}")
    G = E / (2 * (1 + nu))
    inv_lam = (1 - 2 * nu) / (E * nu / (1 + nu)) if nu > 0 else np.inf
    return G, inv_lam


def _graded(n, both=True, power=1.0):
    """n + 1 points on [0, 1], clustered at both ends (or at 1 only)."""
    t = np.linspace(0, 1, n + 1)
    if both:
        return 0.5 * (1 - np.cos(np.pi * t))
    return np.sin(0.5 * np.pi * t)


def _solve_saddle(A, B, C, dirichlet, values):
    """Solve ``[[A, -B^T], [-B, -C]] [u; p] = 0`` with ``u[dirichlet] = values``; return ``x^T S x``."""
    nu_, npr = A.shape[0], B.shape[0]
    S = sp.bmat([[A, -B.T], [-B, -C]], format="csc")
    n = nu_ + npr
    x = np.zeros(n)
    x[dirichlet] = values
    free = np.setdiff1d(np.arange(n), dirichlet)
    rhs = -(S[free][:, dirichlet] @ values)
    lu = spla.splu(S[free][:, free].tocsc())
    x[free] = lu.solve(rhs)
    k = float(x @ (S @ x))
    if not np.isfinite(k) or k <= 0:
        raise PadError("the finite-element solve failed (non-positive stiffness)")
    return k


# -- axisymmetric (meridian plane r, z) ------------------------------------------------

def _meridian_mesh(geom: PadGeometry, n_r: int, n_z: int):
    from skfem import MeshTri

    xi = _graded(n_r, both=bool(geom.hole))
    zeta = _graded(n_z)
    m = MeshTri.init_tensor(xi, zeta)
    xi_p, zeta_p = m.p
    z = zeta_p * geom.height
    R = 0.5 * (geom.d_bottom + (geom.d_top - geom.d_bottom) * zeta_p)
    r_in = 0.5 * geom.hole
    r = r_in + xi_p * (R - r_in)
    return MeshTri(np.array([r, z]), m.t)


def axisymmetric_per_modulus(geom: PadGeometry, nu: float, harmonic: int, n: int) -> float:
    """Stiffness per unit Young's modulus of an axisymmetric pad on the meridian plane.

    Parameters
    ----------
    geom : PadGeometry
        A cylinder or cone (``geom.axisymmetric``).
    nu : float
        Poisson ratio, up to 0.5.
    harmonic : {0, 1}
        The Fourier harmonic: 0 gives the axial stiffness, 1 the shear stiffness.
    n : int
        Elements through the height.

    Returns
    -------
    float
        Stiffness per unit Young's modulus (m); :func:`pad_stiffness` is the cached front door.
    """
    from skfem import Basis, BilinearForm, ElementTriP1, ElementTriP2, ElementVector, asm

    G, inv_lam = _lame(1.0, nu)
    n_z = max(4, n)
    n_r = max(4, int(round(n * max(geom.d_bottom, geom.d_top) / (2 * geom.height))) + 2)
    mesh = _meridian_mesh(geom, n_r, n_z)
    dim = 2 if harmonic == 0 else 3
    ub = Basis(mesh, ElementVector(ElementTriP2(), dim=dim), intorder=5)
    pb = ub.with_element(ElementTriP1())
    if harmonic == 0:
        fac = 2 * np.pi

        def strains(u, r):       # (e_rr, e_tt, e_zz) and engineering shear g_rz
            return (u.grad[0][0], u[0] / r, u.grad[1][1]), (u.grad[0][1] + u.grad[1][0],)
    else:
        fac = np.pi

        def strains(u, r):       # unknowns S, D, W: u_r = (S+D) cos, u_t = -(S-D) sin, u_z = W cos
            Ur = u.grad[0][0] + u.grad[1][0]
            Uz = u.grad[0][1] + u.grad[1][1]
            Vr = u.grad[0][0] - u.grad[1][0]
            Vz = u.grad[0][1] - u.grad[1][1]
            ett = 2 * u[1] / r
            return ((Ur, ett, u.grad[2][1]),
                    (Uz + u.grad[2][0], Vr + ett, Vz + u[2] / r))

    @BilinearForm
    def a(u, v, w):
        r = w.x[0]
        (n1, s1), (n2, s2) = strains(u, r), strains(v, r)
        e = sum(x * y for x, y in zip(n1, n2)) + 0.5 * sum(x * y for x, y in zip(s1, s2))
        return fac * 2 * G * e * r

    @BilinearForm
    def b(u, q, w):
        r = w.x[0]
        return fac * q * sum(strains(u, r)[0]) * r

    @BilinearForm
    def c(p, q, w):
        return fac * inv_lam * p * q * w.x[0]

    A, B, C = asm(a, ub), asm(b, ub, pb), asm(c, pb)
    return _solve_saddle(A, B, C, *_meridian_dirichlet(ub, geom, harmonic))


def _meridian_dirichlet(ub, geom: PadGeometry, harmonic: int):
    """The fixed dofs and their values: base fixed, top plate moved by a unit displacement
    (axial for harmonic 0, lateral for 1), and the axis conditions of a solid pad."""
    bottom = ub.get_dofs(lambda x: np.isclose(x[1], 0.0))
    top = ub.get_dofs(lambda x: np.isclose(x[1], geom.height))
    axis = ub.get_dofs(lambda x: np.isclose(x[0], 0.0)) if not geom.hole else None
    D, vals = [bottom.all()], [np.zeros(len(bottom.all()))]
    names = ["u^1", "u^2"] if harmonic == 0 else ["u^1", "u^2", "u^3"]
    load = {0: {"u^1": 0.0, "u^2": 1.0}, 1: {"u^1": 1.0, "u^2": 0.0, "u^3": 0.0}}[harmonic]
    for nm in names:
        d = top.all(nm)
        D.append(d)
        vals.append(np.full(len(d), load[nm]))
    if axis is not None:
        for nm in (["u^1"] if harmonic == 0 else ["u^2", "u^3"]):
            d = axis.all(nm)
            D.append(d)
            vals.append(np.zeros(len(d)))
    D = np.concatenate(D)
    vals = np.concatenate(vals)
    D, idx = np.unique(D, return_index=True)     # corners appear twice (same value: top wins over axis)
    return D, vals[idx]


# -- 3D, a quarter by symmetry -------------------------------------------------------

def _quarter_mesh(geom: PadGeometry, n: int):
    from skfem import MeshTet

    h = geom.height
    if geom.axisymmetric:
        a = b = 0.5 * max(geom.d_bottom, geom.d_top)
    elif geom.shape == "pyramid":
        a = b = 0.5 * max(geom.d_bottom, geom.d_top)
    else:
        a, b = 0.5 * geom.width, 0.5 * geom.depth
    nx = max(3, int(round(n * 2 * a / h)))
    ny = max(3, int(round(n * 2 * b / h)))
    s = _graded(nx, both=False)
    t = _graded(ny, both=False)
    z = _graded(max(3, n))
    m = MeshTet.init_tensor(s, t, z)
    X, Y, Z = m.p
    if geom.shape == "block":
        p = np.array([X * a, Y * b, Z * h])
    else:
        half = 0.5 * (geom.d_bottom + (geom.d_top - geom.d_bottom) * Z)
        if geom.axisymmetric:   # unit square -> quarter disc (elliptical grid mapping)
            X, Y = X * np.sqrt(1 - Y * Y / 2), Y * np.sqrt(1 - X * X / 2)
        p = np.array([X * half, Y * half, Z * h])
    return MeshTet(p, m.t)


def solid3d_per_modulus(geom: PadGeometry, nu: float, direction: str, n: int) -> float:
    """Stiffness per unit Young's modulus of the whole pad from a 3D quarter model.

    Parameters
    ----------
    geom : PadGeometry
        Any shape (cylinders and cones too, to cross-check :func:`axisymmetric_per_modulus`).
    nu : float
        Poisson ratio, up to 0.5.
    direction : {"axial", "shear"}
    n : int
        Elements through the height.

    Returns
    -------
    float
        Stiffness per unit Young's modulus (m); :func:`pad_stiffness` is the cached front door.
    """
    from skfem import Basis, BilinearForm, ElementTetP1, ElementTetP2, ElementVector, asm

    G, inv_lam = _lame(1.0, nu)
    mesh = _quarter_mesh(geom, n)
    ub = Basis(mesh, ElementVector(ElementTetP2()), intorder=4)
    pb = ub.with_element(ElementTetP1())

    def sym(u):
        g = u.grad
        return [[0.5 * (g[i][j] + g[j][i]) for j in range(3)] for i in range(3)]

    @BilinearForm
    def a(u, v, w):
        eu, ev = sym(u), sym(v)
        return 2 * G * sum(eu[i][j] * ev[i][j] for i in range(3) for j in range(3))

    @BilinearForm
    def b(u, q, w):
        return q * (u.grad[0][0] + u.grad[1][1] + u.grad[2][2])

    @BilinearForm
    def c(p, q, w):
        return inv_lam * p * q

    A, B, C = asm(a, ub), asm(b, ub, pb), asm(c, pb)
    h = geom.height
    bottom = ub.get_dofs(lambda x: np.isclose(x[2], 0.0)).all()
    top = ub.get_dofs(lambda x: np.isclose(x[2], h))
    x0 = ub.get_dofs(lambda x: np.isclose(x[0], 0.0))
    y0 = ub.get_dofs(lambda x: np.isclose(x[1], 0.0))
    if direction == "axial":     # symmetric about both planes: normal displacement zero on them
        load = {"u^1": 0.0, "u^2": 0.0, "u^3": 1.0}
        sym_dofs = [x0.all("u^1"), y0.all("u^2")]
    else:                        # shear in x: u_y = u_z = 0 on x = 0 (antisymmetric), u_y = 0 on y = 0
        load = {"u^1": 1.0, "u^2": 0.0, "u^3": 0.0}
        sym_dofs = [x0.all("u^2"), x0.all("u^3"), y0.all("u^2")]
    D = [np.concatenate(sym_dofs), bottom] + [top.all(k) for k in load]
    vals = [np.zeros(sum(len(d) for d in sym_dofs)), np.zeros(len(bottom))] + \
           [np.full(len(top.all(k)), v) for k, v in load.items()]
    D, idx = np.unique(np.concatenate(D), return_index=True)   # shared dofs carry equal values
    return 4 * _solve_saddle(A, B, C, D, np.concatenate(vals)[idx])


# -- the coarse model: two 20-node bricks, pure displacement --------------------------

def coarse_brick_axial(side_bottom: float, side_top: float, height: float, E: float, nu: float,
                       elements: int = 2) -> float:
    """Axial stiffness (N/m) of a square frustum modelled by ``elements`` stacked 20-node
    serendipity bricks in pure displacement form (full 3x3x3 Gauss integration): the
    seed's MIT/ABAQUS model of a VITON spring. It locks as nu -> 0.5."""
    from skfem import Basis, BilinearForm, ElementHexS2, ElementVector, MeshHex, asm

    G, inv_lam = _lame(E, nu)
    lam = 0.0 if not np.isfinite(inv_lam) else (np.inf if inv_lam == 0 else 1 / inv_lam)
    if not np.isfinite(lam):
        raise PadError("the pure-displacement model needs nu < 0.5")
    m = MeshHex.init_tensor(np.array([-0.5, 0.5]), np.array([-0.5, 0.5]), np.linspace(0, 1, elements + 1))
    X, Y, Z = m.p
    side = side_bottom + (side_top - side_bottom) * Z
    mesh = MeshHex(np.array([X * side, Y * side, Z * height]), m.t)
    ub = Basis(mesh, ElementVector(ElementHexS2()), intorder=5)

    @BilinearForm
    def a(u, v, w):
        g, k = u.grad, v.grad
        eu = [[0.5 * (g[i][j] + g[j][i]) for j in range(3)] for i in range(3)]
        ev = [[0.5 * (k[i][j] + k[j][i]) for j in range(3)] for i in range(3)]
        dev = sum(eu[i][j] * ev[i][j] for i in range(3) for j in range(3))
        return 2 * G * dev + lam * (g[0][0] + g[1][1] + g[2][2]) * (k[0][0] + k[1][1] + k[2][2])

    A = asm(a, ub).tocsr()
    bottom = ub.get_dofs(lambda x: np.isclose(x[2], 0.0)).all()
    top = ub.get_dofs(lambda x: np.isclose(x[2], height))
    tz = top.all("u^3")
    txy = np.concatenate([top.all("u^1"), top.all("u^2")])
    D = np.concatenate([bottom, txy, tz])
    vals = np.concatenate([np.zeros(len(bottom) + len(txy)), np.ones(len(tz))])
    x = np.zeros(A.shape[0])
    x[D] = vals
    free = np.setdiff1d(np.arange(A.shape[0]), D)
    x[free] = spla.spsolve(A[free][:, free].tocsc(), -(A[free][:, D] @ vals))
    return float(x @ (A @ x))


# -- public --------------------------------------------------------------------------

@dataclass(frozen=True)
class PadStiffness:
    """Axial and shear stiffness of a pad (N/m) at one modulus, and per unit modulus.

    Attributes
    ----------
    k_axial, k_shear : float
        N/m at Young's modulus ``E``.
    per_modulus_axial, per_modulus_shear : float
        m (stiffness per unit Young's modulus at this Poisson ratio): multiply a complex,
        frequency-dependent modulus by these to get the pad's complex stiffness.
    E, nu : float
    method : str
        Which models gave each number.
    mesh : int
        The mesh resolution (elements through the height).
    """

    geometry: PadGeometry
    E: float
    nu: float
    k_axial: float
    k_shear: float
    per_modulus_axial: float
    per_modulus_shear: float
    method: str
    mesh: int

    def to_json(self) -> dict:
        return {"k_axial": self.k_axial, "k_shear": self.k_shear, "E": self.E, "nu": self.nu,
                "shape": self.geometry.shape, "shape_factor": self.geometry.shape_factor(),
                "method": self.method, "mesh": self.mesh}


@lru_cache(maxsize=64)
def _unit_stiffness(geom: PadGeometry, nu: float, n: int):
    if geom.axisymmetric:
        return (axisymmetric_per_modulus(geom, nu, 0, n), axisymmetric_per_modulus(geom, nu, 1, n),
                "axisymmetric mixed u-p (harmonics 0 and 1)")
    return (solid3d_per_modulus(geom, nu, "axial", n), solid3d_per_modulus(geom, nu, "shear", n),
            "3D mixed u-p, quarter model")


def default_mesh(geom: PadGeometry) -> int:
    """16 elements through the height on the meridian plane (within 0.1% axial, 0.2% shear
    of the converged values for the seed's spring), 4 for the 3D models (within 1%; a 3D
    solve at 6 takes 20 s here, see docs/pad-stiffness.md)."""
    return 16 if geom.axisymmetric else 4


def pad_stiffness(geom: PadGeometry, E: float, nu: float, *, mesh: int | None = None) -> PadStiffness:
    """Axial and shear stiffness of a bonded pad by the locking-free finite-element models.

    Parameters
    ----------
    geom : PadGeometry
    E : float
        Young's modulus, Pa.
    nu : float
        Poisson ratio, up to 0.5 (the mixed formulation does not lock).
    mesh : int, optional
        Elements through the height (the other directions scale with the aspect ratio;
        the grids cluster at the bonded edges); :func:`default_mesh` if not given.
    """
    _lame(E, nu)
    mesh = default_mesh(geom) if mesh is None else mesh
    ka, ks, method = _unit_stiffness(geom, float(nu), int(mesh))
    return PadStiffness(geom, float(E), float(nu), E * ka, E * ks, ka, ks, method, int(mesh))


def calibrate_modulus(geom: PadGeometry, k_axial: float, nu: float, *, mesh: int | None = None) -> PadStiffness:
    """The Young's modulus for which the fine model gives the measured ``k_axial`` (the
    seed's calibration), with the shear stiffness it then predicts."""
    if not (np.isfinite(k_axial) and k_axial > 0):
        raise PadError(f"k_axial must be positive, got {k_axial!r}")
    mesh = default_mesh(geom) if mesh is None else mesh
    ka, _, _ = _unit_stiffness(geom, float(nu), int(mesh))
    return pad_stiffness(geom, k_axial / ka, nu, mesh=mesh)


def shape_factor_compression_modulus(E: float, nu: float, S: float, k: float = 1.0) -> float:
    """The classical effective compression modulus of a thin bonded disc,
    ``E_c = E (1 + 2 k S^2)`` (Gent and Lindley), corrected for bulk compressibility
    ``1/E_c' = 1/E_c + 1/K_bulk`` (Gent; ``K_bulk = E / (3 (1 - 2 nu))``)."""
    Ec = E * (1 + 2 * k * S * S)
    if nu >= 0.5:
        return Ec
    K = E / (3 * (1 - 2 * nu))
    return 1 / (1 / Ec + 1 / K)


def stiffness_models(geom: PadGeometry, nu: float, modulus, *, mesh: int | None = None):
    """The pad's shear and axial stiffness models from a frequency-dependent complex
    Young's modulus.

    Parameters
    ----------
    modulus : elastomers.models.StiffnessModel
        Any model (table, four-pole, fractional, rational ...) whose values are the complex
        Young's modulus in Pa. The fine model is linear in the modulus, so the stiffness
        models are the modulus model scaled by the stiffness per unit modulus (one solve).

    Returns
    -------
    (k_shear, k_axial) : StiffnessModel
    """
    ps = pad_stiffness(geom, 1.0, nu, mesh=mesh)
    return modulus.scaled(ps.per_modulus_shear), modulus.scaled(ps.per_modulus_axial)
