"""Large-deformation finite elements for cavity expansion (engine behind ``cavrheo.mechanics``).

Formulation
-----------
Total Lagrangian, mixed displacement-pressure (u-p) so that a nearly incompressible
gel does not lock: Taylor-Hood pairs, P2-P1 on the 1D spherical line, Q2-Q1 on the 2D
axisymmetric quadrilaterals (isoparametric, so the cavity arc is curved). The unknowns
are the displacement ``u`` and a pressure-like field ``p`` (Cauchy mean stress, tension
positive) with the weak form

    int  P(F, p) : grad(du) dV = 0                          (all admissible du)
    int  (J - 1 - p / kappa) dp dV = 0                      (all dp)

``P = F S`` the first Piola-Kirchhoff stress and ``S`` the second,

    S = S_iso + S_visc + p J C^-1
    S_iso  = (1 - g1 - g2) S0 + g1 q1 + g2 q2,     S0 = mu J^(-2/3) (I - I1/3 C^-1)
    q_k(t) = int_0^t exp(-(t-s)/tau_k) dS0/ds ds   (exact recursion for S0 linear in a step)
    S_visc = J F^-1 [2 eta dev(D)] F^-T,   D = sym(dF/dt F^-1)

i.e. a nearly incompressible neo-Hookean solid (``mu`` the instantaneous shear
modulus, ``kappa`` the bulk modulus) whose isochoric stress relaxes with the two-term
Prony series of eq. 9 (the hereditary integral on the second Piola-Kirchhoff stress,
objective because it lives in the reference frame), in parallel with a Kelvin-Voigt
dashpot of viscosity ``eta``. ``dF/dt = (dF/da) da/dt``: ``dF/da`` the variable-step
BDF2 difference of the converged states along the loading path (backward Euler on the
first step), ``da/dt`` the prescribed wall speed (see ``stress``).

Only the components of F that the symmetry allows are unknown: (rr, thetatheta) for the
sphere, where the two hoop stretches are equal, and (rr, rz, zr, zz, thetatheta) for the
axisymmetric body. The consistent tangent is the complex-step derivative of the stress
function with respect to those components, exact to round-off, so Newton converges
quadratically and new material terms need no hand-derived linearisation. Geometric
factors 4 pi (sphere) and 2 pi (axisymmetric) are dropped from every integral: the wall
stress is a ratio in which they cancel.

Wall stress
-----------
The cavity wall displacement is prescribed. The generalised force conjugate to the
volume-equivalent cavity radius ``a`` is ``f . dx_wall/da``, with ``f`` the internal
nodal forces at the wall, and the wall stress is that force over ``dV/da = a^2`` (per
steradian / per radian): exactly the cavity pressure for a sphere, and the
volume-work-equivalent mean normal stress for a spheroid. The viscous share is the
virtual power of the viscous stress in the volume mode, ``int tau_v : sym(dF F^-1) dV /
a^2``, where ``dF`` is the response of the body to a unit change of ``a`` at fixed
aspect ratio (one extra solve with the converged tangent's factorisation). The pressure
field does no work in that isochoric mode, so the split is clean: exactly ``4 eta adot/a
(1 - a^3/b^3)`` for a thick incompressible sphere, and a change of shape at constant
volume (a turning AR) is not mistaken for volume-driven flow. The elastic share is the
rest.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu
from skfem import (
    Basis,
    ElementLineP1,
    ElementLineP2,
    ElementQuad1,
    ElementQuad2,
    ElementVector,
    MeshLine,
    MeshQuad1,
    MeshQuad2,
)

from cavrheo.units import m_to_mm

# Conditions of the 2D cavity wall (see ``cylinder_axisym``).
WALL_KINDS = ("bonded", "sliding")

# Complex-step increment: far below round-off of the real part, so the tangent is exact.
_CSTEP = 1e-30


def _det3(F: np.ndarray) -> np.ndarray:
    return (
        F[0, 0] * (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1])
        - F[0, 1] * (F[1, 0] * F[2, 2] - F[1, 2] * F[2, 0])
        + F[0, 2] * (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0])
    )


def _inv3(F: np.ndarray, det: np.ndarray) -> np.ndarray:
    inv = np.empty_like(F)
    inv[0, 0] = F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1]
    inv[0, 1] = F[0, 2] * F[2, 1] - F[0, 1] * F[2, 2]
    inv[0, 2] = F[0, 1] * F[1, 2] - F[0, 2] * F[1, 1]
    inv[1, 0] = F[1, 2] * F[2, 0] - F[1, 0] * F[2, 2]
    inv[1, 1] = F[0, 0] * F[2, 2] - F[0, 2] * F[2, 0]
    inv[1, 2] = F[0, 2] * F[1, 0] - F[0, 0] * F[1, 2]
    inv[2, 0] = F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]
    inv[2, 1] = F[0, 1] * F[2, 0] - F[0, 0] * F[2, 1]
    inv[2, 2] = F[0, 0] * F[1, 1] - F[0, 1] * F[1, 0]
    return inv / det


def _mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return np.einsum("ik...,kj...->ij...", A, B)


def _tr(A: np.ndarray) -> np.ndarray:
    return A[0, 0] + A[1, 1] + A[2, 2]


@dataclass(frozen=True)
class MaterialLaw:
    """Constitutive constants in SI (Pa, Pa s, s); see the module docstring."""

    mu_pa: float
    kappa_pa: float
    eta_pa_s: float
    prony_g: tuple[float, float]
    prony_tau_s: tuple[float, float]


@dataclass
class MaterialState:
    """History at the quadrature points after the last converged step."""

    s0: np.ndarray  # (3, 3, n) elastic isochoric PK2 stress, Pa
    q: np.ndarray  # (2, 3, 3, n) Prony internal variables, Pa
    f_hist: list[np.ndarray] = field(default_factory=list)  # last two F, newest last
    a_hist: list[float] = field(default_factory=list)  # cavity radius of each, m
    time_s: float = 0.0  # time of the newest state

    @classmethod
    def undeformed(cls, n: int, time_s: float, r0_m: float) -> MaterialState:
        eye = np.repeat(np.eye(3)[:, :, None], n, axis=2)
        return cls(np.zeros((3, 3, n)), np.zeros((2, 3, 3, n)), [eye], [r0_m], time_s)


@dataclass(frozen=True)
class Target:
    """Prescribed state of one step: time (s), cavity radius (m), its rate (m/s), AR."""

    time_s: float
    a_m: float
    adot_m_s: float
    ar: float


def bdf_weights(xs: list[float], x_new: float) -> np.ndarray:
    """Weights ``w`` with ``dy/dx(x_new) ~ w[0] y_new + w[1] y_-1 + w[2] y_-2``.

    Variable-step BDF2 when two past states exist, backward Euler otherwise.
    """
    h2 = x_new - xs[-1]
    if len(xs) < 2:
        return np.array([1.0 / h2, -1.0 / h2, 0.0])
    h1 = xs[-1] - xs[-2]
    return np.array(
        [(2 * h2 + h1) / (h2 * (h2 + h1)), -(h2 + h1) / (h1 * h2), h2 / (h1 * (h2 + h1))]
    )


def stress(law: MaterialLaw, F: np.ndarray, p: np.ndarray, state: MaterialState, target: Target):
    """First Piola-Kirchhoff stress and the pieces needed for the wall-stress split.

    Returns ``(P, J, S0, q_new, tau_v)`` (``tau_v`` the viscous Kirchhoff stress); works
    on complex ``F`` for the complex-step tangent.

    The deformation rate is ``dF/dt = (dF/da) da/dt``: ``dF/da`` the BDF2 difference of
    the converged states along the loading path (in the cavity radius, not in time), and
    ``da/dt`` the prescribed wall speed. The path F(a) is smooth where F(t) is not (the
    growth law is exponential in time), so this stays accurate on coarse frames.
    """
    J = _det3(F)
    Finv = _inv3(F, J)
    Cinv = _mm(Finv, np.swapaxes(Finv, 0, 1))
    C = _mm(np.swapaxes(F, 0, 1), F)
    I1 = _tr(C)
    eye = np.eye(3)[:, :, None]
    # An inverted trial state (J <= 0) gives NaN here; newton_step reports it.
    with np.errstate(invalid="ignore"):
        S0 = law.mu_pa * J ** (-2.0 / 3.0) * (eye - I1 / 3.0 * Cinv)
    dt = target.time_s - state.time_s
    g = np.asarray(law.prony_g)
    S_iso = (1.0 - g.sum()) * S0
    q_new = np.empty(state.q.shape, dtype=S0.dtype)
    for k in range(2):
        decay = np.exp(-dt / law.prony_tau_s[k])
        gamma = law.prony_tau_s[k] / dt * (1.0 - decay)
        q_new[k] = decay * state.q[k] + gamma * (S0 - state.s0)
        S_iso = S_iso + g[k] * q_new[k]
    S = S_iso + p * J * Cinv
    tau_v = np.zeros(F.shape, dtype=F.dtype)
    if law.eta_pa_s > 0 and target.a_m != state.a_hist[-1]:
        w = bdf_weights(state.a_hist, target.a_m)
        dFda = w[0] * F + w[1] * state.f_hist[-1]
        if len(state.f_hist) > 1:
            dFda = dFda + w[2] * state.f_hist[-2]
        L = target.adot_m_s * _mm(dFda, Finv)
        D = 0.5 * (L + np.swapaxes(L, 0, 1))
        devD = D - _tr(D) / 3.0 * eye
        tau_v = 2.0 * law.eta_pa_s * J * devD
        S = S + _mm(_mm(Finv, tau_v), np.swapaxes(Finv, 0, 1))
    return _mm(F, S), J, S0, q_new, tau_v


@dataclass
class Discretisation:
    """Precomputed Total-Lagrangian operators of one mesh (all in the reference frame).

    ``Bu`` maps element displacement dofs to the active F components,
    shape (n_loc_u, n_comp, n_el, n_qp); ``Np`` pressure shape values (n_loc_p, n_el,
    n_qp); ``dV`` quadrature weights times the symmetry factor (R^2 or R).
    """

    comp_index: list[list[tuple[int, int]]]
    Bu: np.ndarray
    Np: np.ndarray
    dV: np.ndarray
    dofs_u: np.ndarray  # (n_loc_u, n_el)
    dofs_p: np.ndarray  # (n_loc_p, n_el)
    n_u: int
    n_p: int
    doflocs_u: np.ndarray  # (dim, n_u) reference positions of the u dofs, m
    comp_of_dof: np.ndarray  # (n_u,) which displacement component each u dof is
    wall_dofs: np.ndarray  # u dofs on the cavity wall
    fixed_dofs: np.ndarray  # all Dirichlet u dofs (wall and symmetry)
    wall_angle: np.ndarray  # spheroid parametric angle of each wall dof (rad; 1D: 0)
    r0_m: float
    description: str
    dof_theta: np.ndarray | None = None  # parametric angle of every u dof (2D only)
    reference_ar: float = 1.0  # aspect ratio of the stress-free cavity
    # 2D: the (r, z) dofs of the wall nodes between the pole and the equator, shape
    # (2, n), and how they move on the spheroid (``cylinder_axisym``'s ``wall``).
    slide_dofs: np.ndarray = field(default_factory=lambda: np.zeros((2, 0), dtype=int))
    wall_kind: str = "bonded"
    # d(angle of each of those nodes) / d(angle of each interior arc vertex): identity on
    # the vertices, 1/2 to each end on an edge's midside node (kept at the middle).
    slip_map: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def __post_init__(self) -> None:
        n_loc_u, n_loc_p = self.dofs_u.shape[0], self.dofs_p.shape[0]
        offs_p = self.dofs_p + self.n_u
        allloc = np.vstack([self.dofs_u, offs_p])  # (n_loc, n_el)
        n_loc = n_loc_u + n_loc_p
        self._rows = np.broadcast_to(allloc[:, None, :], (n_loc, n_loc, allloc.shape[1])).ravel()
        self._cols = np.broadcast_to(allloc[None, :, :], (n_loc, n_loc, allloc.shape[1])).ravel()
        self.n_qp_total = self.dV.size
        self.free_dofs = np.setdiff1d(np.arange(self.n_u + self.n_p), self.fixed_dofs)
        # Position of each sliding node's (r, z) dofs inside ``wall_dofs``.
        pos = {d: i for i, d in enumerate(self.wall_dofs)}
        self.slide_pos = np.array(
            [[pos[d] for d in row] for row in self.slide_dofs], dtype=int
        ).reshape(2, -1)

    def fields(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Active F components (n_comp, n_el, n_qp) and p (n_el, n_qp) from ``x``."""
        ue = x[: self.n_u][self.dofs_u]
        pe = x[self.n_u :][self.dofs_p]
        comps = np.einsum("icEq,iE->cEq", self.Bu, ue)
        for c, idx in enumerate(self.comp_index):
            if idx[0][0] == idx[0][1]:
                comps[c] += 1.0
        return comps, np.einsum("iEq,iE->Eq", self.Np, pe)

    @property
    def wall_slides(self) -> bool:
        """True when the wall nodes' angles are unknowns (tangentially free wall)."""
        return self.wall_kind == "sliding"

    def min_jacobian(self, x: np.ndarray) -> float:
        """Smallest J = det F over the quadrature points at ``x``."""
        return float(np.min(_det3(self.full_f(self.fields(x)[0]))))

    def full_f(self, comps: np.ndarray) -> np.ndarray:
        n = comps[0].size
        F = np.zeros((3, 3, n), dtype=comps.dtype)
        for c, idx in enumerate(self.comp_index):
            for i, j in idx:
                F[i, j] = comps[c].ravel()
        return F

    def hat(self, P: np.ndarray) -> np.ndarray:
        """Work-conjugate generalised stress of each active component (n_comp, n)."""
        return np.stack([sum(P[i, j] for i, j in idx) for idx in self.comp_index])

    def assemble(self, law: MaterialLaw, x: np.ndarray, state: MaterialState, target: Target):
        """Residual, tangent and the converged-state pieces at trial solution ``x``."""
        comps, p = self.fields(x)
        shape = comps.shape[1:]
        nc = comps.shape[0]
        F = self.full_f(comps)
        pr = p.ravel()
        P, J, S0, q_new, tau_v = stress(law, F, pr, state, target)
        Phat = self.hat(P).reshape((nc,) + shape)
        A = np.empty((nc, nc) + shape)
        dJ = np.empty((nc,) + shape)
        for d in range(nc):
            cc = comps.astype(complex)
            cc[d] += 1j * _CSTEP
            Pc, Jc, *_ = stress(law, self.full_f(cc), pr, state, target)
            A[:, d] = (self.hat(Pc).imag / _CSTEP).reshape((nc,) + shape)
            dJ[d] = (Jc.imag / _CSTEP).reshape(shape)
        Jr = J.reshape(shape)
        # dP/dp = J F^-T = dJ/dF, so the u-p coupling block is symmetric.
        dV = self.dV
        r_u = np.einsum("icEq,cEq,Eq->iE", self.Bu, Phat, dV)
        r_p = np.einsum("iEq,Eq,Eq->iE", self.Np, Jr - 1.0 - p / law.kappa_pa, dV)
        k_uu = np.einsum("icEq,cdEq,jdEq,Eq->ijE", self.Bu, A, self.Bu, dV, optimize=True)
        k_up = np.einsum("icEq,cEq,jEq,Eq->ijE", self.Bu, dJ, self.Np, dV, optimize=True)
        k_pp = -np.einsum("iEq,jEq,Eq->ijE", self.Np, self.Np, dV) / law.kappa_pa
        top = np.concatenate([k_uu, k_up], axis=1)
        bottom = np.concatenate([np.swapaxes(k_up, 0, 1), k_pp], axis=1)
        ke = np.concatenate([top, bottom], axis=0)
        n = self.n_u + self.n_p
        K = sp.coo_matrix((ke.ravel(), (self._rows, self._cols)), shape=(n, n)).tocsc()
        r = np.zeros(n)
        np.add.at(r, self.dofs_u.ravel(), r_u.ravel())
        np.add.at(r, self.n_u + self.dofs_p.ravel(), r_p.ravel())
        return r, K, (F, S0, q_new, tau_v, Jr)


@dataclass(frozen=True)
class StepOutcome:
    converged: bool
    iterations: int
    reason: str


def wall_angles(disc: Discretisation, x: np.ndarray, a_m: float, ar: float) -> np.ndarray:
    """Parametric angle of the node of every wall dof (rad), read from the wall positions
    in ``x`` on the spheroid (a, ar); a bonded wall keeps its reference angles."""
    th = disc.wall_angle.copy()
    if not disc.wall_slides:
        return th
    ir, iz = disc.slide_dofs
    X = disc.doflocs_u
    phi = np.arctan2(
        (X[0, ir] + x[ir]) / (a_m * ar ** (-1 / 3)), (X[1, iz] + x[iz]) / (a_m * ar ** (2 / 3))
    )
    th[disc.slide_pos[0]] = phi
    th[disc.slide_pos[1]] = phi
    return th


def _wall_tangents(disc: Discretisation, phi: np.ndarray, a_m: float, ar: float):
    """First and second derivatives of the spheroid point (r, z) in the parametric angle
    at the sliding nodes' angles ``phi``: ((dr, dz), (d2r, d2z))."""
    ea, ec = a_m * ar ** (-1 / 3), a_m * ar ** (2 / 3)
    return (ea * np.cos(phi), -ec * np.sin(phi)), (-ea * np.sin(phi), -ec * np.cos(phi))


def _slip_forces(disc: Discretisation, x: np.ndarray, r: np.ndarray, target):
    """Wall angles of the interior wall nodes, the spheroid's tangent there, and the
    generalised tangential forces ``r . dx/dpsi`` of the arc vertices' angles ``psi``."""
    ir, iz = disc.slide_dofs
    phi = wall_angles(disc, x, target.a_m, target.ar)[disc.slide_pos[0]]
    d1, d2 = _wall_tangents(disc, phi, target.a_m, target.ar)
    f_t = r[ir] * d1[0] + r[iz] * d1[1]  # per node: force . dS/dphi
    return phi, d1, d2, disc.slip_map.T @ f_t


def wall_tangential_ratio(disc: Discretisation, x: np.ndarray, r: np.ndarray, target) -> float:
    """Largest tangential force at the wall over the largest normal nodal force.

    ``r`` the internal nodal forces (the wall reaction). Tangential: the generalised force
    of each arc vertex's slide (its own node and half of each neighbouring midside node,
    the slip field of the sliding wall) over the length of the tangent ``|dS/dphi|``;
    normal: the nodal force across the spheroid. Zero for the sliding wall (to the Newton
    tolerance); the shear a prescribed tangential motion carries otherwise; NaN in 1D.
    """
    if disc.slide_dofs.shape[1] == 0:
        return float("nan")
    ir, iz = disc.slide_dofs
    phi, (dr, dz), _, q = _slip_forces(disc, x, r, target)
    norm = np.hypot(dr, dz)
    f_n = (r[ir] * dz - r[iz] * dr) / norm
    vertex = np.argmax(disc.slip_map, axis=0)  # the node of each vertex unknown
    big = np.max(np.abs(f_n))
    return float(np.max(np.abs(q / norm[vertex])) / big) if big > 0 else 0.0


def reduced_system(disc: Discretisation, x: np.ndarray, r: np.ndarray, K, target):
    """The Newton system in the unknowns of a sliding wall: the free dofs and the angle
    ``psi`` of each interior arc vertex (a midside node stays at the middle angle of its
    edge: sliding it freely lets it run to the quarter point, where the Q2 map
    degenerates, and the wall nodes cross).

    ``T`` maps their increments to increments of ``x`` (identity on the free dofs, the
    spheroid's tangent ``dS/dphi`` times ``slip_map`` on the wall nodes' dofs); the
    tangent is ``T^T K T`` plus the geometric term ``W^T diag(r . d2S/dphi2) W`` on the
    angles, the residual ``T^T r``: its angle rows are the tangential forces. Returns
    ``(T, K_red, r_red, phi)``, ``phi`` the interior wall nodes' angles.
    """
    free = disc.free_dofs
    nf = free.size
    ir, iz = disc.slide_dofs
    W = disc.slip_map
    phi, (dr, dz), (d2r, d2z), _ = _slip_forces(disc, x, r, target)
    nv = W.shape[1]
    node, vert = np.nonzero(W)
    w = W[node, vert]
    rows = np.r_[free, ir[node], iz[node]]
    cols = np.r_[np.arange(nf), nf + vert, nf + vert]
    vals = np.r_[np.ones(nf), dr[node] * w, dz[node] * w]
    T = sp.csc_matrix((vals, (rows, cols)), shape=(r.size, nf + nv))
    geo = W.T @ ((r[ir] * d2r + r[iz] * d2z)[:, None] * W)
    K_red = (T.T @ K @ T).tocsc() + sp.block_diag([sp.csc_matrix((nf, nf)), geo]).tocsc()
    return T, K_red, T.T @ r, phi


def _factorise(disc: Discretisation, x, r, K, target):
    """The Newton system on the unknowns: ``(lu, T, r_red, phi)``, its LU, the map ``T``
    and residual ``r_red`` of :func:`reduced_system` and the sliding nodes' angles
    ``phi``; ``T`` and ``phi`` None when bonded (the unknowns are the free dofs)."""
    if disc.wall_slides:
        T, K_red, r_red, phi = reduced_system(disc, x, r, K, target)
        return splu(K_red), T, r_red, phi
    free = disc.free_dofs
    return splu(K[free][:, free]), None, r[free], None


def newton_step(
    disc: Discretisation,
    law: MaterialLaw,
    x: np.ndarray,
    state: MaterialState,
    target: Target,
    *,
    max_iter: int = 20,
    u_tol: float = 1e-7,
    p_tol: float = 1e-6,
    max_backtracks: int = 4,
):
    """Newton iterations at the prescribed wall (already set in ``x``).

    A bonded wall's dofs are Dirichlet values; a sliding wall's nodes stay on the
    target spheroid and their parametric angles are unknowns too (tangentially
    traction-free), read from ``x`` at the start (see :func:`reduced_system`).
    Converged when the last increment is below ``u_tol * r0`` in displacement (a wall
    angle counts as the arc it moves, at most its change times the major semi-axis) and
    ``p_tol * mu`` in pressure: the tangent is exact, so convergence is quadratic and the
    error left after such an increment is of the order of its square. An increment that
    would invert an element (J <= 0 at a quadrature point) is halved, up to
    ``max_backtracks`` times, before it is taken.
    Returns ``(x, outcome, pieces, residual, tangent)``; ``pieces`` as in ``assemble``,
    ``tangent`` = (K, LU of the system on the unknowns, T or None) for
    :func:`volume_mode`.
    """
    free = disc.free_dofs
    is_u = free < disc.n_u
    nf = free.size
    semi_major = target.a_m * max(target.ar ** (2 / 3), target.ar ** (-1 / 3))
    pieces: tuple = ()
    r = np.zeros(0)
    tangent = None
    for it in range(1, max_iter + 1):
        r, K, pieces = disc.assemble(law, x, state, target)
        if not np.all(np.isfinite(r)) or np.min(pieces[4]) <= 0:
            why = "element inverted (J <= 0) or non-finite"
            return x, StepOutcome(False, it, why), pieces, r, tangent
        try:
            lu, T, r_red, phi = _factorise(disc, x, r, K, target)
        except RuntimeError as exc:
            return x, StepOutcome(False, it, f"singular tangent ({exc})"), pieces, r, tangent
        dx = lu.solve(-r_red)
        if not np.all(np.isfinite(dx)):
            return x, StepOutcome(False, it, "non-finite Newton increment"), pieces, r, tangent
        x_old = x
        for _ in range(max_backtracks + 1):  # shorten an increment that inverts an element
            x = x_old.copy()
            x[free] += dx[:nf]
            if T is not None:
                th = disc.wall_angle.copy()
                th[disc.slide_pos[0]] = th[disc.slide_pos[1]] = phi + disc.slip_map @ dx[nf:]
                x[disc.wall_dofs] = wall_motion(disc, target.a_m, target.ar, th)[0]
            if disc.min_jacobian(x) > 0:
                break
            dx = 0.5 * dx
        du = np.max(np.abs(dx[:nf][is_u]), initial=0.0)
        dp = np.max(np.abs(dx[:nf][~is_u]), initial=0.0)
        if T is not None:
            du = max(du, semi_major * np.max(np.abs(dx[nf:]), initial=0.0))
        if du < u_tol * disc.r0_m and dp < p_tol * law.mu_pa:
            r, K, pieces = disc.assemble(law, x, state, target)
            if np.min(pieces[4]) <= 0:
                return x, StepOutcome(False, it, "element inverted (J <= 0)"), pieces, r, tangent
            # The factorisation is one (tiny) increment old; the volume mode it gives is
            # accurate to that increment.
            return x, StepOutcome(True, it, ""), pieces, r, (K, lu, T)
    why = f"no convergence in {max_iter} Newton steps"
    return x, StepOutcome(False, max_iter, why), pieces, r, tangent


def volume_mode(disc: Discretisation, tangent, direction: np.ndarray) -> np.ndarray:
    """Linear response ``dx/da`` to a unit wall motion ``direction`` at fixed shape.

    ``direction`` moves the wall nodes at fixed parametric angle; a sliding wall's
    nodes also slide in response (``T`` of :func:`reduced_system`). The change of the
    tangent with ``a`` adds ``r . dS'/da = (tangential force) / a``, zero at equilibrium.
    """
    K, lu, T = tangent
    free = disc.free_dofs
    mode = np.zeros(disc.n_u + disc.n_p)
    mode[disc.wall_dofs] = direction
    load = K[:, disc.wall_dofs] @ direction
    if T is None:
        mode[free] = lu.solve(-load[free])
    else:
        mode += T @ lu.solve(-(T.T @ load))
    return mode


def viscous_wall_stress(disc: Discretisation, F: np.ndarray, tau_v: np.ndarray, mode, a_m):
    """Virtual power of the viscous stress in the volume mode over ``a^2`` (Pa)."""
    ue = mode[: disc.n_u][disc.dofs_u]
    dF = disc.full_f(np.einsum("icEq,iE->cEq", disc.Bu, ue))
    G = _mm(dF, _inv3(F, _det3(F)))
    power = np.einsum("ij...,ij...->...", tau_v, 0.5 * (G + np.swapaxes(G, 0, 1)))
    return float(np.sum(power.reshape(disc.dV.shape) * disc.dV)) / a_m**2


# ----------------------------------------------------------------------------- meshes


def sphere_1d(r0_m: float, outer_m: float, *, n_elements: int = 24) -> Discretisation:
    """P2-P1 line mesh of a thick sphere ``r0 <= R <= outer``, nodes log-spaced in R."""
    mesh = MeshLine(np.geomspace(r0_m, outer_m, n_elements + 1))
    bu = Basis(mesh, ElementLineP2(), intorder=5)
    bp = Basis(mesh, ElementLineP1(), quadrature=bu.quadrature)
    R = np.asarray(bu.global_coordinates())[0]
    Bu = np.stack(
        [np.stack([phi[0].grad[0], np.asarray(phi[0]) / R]) for phi in bu.basis]
    )  # (n_loc, 2, n_el, n_qp)
    Np = np.stack([np.asarray(phi[0]) for phi in bp.basis])
    wall = bu.get_dofs(lambda x: x[0] < r0_m * (1 + 1e-12)).all()
    if wall.size != 1:
        raise RuntimeError(f"expected one wall dof, found {wall.size}")
    return Discretisation(
        comp_index=[[(0, 0)], [(1, 1), (2, 2)]],
        Bu=Bu,
        Np=Np,
        dV=bu.dx * R**2,
        dofs_u=bu.element_dofs,
        dofs_p=bp.element_dofs,
        n_u=bu.N,
        n_p=bp.N,
        doflocs_u=bu.doflocs,
        comp_of_dof=np.zeros(bu.N, dtype=int),
        wall_dofs=wall,
        fixed_dofs=wall,
        wall_angle=np.zeros(1),
        r0_m=r0_m,
        description=f"1D P2-P1, {n_elements} elements, B/A = {outer_m / r0_m:.3g}",
    )


def _ray_length(theta: np.ndarray, radius_m: float, half_height_m: float) -> np.ndarray:
    """Distance from the centre to the rectangle r <= radius, z <= half_height along
    the ray at polar angle theta (from the z axis)."""
    with np.errstate(divide="ignore"):
        to_top = np.where(np.cos(theta) > 1e-15, half_height_m / np.cos(theta), np.inf)
        to_side = np.where(np.sin(theta) > 1e-15, radius_m / np.sin(theta), np.inf)
    return np.minimum(to_top, to_side)


def spheroid_point(a_m: float, ar: float, theta: np.ndarray) -> np.ndarray:
    """Point (r, z) at parametric angle theta (from the z axis) of the spheroid with the
    volume of a sphere of radius a and aspect ratio ar (axial / equatorial)."""
    return np.vstack([a_m * ar ** (-1 / 3) * np.sin(theta), a_m * ar ** (2 / 3) * np.cos(theta)])


def _ray_angles(q: float, radius_m: float, half_height_m: float, n_theta: int) -> np.ndarray:
    """Parametric angles of the mesh rays, one of them through the outer corner."""
    corner_dir = np.arctan2(radius_m, half_height_m)
    corner = np.arctan(np.tan(corner_dir) * q)  # parametric angle of the corner ray
    n_top = max(1, int(round(n_theta * corner / (np.pi / 2))))
    n_top = min(n_top, n_theta - 1)
    return np.r_[
        np.linspace(0, corner, n_top + 1), np.linspace(corner, np.pi / 2, n_theta - n_top + 1)[1:]
    ]


def _cylinder_mesh(r0_m, q, radius_m, half_height_m, n_radial, n_theta, th, grading):
    """The physical Q2 mesh and its parameter-space twin (s along rays, k across)."""
    param = MeshQuad1.init_tensor(np.linspace(0.0, 1.0, n_radial + 1), np.arange(n_theta + 1.0))
    m2 = MeshQuad2.from_mesh(param)
    s, k = m2.doflocs
    # Piecewise-linear angle in the integer parameter k keeps the corner ray exact.
    theta = np.interp(k, np.arange(n_theta + 1.0), th)
    wall_pt = spheroid_point(r0_m, q, theta)
    rho_wall = np.sqrt(np.sum(wall_pt**2, axis=0))
    direction = np.arctan2(wall_pt[0], wall_pt[1])
    length = _ray_length(direction, radius_m, half_height_m)
    rho = rho_wall * (length / rho_wall) ** (s**grading)
    mesh = MeshQuad2(np.vstack([rho * np.sin(direction), rho * np.cos(direction)]), m2.t)
    return mesh, m2


def _axisym_gradients(bu: Basis, Rq: np.ndarray) -> np.ndarray:
    """Per basis function: du_r/dr, du_r/dz, du_z/dr, du_z/dz and the hoop term u_r/r."""
    return np.stack(
        [
            np.stack(
                [
                    phi[0].grad[0, 0],
                    phi[0].grad[0, 1],
                    phi[0].grad[1, 0],
                    phi[0].grad[1, 1],
                    np.asarray(phi[0])[0] / Rq,
                ]
            )
            for phi in bu.basis
        ]
    )


def _cylinder_boundary_dofs(m2, elem, bu: Basis, n_theta: int):
    """Component of every dof, the wall dofs, the fixed (symmetry + wall) dofs, and k."""
    # Classify dofs in parameter space, where the boundaries are exact grid lines.
    pb = Basis(m2, elem, intorder=5)
    ps, pk = pb.doflocs
    comp = np.empty(bu.N, dtype=int)
    for c in range(2):
        comp[bu.nodal_dofs[c]] = c
        comp[bu.facet_dofs[c]] = c
        comp[bu.interior_dofs[c]] = c
    on_wall = ps < 1e-12
    on_axis = pk < 1e-12
    on_mid = pk > n_theta - 1e-12
    wall = np.flatnonzero(on_wall)
    fixed = np.unique(
        np.r_[wall, np.flatnonzero(on_axis & (comp == 0)), np.flatnonzero(on_mid & (comp == 1))]
    )
    n_wall_nodes = 2 * n_theta + 1  # Q2: vertices plus edge midpoints along the arc
    if wall.size != 2 * n_wall_nodes:
        raise RuntimeError(f"cavity wall has {wall.size} dofs, expected {2 * n_wall_nodes}")
    return comp, wall, fixed, pk


def _slip_map(n_theta: int) -> np.ndarray:
    """``slip_map`` of the interior wall nodes (k = 0.5, 1, ..., n_theta - 0.5) against the
    interior arc vertices (k = 1, ..., n_theta - 1); the pole and equator stay put."""
    W = np.zeros((2 * n_theta - 1, n_theta - 1))
    for j in range(2 * n_theta - 1):
        k = (j + 1) / 2
        if j % 2:  # a vertex
            W[j, int(k) - 1] = 1.0
        else:  # a midside node between vertices floor(k) and ceil(k)
            for v in (int(np.floor(k)), int(np.ceil(k))):
                if 1 <= v <= n_theta - 1:
                    W[j, v - 1] = 0.5
    return W


def cylinder_axisym(
    r0_m: float,
    radius_m: float,
    half_height_m: float,
    *,
    n_radial: int = 16,
    n_theta: int = 12,
    grading: float = 1.0,
    reference_ar: float = 1.0,
    wall: str = "sliding",
) -> Discretisation:
    """Q2-Q1 mesh of a quarter cylinder section with a centred cavity.

    Coordinates (r, z); the stress-free cavity is the spheroid of volume-equivalent
    radius r0 and aspect ratio ``reference_ar`` about the z axis (a sphere by default);
    the z axis and the mid-plane z = 0 are symmetry lines, the outer edges r = radius and
    z = half_height are traction-free. Nodes lie on rays from the centre through the
    wall nodes, log-spaced along each ray (``grading`` > 1 crowds them further towards
    the cavity); the ray through the outer corner is a mesh line so the corner stays
    sharp.

    ``wall``, how the wall nodes follow the prescribed spheroid:

    - ``"sliding"`` (default): free to slide along the spheroid, so the wall carries no
      tangential traction, as a gas loads it (only normally). The unknowns are the
      parametric angles of the arc's vertices; an edge's midside node stays at the
      middle angle (a free midside node runs to the quarter point, where the Q2 map
      degenerates). Material streams from the pole towards the equator as an elongated
      cavity grows (converged under refinement; docs/notes/mechanics.md).
    - ``"bonded"``: each wall node keeps its parametric angle (the condition before the
      tenth session); at constant AR the wall moves homothetically, and the wall
      carries the tangential traction that this prescribed slip needs.
    """
    if wall not in WALL_KINDS:
        raise ValueError(f"wall must be one of {WALL_KINDS}, got {wall!r}")
    wall_kind = wall
    q = float(reference_ar)
    if not q >= 1:
        raise ValueError(f"reference_ar must be >= 1, got {reference_ar}")
    if not (radius_m > r0_m * q ** (-1 / 3) and half_height_m > r0_m * q ** (2 / 3)):
        raise ValueError(
            f"the cavity (R0 = {m_to_mm(r0_m):.3g} mm, AR {q:.3g}) must fit inside the sample "
            f"(radius {m_to_mm(radius_m):.3g} mm, half-height {m_to_mm(half_height_m):.3g} mm)"
        )
    th = _ray_angles(q, radius_m, half_height_m, n_theta)
    mesh, m2 = _cylinder_mesh(r0_m, q, radius_m, half_height_m, n_radial, n_theta, th, grading)
    elem = ElementVector(ElementQuad2())
    bu = Basis(mesh, elem, intorder=5)
    bp = Basis(mesh, ElementQuad1(), quadrature=bu.quadrature)
    Rq = np.asarray(bu.global_coordinates())[0]
    Bu = _axisym_gradients(bu, Rq)
    Np = np.stack([np.asarray(phi[0]) for phi in bp.basis])
    comp, wall, fixed, pk = _cylinder_boundary_dofs(m2, elem, bu, n_theta)
    wall_theta = np.interp(pk[wall], np.arange(n_theta + 1.0), th)
    # Wall nodes strictly between the pole (k = 0) and the equator (k = n_theta): their
    # r dof paired with the z dof at the same k.
    inner = wall[(pk[wall] > 1e-12) & (pk[wall] < n_theta - 1e-12)]
    dof_r = inner[comp[inner] == 0]
    dof_r = dof_r[np.argsort(pk[dof_r], kind="stable")]
    dof_z = inner[comp[inner] == 1]
    dof_z = dof_z[np.argsort(pk[dof_z], kind="stable")]
    if dof_r.size != 2 * n_theta - 1 or not np.allclose(pk[dof_r], pk[dof_z]):
        raise RuntimeError("cavity wall nodes could not be paired into (r, z) dofs")
    return Discretisation(
        comp_index=[[(0, 0)], [(0, 1)], [(1, 0)], [(1, 1)], [(2, 2)]],
        Bu=Bu,
        Np=Np,
        dV=bu.dx * Rq,
        dofs_u=bu.element_dofs,
        dofs_p=bp.element_dofs,
        n_u=bu.N,
        n_p=bp.N,
        doflocs_u=bu.doflocs,
        comp_of_dof=comp,
        wall_dofs=wall,
        fixed_dofs=fixed,
        wall_angle=wall_theta,
        r0_m=r0_m,
        description=(
            f"axisymmetric Q2-Q1, {n_radial}x{n_theta} elements, {wall_kind} wall, "
            f"sample {m_to_mm(2 * radius_m):.3g} x {m_to_mm(2 * half_height_m):.3g} mm"
        ),
        dof_theta=np.interp(pk, np.arange(n_theta + 1.0), th),
        reference_ar=q,
        slide_dofs=np.vstack([dof_r, dof_z]),
        slip_map=_slip_map(n_theta),
        wall_kind=wall_kind,
    )


# ------------------------------------------------------------------------- histories


def predictor_field(
    disc: Discretisation, a_m: float, ar: float, angle: np.ndarray | None = None
) -> np.ndarray:
    """A volume-preserving guess of the displacement for wall state (a, ar).

    Each reference ray maps as ``r^3 = rho^3 + |x_w|^3 - |X_w|^3`` (the incompressible
    sphere, exact in 1D), ``X_w`` and ``x_w`` the reference and current wall points of
    the ray, in a direction that turns from ``x_w``'s to the ray's own as
    ``(|X_w|/rho)^3``, so a spheroidal wall does not drag the far field. Newton
    corrects the rest. ``angle``: the parametric angle of the ray's wall node on the
    current spheroid, per wall dof as in :func:`wall_motion` (a sliding wall; default
    the reference angles), interpolated between the rays.
    """
    X = disc.doflocs_u
    rho = np.sqrt(np.sum(X**2, axis=0))
    if X.shape[0] == 1:
        return np.cbrt(rho**3 + a_m**3 - disc.r0_m**3) - rho
    ref_len = np.sqrt(
        np.sum(spheroid_point(disc.r0_m, disc.reference_ar, disc.dof_theta) ** 2, axis=0)
    )
    th = disc.dof_theta
    if angle is not None:
        order = np.argsort(disc.wall_angle, kind="stable")
        th = np.interp(th, disc.wall_angle[order], angle[order])
    wall = spheroid_point(a_m, ar, th)
    wall_len = np.sqrt(np.sum(wall**2, axis=0))
    ray = X / rho
    blend = ray + (wall / wall_len - ray) * (ref_len / rho) ** 3
    blend /= np.sqrt(np.sum(blend**2, axis=0))
    r_cur = np.cbrt(rho**3 + wall_len**3 - ref_len**3)
    u = r_cur * blend - X
    return u[disc.comp_of_dof, np.arange(X.shape[1])]


def wall_motion(
    disc: Discretisation, a_m: float, ar: float, angle: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Prescribed displacement of the wall dofs and its derivative in ``a``.

    The wall is the spheroid of ``spheroid_point`` (prolate for ar > 1, about the z
    axis, volume of the sphere of radius ``a``); each wall dof's node sits at the
    parametric angle ``angle`` (per wall dof; default its reference angle, the bonded
    wall), and the derivative is taken at that angle.
    """
    if disc.doflocs_u.shape[0] == 1:
        return np.array([a_m - disc.r0_m]), np.array([1.0])
    th_ref = disc.wall_angle
    th = th_ref if angle is None else angle
    comp = disc.comp_of_dof[disc.wall_dofs]
    cols = np.arange(th.size)
    d = spheroid_point(1.0, ar, th)[comp, cols]
    ref = spheroid_point(disc.r0_m, disc.reference_ar, th_ref)[comp, cols]
    return a_m * d - ref, d


@dataclass(frozen=True)
class HistoryResult:
    ok: bool
    reason: str
    wall_stress_elastic_pa: np.ndarray
    wall_stress_viscous_pa: np.ndarray
    max_stretch_reached: float
    n_steps: int
    n_cutbacks: int
    newton_iterations: int
    # Largest tangential over normal nodal wall force over the output steps (NaN in 1D).
    wall_tangential_ratio: float = float("nan")
    # Smallest J = det F over the quadrature points of all converged steps.
    min_jacobian: float = float("nan")


def _trial_state(disc, x, state, target, ar_last, prev=None, tangent=None):
    """Newton's start for ``target``, with the symmetry dofs zero and the wall on the
    prescribed spheroid.

    Up to three guesses, tried in this order: the linear response of the last converged
    state to the wall's move (its ``tangent``, as in :func:`volume_mode`: the thin
    squashed layer at the wall moves with the wall, a sliding wall's nodes slide with
    it); for a sliding wall the secant along the load path through the last two
    converged states (``prev`` = (x, a, ar) of the one before the last); the previous
    solution moved by the predictor field. The first that inverts no element is taken,
    else the one whose smallest J is largest.
    """
    a_last = state.a_hist[-1]
    angle = wall_angles(disc, x, a_last, ar_last)
    guesses = []
    if tangent is not None:
        step = wall_motion(disc, target.a_m, target.ar, angle)[0] - x[disc.wall_dofs]
        linear = x + volume_mode(disc, tangent, step)
        # A sliding wall: back onto the spheroid at the angles the slide reached.
        guesses.append((linear, wall_angles(disc, linear, target.a_m, target.ar)))
    if disc.wall_slides and prev is not None and prev[1] != a_last:
        h = (target.a_m - a_last) / (a_last - prev[1])
        guesses.append((x + h * (x - prev[0]), angle + h * (angle - wall_angles(disc, *prev))))
    moved = x.copy()
    moved[: disc.n_u] += predictor_field(disc, target.a_m, target.ar, angle) - predictor_field(
        disc, a_last, ar_last, angle
    )
    guesses.append((moved, angle))
    best, best_j = guesses[0][0], -np.inf
    for trial, new in guesses:
        trial[disc.fixed_dofs] = 0.0
        trial[disc.wall_dofs] = wall_motion(disc, target.a_m, target.ar, new)[0]
        j = disc.min_jacobian(trial)
        if j > 0:
            return trial
        if j > best_j:
            best, best_j = trial, j
    return best


def wall_direction(disc: Discretisation, x: np.ndarray, target) -> np.ndarray:
    """``dx_wall/da`` at fixed shape and at the wall nodes' angles in ``x``."""
    return wall_motion(disc, target.a_m, target.ar, wall_angles(disc, x, target.a_m, target.ar))[1]


def _wall_stresses(disc, law, r, direction, tangent, F, tau_v, a_m) -> tuple[float, float]:
    """(elastic, viscous) wall stress (Pa) of a converged step: the total from the wall
    reaction, the viscous share from the volume mode."""
    total = float(r[disc.wall_dofs] @ direction) / a_m**2
    visc = 0.0
    if law.eta_pa_s > 0:
        mode = volume_mode(disc, tangent, direction)
        visc = viscous_wall_stress(disc, F, tau_v, mode, a_m)
    return total - visc, visc


# Sub-steps allowed in one output interval. A growth-law fit whose R0 came out ~1e-13 m
# (redteam5's defocus_640x360_5020) asked for 1e13 and the job died of a MemoryError; no
# history the solver can follow comes near this (stretch 250 in 5 frames is ~55 a step).
MAX_SUB_STEPS = 10_000


def solve_history(
    disc: Discretisation,
    law: MaterialLaw,
    time_s: np.ndarray,
    radius_m: np.ndarray,
    aspect_ratio: np.ndarray,
    velocity_m_s: np.ndarray,
    *,
    max_da_frac: float = 0.1,
    max_cutbacks: int = 6,
) -> HistoryResult:
    """March the prescribed cavity history with Newton, sub-stepping and cut-back.

    Each output interval is split so that the radius grows by at most ``max_da_frac``
    of itself per step (load stepping); a step whose Newton iterations fail is halved,
    up to ``max_cutbacks`` times. Intermediate states come from the cubic Hermite
    interpolant of (radius, velocity) and linear interpolation of the aspect ratio. On
    failure the arrays are NaN from the failed output step on, ``ok`` is False and
    ``max_stretch_reached`` is the last converged a / r0.
    """
    march = _HistoryMarch(disc, law, time_s, radius_m, aspect_ratio, velocity_m_s)
    for n in range(1, time_s.size):
        failure = march.output_step(n, max_da_frac=max_da_frac, max_cutbacks=max_cutbacks)
        if failure:
            return march.result(False, failure)
    march.viscous[0] = _initial_viscous(
        disc,
        law,
        float(time_s[0]),
        float(radius_m[0]),
        float(velocity_m_s[0]),
        float(aspect_ratio[0]),
        march.early,
    )
    return march.result(True, "")


class _HistoryMarch:
    """The state of :func:`solve_history` between converged steps, and its transitions.

    ``output_step`` marches one output interval in sub-steps; each sub-step is tried
    (``_try``), and either accepted (``_accept``: the new material state, and the wall
    stress when it ends an output interval) or halved.
    """

    def __init__(self, disc, law, time_s, radius_m, aspect_ratio, velocity_m_s) -> None:
        from scipy.interpolate import CubicHermiteSpline

        self.disc, self.law = disc, law
        self.time_s, self.radius_m, self.aspect_ratio = time_s, radius_m, aspect_ratio
        self.a_of_t = CubicHermiteSpline(time_s, radius_m, velocity_m_s)
        self.adot_of_t = self.a_of_t.derivative()
        self.elastic = np.full(time_s.size, np.nan)
        self.viscous = np.full(time_s.size, np.nan)
        self.elastic[0] = 0.0
        self.state = MaterialState.undeformed(disc.n_qp_total, float(time_s[0]), disc.r0_m)
        self.x = np.zeros(disc.n_u + disc.n_p)
        self.prev: tuple | None = None  # (x, a, ar) of the state before the last
        self.tangent = None  # newton_step's tangent of the last converged state
        self.stretch_max = 1.0
        self.n_steps = self.n_cuts = self.n_newton = 0
        self.early: list[tuple[float, np.ndarray]] = []  # first two converged (a, F)
        self.ar_last = float(aspect_ratio[0])
        self.tangential = float("nan") if disc.slide_dofs.shape[1] == 0 else 0.0
        self.min_j = 1.0

    def result(self, ok: bool, reason: str) -> HistoryResult:
        return HistoryResult(
            ok,
            reason,
            self.elastic,
            self.viscous,
            self.stretch_max,
            self.n_steps,
            self.n_cuts,
            self.n_newton,
            self.tangential,
            self.min_j,
        )

    def output_step(self, n: int, *, max_da_frac: float, max_cutbacks: int) -> str:
        """March to output time ``n``; "" or why the solver gave up."""
        t0, t1 = float(self.time_s[n - 1]), float(self.time_s[n])
        a0 = float(self.radius_m[n - 1])
        growth = abs(float(self.radius_m[n]) - a0) / (max_da_frac * a0)
        if not growth <= MAX_SUB_STEPS:  # also NaN: a history from (near) zero radius
            return (
                f"the radius goes from {a0:.4g} m to {float(self.radius_m[n]):.4g} m between "
                f"t = {t0:.6g} and {t1:.6g} s: more than {MAX_SUB_STEPS} sub-steps of "
                f"{max_da_frac:g} of the radius; last converged stretch {self.stretch_max:.4g}"
            )
        n_sub = max(1, int(np.ceil(growth)))
        pending = list(np.linspace(t0, t1, n_sub + 1)[:0:-1])  # latest first
        cuts_here = 0
        while pending:
            t_try = float(pending[-1])
            target, (x_new, outcome, pieces, r, tangent) = self._try(t_try)
            self.n_newton += outcome.iterations
            if not outcome.converged:
                if cuts_here >= max_cutbacks:
                    return (
                        f"solver failed at t = {t_try:.6g} s, stretch "
                        f"{target.a_m / self.disc.r0_m:.4g} after {max_cutbacks} step halvings: "
                        f"{outcome.reason}; last converged stretch {self.stretch_max:.4g}"
                    )
                cuts_here += 1
                self.n_cuts += 1
                pending.append(0.5 * (self.state.time_s + t_try))
                continue
            if len(pending) == 1:  # an output step: report its wall stress
                F, tau_v = pieces[0], pieces[3]
                direction = wall_direction(self.disc, x_new, target)
                self.elastic[n], self.viscous[n] = _wall_stresses(
                    self.disc, self.law, r, direction, tangent, F, tau_v, target.a_m
                )
                if self.disc.slide_dofs.shape[1]:
                    ratio = wall_tangential_ratio(self.disc, x_new, r, target)
                    self.tangential = max(self.tangential, ratio)
            self._accept(target, x_new, pieces)
            self.tangent = tangent
            pending.pop()
        return ""

    def _try(self, t_try: float):
        """Newton on the sub-step ending at ``t_try``: the target and
        :func:`newton_step`'s outcome."""
        ar_try = float(np.interp(t_try, self.time_s, self.aspect_ratio))
        target = Target(t_try, float(self.a_of_t(t_try)), float(self.adot_of_t(t_try)), ar_try)
        trial = _trial_state(
            self.disc, self.x, self.state, target, self.ar_last, self.prev, self.tangent
        )
        return target, newton_step(self.disc, self.law, trial, self.state, target)

    def _accept(self, target: Target, x_new: np.ndarray, pieces) -> None:
        """Make a converged sub-step the current state."""
        F, S0, q_new, _, J = pieces
        self.min_j = min(self.min_j, float(np.min(J)))
        if len(self.early) < 2:
            self.early.append((target.a_m, F))
        state = self.state
        self.state = MaterialState(
            S0, q_new, (state.f_hist + [F])[-2:], (state.a_hist + [target.a_m])[-2:], target.time_s
        )
        self.prev = (self.x, state.a_hist[-1], self.ar_last)
        self.x, self.ar_last = x_new, target.ar
        self.stretch_max = max(self.stretch_max, target.a_m / self.disc.r0_m)
        self.n_steps += 1


def _initial_viscous(disc, law, t0, a0, adot0, ar0, early) -> float:
    """Viscous wall stress at the reference state: dF/da by a forward BDF2 difference
    over the first two converged sub-steps, the volume mode from the reference tangent."""
    if law.eta_pa_s == 0 or len(early) < 2:
        return 0.0
    (a1, F1), (a2, F2) = early
    h1, h2 = a1 - a0, a2 - a1
    eye = np.eye(3)[:, :, None]
    G = (
        -(2 * h1 + h2) / (h1 * (h1 + h2)) * eye
        + (h1 + h2) / (h1 * h2) * F1
        - h1 / (h2 * (h1 + h2)) * F2
    )
    D = adot0 * 0.5 * (G + np.swapaxes(G, 0, 1))
    tau_v = 2.0 * law.eta_pa_s * (D - _tr(D) / 3.0 * eye)
    elastic_law = MaterialLaw(law.mu_pa, law.kappa_pa, 0.0, (0.0, 0.0), (1.0, 1.0))
    state0 = MaterialState.undeformed(disc.n_qp_total, t0, a0)
    x0 = np.zeros(disc.n_u + disc.n_p)
    target0 = Target(t0 + 1.0, a0, 0.0, ar0)
    r, K, _ = disc.assemble(elastic_law, x0, state0, target0)
    direction = wall_motion(disc, a0, ar0)[1]
    mode = volume_mode(disc, (K, *_factorise(disc, x0, r, K, target0)[:2]), direction)
    F0 = np.repeat(eye, disc.n_qp_total, axis=2)
    return viscous_wall_stress(disc, F0, tau_v, mode, a0)
