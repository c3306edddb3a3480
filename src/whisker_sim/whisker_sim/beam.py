"""Discretisation of a tapered elastic whisker into a chain of rigid segments (no MuJoCo).

The whisker is a circular cone frustum of length ``L`` whose radius falls linearly from
``base_radius`` to ``tip_radius``. It is cut into ``N`` elements of length ``h = L / N``; one
2-DoF rotational spring (two orthogonal hinges) sits at the *centre* of each element,
``x_j = (j + 1/2) h``, with stiffness ``k_j = E I(x_j) / h`` and ``I = pi r^4 / 4``. A bending
moment ``M`` over the element then turns it by ``M h / (E I)``, the element's own compliance,
so the chain's tip compliance is the midpoint rule of the Euler-Bernoulli integral
``int_0^L (L - x)^2 / (E I(x)) dx`` (second order in ``h``: 0.6 % at N = 10 for the G1 taper,
where placing the springs at the element ends would be first order, 1.8 %).

The rigid bodies between the springs are ``[0, x_0]`` (the base stub, moved by the follicle),
``[x_j, x_{j+1}]`` and the tip half element ``[x_{N-1}, L]``; their mass, centre of mass and
inertia are integrated exactly from the density over the frustum.

The follicle is a further 2-DoF rotational spring at ``x = 0`` (the compliant, rubber-filled
follicle case that lets the magnet at the base turn); its angle is what the Hall sensor reads.

Damping is stiffness proportional, ``c_j = beta k_j`` (follicle included), so the damping
matrix is ``beta K`` and the chain has classical modes with damping ratios
``zeta_n = beta omega_n / 2``. ``beta = 2 zeta / omega_1`` gives the configured ratio to the
first bending mode and more to the higher ones. With MuJoCo's ``discrete`` integrator (the
default) joint stiffness is implicit: the step itself damps like ``h K`` (``integrator_beta``),
so the joints get ``beta - h`` and ``beta`` is at least ``h``. With an explicit-stiffness
integrator (``implicitfast``) a chain is stable only for ``beta >= dt / 2`` (a stiff mode's
update factor is ``1 - dt / beta``); ``beta`` is raised to ``min_beta_timesteps * dt`` when
the configured ratio would give less.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(6)
UNIFORM_CANTILEVER_BETA1 = 1.8751040687119611  # first root of cos(b) cosh(b) = -1


@dataclass(frozen=True)
class BeamSpec:
    """Material and geometry of one whisker; ``follicle_stiffness`` None means a rigid follicle."""

    length: float
    base_radius: float
    tip_radius: float
    youngs_modulus: float
    density: float
    damping_ratio: float
    follicle_stiffness: float | None

    def radius(self, x: np.ndarray | float) -> np.ndarray | float:
        """Radius at distance ``x`` from the base (linear taper)."""
        radius: np.ndarray | float = (
            self.base_radius + (self.tip_radius - self.base_radius) * np.asarray(x) / self.length
        )
        return radius

    def second_moment(self, x: np.ndarray | float) -> np.ndarray | float:
        """Area moment of inertia ``pi r^4 / 4`` at ``x``."""
        return math.pi * self.radius(x) ** 4 / 4.0


@dataclass(frozen=True)
class Body:
    """One rigid piece of the chain, spanning ``[start, end]`` along the whisker axis."""

    start: float
    end: float
    mass: float
    com: float  # centre of mass, distance from the base
    inertia_perp: float  # about an axis through the COM perpendicular to the shaft
    inertia_axial: float
    mean_radius: float


@dataclass(frozen=True)
class Chain:
    """The discretised whisker: spring positions and stiffnesses, bodies, damping factor."""

    spec: BeamSpec
    segments: int
    joint_positions: np.ndarray  # (N,) beam spring positions x_j
    joint_stiffness: np.ndarray  # (N,) k_j [N m/rad]
    bodies: tuple[Body, ...]  # stub [0, x_0] then the N moving segments

    @property
    def element_length(self) -> float:
        return self.spec.length / self.segments


def discretise(spec: BeamSpec, segments: int) -> Chain:
    """Cut ``spec`` into ``segments`` elements (springs at element centres, see module doc)."""
    if segments < 2:
        raise ValueError(f'segments must be >= 2, got {segments}')
    h = spec.length / segments
    joints = (np.arange(segments) + 0.5) * h
    stiffness = np.asarray(spec.youngs_modulus * spec.second_moment(joints) / h)  # an array: joints is one
    edges = np.concatenate(([0.0], joints, [spec.length]))
    bodies = tuple(_frustum_body(spec, a, b) for a, b in zip(edges[:-1], edges[1:]))
    return Chain(spec=spec, segments=segments, joint_positions=joints, joint_stiffness=stiffness, bodies=bodies)


def _frustum_body(spec: BeamSpec, a: float, b: float) -> Body:
    x = a + (b - a) * (_GAUSS_X + 1.0) / 2.0
    w = _GAUSS_W * (b - a) / 2.0
    r = spec.radius(x)
    lin = spec.density * math.pi * r**2  # mass per unit length
    mass = float(w @ lin)
    com = float(w @ (lin * x)) / mass
    inertia_perp = float(w @ (lin * ((x - com) ** 2 + r**2 / 4.0)))
    inertia_axial = float(w @ (lin * r**2 / 2.0))
    return Body(
        start=float(a),
        end=float(b),
        mass=mass,
        com=com,
        inertia_perp=inertia_perp,
        inertia_axial=inertia_axial,
        mean_radius=float(spec.radius((a + b) / 2.0)),
    )


def planar_matrices(chain: Chain) -> tuple[np.ndarray, np.ndarray]:
    """Mass and stiffness matrices of the chain's bending in one plane, linearised at rest.

    Coordinates: the follicle angle (unless the follicle is rigid) then the N spring angles.
    ``M_ik = sum_{b >= max(i,k)} m_b (c_b - p_i)(c_b - p_k) + J_b`` for bodies b moved by both.
    """
    bodies = list(chain.bodies)
    positions = list(chain.joint_positions)
    stiffness = list(chain.joint_stiffness)
    if chain.spec.follicle_stiffness is None:
        bodies = bodies[1:]  # the stub is fixed to the rigid follicle
    else:
        positions = [0.0] + positions
        stiffness = [chain.spec.follicle_stiffness] + stiffness
    n = len(positions)
    mass = np.array([b.mass for b in bodies])
    com = np.array([b.com for b in bodies])
    inertia = np.array([b.inertia_perp for b in bodies])
    p = np.array(positions)
    lever = com[None, :] - p[:, None]  # (joint, body)
    moved = np.arange(n)[None, :] >= np.arange(n)[:, None]  # body b moved by joint i iff b >= i
    lever = np.where(moved, lever, 0.0)
    m_mat = (lever * mass) @ lever.T
    idx = np.arange(n)
    inertia_below = np.cumsum(inertia[::-1])[::-1]  # sum of J_b over b >= i
    m_mat += inertia_below[np.maximum.outer(idx, idx)]
    return m_mat, np.diag(stiffness)


def natural_frequencies(chain: Chain) -> np.ndarray:
    """Angular natural frequencies [rad/s] of planar bending of the discrete chain, ascending."""
    m_mat, k_mat = planar_matrices(chain)
    chol = np.linalg.cholesky(m_mat)
    inv = np.linalg.inv(chol)
    return np.sqrt(np.linalg.eigvalsh(inv @ k_mat @ inv.T))


def damping_beta(chain: Chain, *, timestep: float, min_beta_timesteps: float) -> float:
    """Stiffness-proportional damping factor: ``max(2 zeta / omega_1, min_beta_timesteps * dt)``."""
    omega1 = float(natural_frequencies(chain)[0])
    return max(2.0 * chain.spec.damping_ratio / omega1, min_beta_timesteps * timestep)


def integrator_beta(integrator: str, timestep: float) -> float:
    """Stiffness-proportional damping factor the integrator itself adds [s].

    MuJoCo's ``discrete`` integrator takes joint stiffness implicitly: the velocity update solves
    ``(M + h D + h^2 K) v' = M v + h (f - K q)``, i.e. the step damps like an extra ``h K``, so a
    mode of frequency ``omega`` gets ``h omega / 2`` of numerical damping ratio (first order in
    ``h omega``). The explicit-stiffness integrators add none.
    """
    return float(timestep) if integrator == 'discrete' else 0.0


def tip_compliance_integral(spec: BeamSpec, *, samples: int = 20001) -> float:
    """Euler-Bernoulli cantilever tip compliance ``int_0^L (L-x)^2 / (E I(x)) dx`` [m/N].

    The clamped-beam reference (no follicle); Simpson's rule on a fine grid.
    """
    if samples % 2 == 0:
        samples += 1
    x = np.linspace(0.0, spec.length, samples)
    f = (spec.length - x) ** 2 / (spec.youngs_modulus * spec.second_moment(x))
    h = x[1] - x[0]
    return float(h / 3.0 * (f[0] + f[-1] + 4.0 * f[1:-1:2].sum() + 2.0 * f[2:-1:2].sum()))


def uniform_cantilever_frequency(spec: BeamSpec) -> float:
    """First natural frequency [Hz] of a uniform clamped-free beam of ``spec``'s base radius.

    ``f_1 = (1.875^2 / 2 pi) sqrt(E I / (rho A L^4))``.
    """
    r = spec.base_radius
    area = math.pi * r**2
    second = math.pi * r**4 / 4.0
    return (UNIFORM_CANTILEVER_BETA1**2 / (2.0 * math.pi)) * math.sqrt(
        spec.youngs_modulus * second / (spec.density * area * spec.length**4)
    )
