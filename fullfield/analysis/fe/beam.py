"""Finite-element model of a plane beam: assembly, elastic modes, shapes at any position.

The beam lies along ``x`` in ``[0, length]`` and bends in one plane; it is divided into
``n_elements`` equal two-node elements (see :mod:`analysis.fe.elements` for the element
matrices and the DOF convention). Global DOFs are ``(w_0, theta_0, w_1, theta_1, ...)``, two per
node, nodes numbered from ``x = 0``.

The elastic modes come from `analysis.fe.eigen` (a free-free beam's exact flexibility operator,
or shift-invert for a supported one). The Timoshenko element's frequencies converge as ``h^2``
(its shear strain is constant per element); Euler-Bernoulli's as ``h^4``.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Final

import numpy as np
import scipy.sparse as sp

import fullfield.analysis.fe.eigen as eigen
import fullfield.analysis.fe.elements as el
from fullfield.analysis.errors import ArgumentError

__all__ = ["DEFAULT_POISSON", "DEFAULT_SHEAR_COEFFICIENT", "DEFAULT_SUPPORTS", "DEFAULT_THEORY", "Beam", "Modes",
           "PointMass", "Spring", "parse_supports"]

_END_CONDITIONS = ("free", "pinned", "clamped")

# The defaults every description of a beam shares (`Beam` and `analysis.fe.BeamSpec`).
DEFAULT_THEORY: Final = "timoshenko"  # Final: typed as the literal, one of BeamSpec's theories
DEFAULT_POISSON = 0.3
DEFAULT_SHEAR_COEFFICIENT = 5.0 / 6.0
DEFAULT_SUPPORTS = "free-free"


def parse_supports(s: str) -> str:
    """The supports of a beam in their full ``"<left>-<right>"`` form, checked.

    Parameters
    ----------
    s : str
        ``"free-free"``, ``"pinned"``, ``"clamped"``, ``"free"``, or ``"<left>-<right>"`` with
        each end ``free``, ``pinned`` or ``clamped`` (``"clamped-free"``: a cantilever clamped
        at ``x = 0``).

    Returns
    -------
    str
        ``"<left>-<right>"``.

    Raises
    ------
    ArgumentError
        On anything else.
    """
    aliases = {"pinned": "pinned-pinned", "clamped": "clamped-clamped", "free": "free-free"}
    s = aliases.get(s, s)
    parts = s.split("-") if isinstance(s, str) else []
    if len(parts) != 2 or any(p not in _END_CONDITIONS for p in parts):
        raise ArgumentError(f"Beam: supports {s!r} unknown; use 'free-free', 'pinned', "
                            "'clamped' or '<left>-<right>' with ends free/pinned/clamped")
    return s


@dataclass(frozen=True)
class PointMass:
    """A rigid point mass (an accelerometer) attached at a position along the beam.

    Attributes
    ----------
    position : float
        Distance from the left end, m; anywhere in ``[0, length]``, not only at nodes.
    mass : float
        kg. It adds ``mass * N(x)^T N(x)`` to the element it lies in (translational inertia).
    """

    position: float
    mass: float


@dataclass(frozen=True)
class Spring:
    """A linear spring to ground at a position along the beam.

    Attributes
    ----------
    position : float
        Distance from the left end, m; anywhere for the translational stiffness, at a node for
        a rotational one.
    stiffness : float
        Translational stiffness, N/m (adds ``k N(x)^T N(x)``).
    rotational_stiffness : float
        Rotational stiffness, N m/rad, acting on the rotation DOF of the node at ``position``.
    """

    position: float
    stiffness: float = 0.0
    rotational_stiffness: float = 0.0


@dataclass(frozen=True, eq=False)
class Modes:
    """Elastic modes of a beam, mass-normalised (``shapes @ M @ shapes.T = I``).

    Attributes
    ----------
    eigenvalues : ndarray, shape (n,)
        ``omega^2``, (rad/s)^2, ascending.
    shapes : ndarray, shape (n, n_dof)
        Full DOF vectors ``(w_0, theta_0, w_1, ...)``, zero at constrained DOFs. The sign of each
        shape makes positive its first deflection from ``x = 0`` larger than a tenth of its
        largest.
    """

    eigenvalues: np.ndarray
    shapes: np.ndarray

    @property
    def frequencies(self) -> np.ndarray:
        """Natural frequencies, Hz, shape (n,)."""
        return np.sqrt(self.eigenvalues) / (2.0 * np.pi)

    @property
    def deflection(self) -> np.ndarray:
        """Transverse deflection at the nodes, shape (n, n_nodes)."""
        return self.shapes[:, 0::2]

    @property
    def rotation(self) -> np.ndarray:
        """Rotation at the nodes, rad per unit modal coordinate, shape (n, n_nodes)."""
        return self.shapes[:, 1::2]

    def __len__(self) -> int:
        return len(self.eigenvalues)


@dataclass(frozen=True, eq=False)
class Beam:
    """A straight beam of rectangular section on two-node beam elements.

    Parameters
    ----------
    length : float
        m.
    n_elements : int
        Number of equal elements.
    E, height, width, density : float or ndarray, shape (n_elements,)
        Young's modulus (Pa), section height in the bending plane (m), width (m), density
        (kg/m^3), per element or one value for all.
    theory : {"timoshenko", "euler"}
        Timoshenko with shear deformation and rotary inertia (default), or Euler-Bernoulli.
    poisson, shear_coefficient : float
        Poisson's ratio (``G = E / (2 (1 + nu))``) and shear coefficient, Timoshenko only.
    point_masses : sequence of PointMass
        Rigid point masses (accelerometers) attached along the beam; stored as a tuple.
    springs : sequence of Spring
        Linear springs to ground along the beam; stored as a tuple.
    supports : str
        ``"free-free"`` (default), or ``"<left>-<right>"`` with each end ``free``, ``pinned``
        (deflection held) or ``clamped`` (deflection and rotation held), e.g. ``"clamped-free"``
        for a cantilever clamped at ``x = 0``. ``"pinned"`` and ``"clamped"`` alone hold both
        ends.

    Raises
    ------
    ArgumentError
        On a non-positive or non-finite property, an array of the wrong shape, an attachment
        outside the beam, an unknown support or theory, or supports and springs that leave a
        mechanism other than the free-free rigid-body modes.
    """

    # The fields hold what __post_init__ stores: per-element arrays, tuples of attachments.
    length: float
    n_elements: int
    E: np.ndarray
    height: np.ndarray
    width: np.ndarray
    density: np.ndarray
    theory: str = DEFAULT_THEORY
    poisson: float = DEFAULT_POISSON
    shear_coefficient: float = DEFAULT_SHEAR_COEFFICIENT
    point_masses: tuple[PointMass, ...] = ()
    springs: tuple[Spring, ...] = ()
    supports: str = DEFAULT_SUPPORTS
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    if TYPE_CHECKING:
        # What the constructor accepts, for type checkers only (at run time the dataclass's
        # own __init__, with these fields in this order): a scalar per-element property, any
        # sequence of attachments.
        def __init__(self, length: float, n_elements: int, E: float | np.ndarray, height: float | np.ndarray,
                     width: float | np.ndarray, density: float | np.ndarray, theory: str = DEFAULT_THEORY,
                     poisson: float = DEFAULT_POISSON, shear_coefficient: float = DEFAULT_SHEAR_COEFFICIENT,
                     point_masses: Sequence[PointMass] = (), springs: Sequence[Spring] = (),
                     supports: str = DEFAULT_SUPPORTS) -> None: ...

    def __post_init__(self) -> None:
        if not (isinstance(self.n_elements, (int, np.integer)) and self.n_elements >= 1):
            raise ArgumentError(f"Beam: n_elements must be a positive integer, got {self.n_elements!r}")
        if not (np.isfinite(self.length) and self.length > 0):
            raise ArgumentError(f"Beam: length must be a positive number of metres, got {self.length!r}")
        if self.theory not in el.THEORIES:
            raise ArgumentError(f"Beam: theory {self.theory!r} unknown; use one of {el.THEORIES}")
        for name in ("E", "height", "width", "density"):
            object.__setattr__(self, name, self._per_element(name, getattr(self, name)))
        if self.theory == "timoshenko":
            if not (-1.0 < self.poisson < 0.5):
                raise ArgumentError(f"Beam: poisson must lie in (-1, 0.5), got {self.poisson!r}")
            if not self.shear_coefficient > 0:
                raise ArgumentError(
                    f"Beam: shear_coefficient must be positive, got {self.shear_coefficient!r}")
        object.__setattr__(self, "point_masses", tuple(self.point_masses))
        object.__setattr__(self, "springs", tuple(self.springs))
        for pm in self.point_masses:
            self._check_position(pm.position, "point mass")
            if not (np.isfinite(pm.mass) and pm.mass >= 0):
                raise ArgumentError(f"Beam: point mass at {pm.position} m has mass {pm.mass!r}; "
                                    "give a non-negative mass in kg")
        for s in self.springs:
            self._check_position(s.position, "spring")
            if not (s.stiffness >= 0 and s.rotational_stiffness >= 0):
                raise ArgumentError(f"Beam: spring at {s.position} m has a negative stiffness")
            if s.rotational_stiffness > 0 and self._node_at(s.position) is None:
                raise ArgumentError(
                    f"Beam: the rotational spring at {s.position} m is not at a node; place it at "
                    f"a multiple of the element length {self.length / self.n_elements} m")
        object.__setattr__(self, "supports", self._parse_supports(self.supports))
        self._check_mechanism()

    # ------------------------------------------------------------------ geometry
    @property
    def n_nodes(self) -> int:
        """Number of nodes, ``n_elements + 1``."""
        return self.n_elements + 1

    @property
    def n_dof(self) -> int:
        """Number of DOFs, ``2 n_nodes``."""
        return 2 * self.n_nodes

    @property
    def element_length(self) -> np.ndarray:
        """Element lengths, m, shape (n_elements,)."""
        return np.full(self.n_elements, self.length / self.n_elements)

    @property
    def node_positions(self) -> np.ndarray:
        """Node positions from the left end, m, shape (n_nodes,)."""
        return np.linspace(0.0, self.length, self.n_nodes)

    @property
    def element_dofs(self) -> np.ndarray:
        """Global DOF indices of each element, shape (n_elements, 4)."""
        return 2 * np.arange(self.n_elements)[:, None] + np.arange(4)[None, :]

    @property
    def constrained_dofs(self) -> np.ndarray:
        """DOFs held by the supports, ascending, shape (n_constrained,)."""
        left, right = self.supports.split("-")
        held = {"free": (), "pinned": (0,), "clamped": (0, 1)}
        dofs = [d for d in held[left]] + [2 * self.n_elements + d for d in held[right]]
        return np.array(sorted(dofs), dtype=int)

    @property
    def free_dofs(self) -> np.ndarray:
        """DOFs not held by the supports, ascending, shape (n_free,)."""
        return np.setdiff1d(np.arange(self.n_dof), self.constrained_dofs)

    @property
    def total_mass(self) -> float:
        """Mass of the beam and its point masses, kg."""
        area, _ = el.section_properties(self.height, self.width)
        return float(np.sum(self.density * area * self.element_length)
                     + sum(pm.mass for pm in self.point_masses))

    def with_parameters(self, **values) -> "Beam":
        """A copy with some properties changed (``E``, ``height``, ``width``, ``density``, ...).

        Parameters
        ----------
        **values
            Any constructor argument; per-element properties as a scalar or shape
            (n_elements,).

        Returns
        -------
        Beam
        """
        args = {name: getattr(self, name) for name in (
            "length", "n_elements", "E", "height", "width", "density", "theory", "poisson",
            "shear_coefficient", "point_masses", "springs", "supports")}
        unknown = set(values) - set(args)
        if unknown:
            raise ArgumentError(f"Beam.with_parameters: unknown properties {sorted(unknown)}; "
                                f"valid: {sorted(args)}")
        args.update(values)
        return Beam(**args)

    # ------------------------------------------------------------------ matrices
    def element_matrices(self, E=None, height=None) -> tuple[np.ndarray, np.ndarray]:
        """Stiffness and mass of every element, attachments included.

        The point masses and springs are folded into the element they lie in (through the
        element's deflection shape functions), so that the global matrices are the plain sums of
        these blocks. ``E`` and ``height`` may be given (real or complex, for the complex step)
        to evaluate the matrices at other values than the beam's.

        Parameters
        ----------
        E, height : ndarray, shape (n_elements,), optional
            Pa, m; the beam's own when omitted.

        Returns
        -------
        k, m : ndarray, shape (n_elements, 4, 4)
        """
        E = self.E if E is None else E
        height = self.height if height is None else height
        k, m = el.element_matrices(E, height, self.width, self.density, self.element_length,
                                   self.theory, self.poisson, self.shear_coefficient)
        if self.point_masses or self.springs:
            ka, ma = self.attachment_matrices(height)
            k, m = k + ka, m + ma
        return k, m

    def attachment_matrices(self, height=None) -> tuple[np.ndarray, np.ndarray]:
        """Element blocks of the point masses and translational springs alone.

        Parameters
        ----------
        height : ndarray, shape (n_elements,), optional
            Heights for the (Timoshenko) shape functions, real or complex; the beam's own when
            omitted.

        Returns
        -------
        k, m : ndarray, shape (n_elements, 4, 4)
            Zero for elements without attachments.
        """
        height = self.height if height is None else height
        L = self.element_length
        phi = el.shear_parameter(height, L, self.theory, self.poisson, self.shear_coefficient)
        dtype = np.result_type(phi, float)
        k = np.zeros((self.n_elements, 4, 4), dtype=dtype)
        m = np.zeros((self.n_elements, 4, 4), dtype=dtype)
        for pm in self.point_masses:
            e, n = self._local_functions(np.array([pm.position]), phi)
            m[e[0]] += pm.mass * np.outer(n[0], n[0])
        for s in self.springs:
            if s.stiffness > 0:
                e, n = self._local_functions(np.array([s.position]), phi)
                k[e[0]] += s.stiffness * np.outer(n[0], n[0])
        return k, m

    def deformation_coefficients(self, E=None, height=None) -> tuple[np.ndarray, np.ndarray]:
        """Stiffness ``(a, b)`` of each element's two deformation modes (beam part only).

        See :func:`analysis.fe.elements.deformation_coefficients`.

        Parameters
        ----------
        E, height : ndarray, shape (n_elements,), optional
            Real or complex; the beam's own when omitted.

        Returns
        -------
        a, b : ndarray, shape (n_elements,)
        """
        E = self.E if E is None else E
        height = self.height if height is None else height
        _, inertia = el.section_properties(height, self.width)
        phi = el.shear_parameter(height, self.element_length, self.theory, self.poisson,
                                 self.shear_coefficient)
        return el.deformation_coefficients(E, inertia, self.element_length, phi)

    def stiffness_matrix(self) -> sp.csr_matrix:
        """Global stiffness on the free DOFs, N/m etc.

        Returns
        -------
        scipy.sparse.csr_matrix, shape (n_free, n_free)
        """
        return self._free(self._assembled()[0])

    def mass_matrix(self) -> sp.csr_matrix:
        """Global consistent mass on the free DOFs, kg etc.

        Returns
        -------
        scipy.sparse.csr_matrix, shape (n_free, n_free)
        """
        return self._free(self._assembled()[1])

    def full_matrices(self) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """Global stiffness and mass on all DOFs (supports not applied).

        Returns
        -------
        stiffness, mass : scipy.sparse.csr_matrix, shape (n_dof, n_dof)
        """
        return self._assembled()

    def assemble(self, blocks: np.ndarray) -> sp.csr_matrix:
        """Sum element blocks into a global sparse matrix.

        Parameters
        ----------
        blocks : ndarray, shape (n_elements, 4, 4)
            One block per element in its DOF order ``(w_a, theta_a, w_b, theta_b)`` (e.g. the
            ``k`` or ``m`` of :meth:`element_matrices`); overlapping entries at shared nodes add.

        Returns
        -------
        scipy.sparse.csr_matrix, shape (n_dof, n_dof)
        """
        dofs = self.element_dofs
        rows = np.broadcast_to(dofs[:, :, None], blocks.shape).ravel()
        cols = np.broadcast_to(dofs[:, None, :], blocks.shape).ravel()
        return sp.coo_matrix((blocks.ravel(), (rows, cols)), shape=(self.n_dof, self.n_dof)).tocsr()

    # ------------------------------------------------------------------ modes
    def modes(self, n: int) -> Modes:
        """The ``n`` lowest elastic modes, mass-normalised.

        Parameters
        ----------
        n : int
            Number of modes, ``1 <= n < n_dof - 2``.

        Returns
        -------
        Modes
        """
        n_max = len(self.free_dofs) - (2 if self._is_free_free else 0) - 1
        if not (isinstance(n, (int, np.integer)) and 1 <= n <= n_max):
            raise ArgumentError(f"Beam.modes: n = {n!r} modes asked of a model with room for at "
                                f"most {n_max}; refine the mesh or ask fewer")
        key = ("modes", int(n))
        if key not in self._cache:
            if self._is_free_free:
                lam, shapes = eigen.free_free_modes(self, int(n))
            else:
                lam, shapes = eigen.supported_modes(self, int(n))
            # Deterministic sign, the same on any mesh: the first deflection (from x = 0) that
            # exceeds a tenth of the shape's largest is positive.
            w = shapes[:, 0::2]
            big = np.abs(w) > 0.1 * np.abs(w).max(axis=1, keepdims=True)
            sign = np.sign(w[np.arange(len(w)), np.argmax(big, axis=1)])
            shapes = shapes * np.where(sign == 0, 1.0, sign)[:, None]
            self._cache[key] = Modes(eigenvalues=lam, shapes=shapes)
        return self._cache[key]

    def rigid_body_modes(self) -> np.ndarray:
        """Mass-orthonormal rigid-body modes (translation, rotation) of a free-free beam.

        Returns
        -------
        ndarray, shape (n_dof, 2)
        """
        if "rigid" not in self._cache:
            self._cache["rigid"] = eigen.rigid_body_modes(self)
        return self._cache["rigid"]

    def flexibility(self, loads: np.ndarray) -> np.ndarray:
        """Apply the free-free flexibility operator on the elastic subspace (`eigen.flexibility`).

        Parameters
        ----------
        loads : ndarray, shape (n_dof,) or (n_dof, k)
            Nodal forces (N) and moments (N m).

        Returns
        -------
        ndarray, same shape as ``loads``
            Deflections (m) and rotations (rad).

        Raises
        ------
        ArgumentError
            On a supported or spring-mounted beam (it has no such operator).
        """
        if not self._is_free_free:
            raise ArgumentError("Beam.flexibility: only a free-free beam without springs has "
                                f"this operator; this one has supports {self.supports!r} and "
                                f"{len(self.springs)} springs")
        r = self.rigid_body_modes()
        mr = self._cache.setdefault("mr", self._assembled()[1] @ r)
        return eigen.flexibility(self, loads, r, mr)

    # ------------------------------------------------------------------ shapes anywhere
    def interpolation(self, x: np.ndarray) -> sp.csr_matrix:
        """Sparse matrix mapping a DOF vector to deflections at positions ``x``.

        Parameters
        ----------
        x : array_like, shape (n_x,)
            Positions from the left end, m, within ``[0, length]``.

        Returns
        -------
        scipy.sparse.csr_matrix, shape (n_x, n_dof)
        """
        x = np.atleast_1d(np.asarray(x, dtype=float))
        phi = el.shear_parameter(self.height, self.element_length, self.theory, self.poisson,
                                 self.shear_coefficient)
        e, n = self._local_functions(x, phi)
        rows = np.repeat(np.arange(len(x)), 4)
        cols = self.element_dofs[e].ravel()
        return sp.csr_matrix((n.ravel(), (rows, cols)), shape=(len(x), self.n_dof))

    def shape_functions_at(self, x: np.ndarray, height=None) -> tuple[np.ndarray, np.ndarray]:
        """Element and deflection shape functions at positions ``x``.

        Parameters
        ----------
        x : array_like, shape (n_x,)
            m, within ``[0, length]``.
        height : ndarray, shape (n_elements,), optional
            Heights to evaluate the (Timoshenko) functions at, real or complex; the beam's own
            by default.

        Returns
        -------
        elements : ndarray of int, shape (n_x,)
            Element each position lies in (the left one at an inner node).
        functions : ndarray, shape (n_x, 4)
            ``w(x) = functions @ shape[element_dofs[elements]]``.
        """
        height = self.height if height is None else height
        phi = el.shear_parameter(height, self.element_length, self.theory, self.poisson,
                                 self.shear_coefficient)
        return self._local_functions(np.atleast_1d(np.asarray(x, dtype=float)), phi)

    def deflection_at(self, modes: Modes | np.ndarray, x: np.ndarray) -> np.ndarray:
        """Transverse deflection of shapes at any positions, by the element shape functions.

        Parameters
        ----------
        modes : Modes or ndarray, shape (n, n_dof)
            Shapes as full DOF vectors ``(w_0, theta_0, w_1, ...)``: a :class:`Modes`, or an
            array (one vector of shape (n_dof,) is taken as n = 1).
        x : array_like, shape (n_x,)
            Positions from the left end, m; need not be nodes.

        Returns
        -------
        ndarray, shape (n, n_x)
        """
        shapes = modes.shapes if isinstance(modes, Modes) else np.atleast_2d(modes)
        if shapes.shape[1] != self.n_dof:
            raise ArgumentError(f"Beam.deflection_at: shapes have {shapes.shape[1]} DOFs, the "
                                f"beam has {self.n_dof}")
        return (self.interpolation(x) @ shapes.T).T

    # ------------------------------------------------------------------ internals
    def _per_element(self, name: str, value) -> np.ndarray:
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0:
            arr = np.full(self.n_elements, float(arr))
        if arr.shape != (self.n_elements,):
            raise ArgumentError(f"Beam: {name} must be a scalar or have shape ({self.n_elements},), "
                                f"got shape {arr.shape}")
        bad = ~(np.isfinite(arr) & (arr > 0))
        if bad.any():
            i = int(np.argmax(bad))
            raise ArgumentError(f"Beam: {name} of element {i} is {arr[i]!r}; every element needs "
                                "a positive finite value")
        arr = arr.copy()
        arr.setflags(write=False)
        return arr

    def _check_position(self, x: float, what: str) -> None:
        if not (np.isfinite(x) and -1e-12 * self.length <= x <= self.length * (1 + 1e-12)):
            raise ArgumentError(f"Beam: {what} at {x!r} m lies outside the beam [0, {self.length}] m")

    def _node_at(self, x: float) -> int | None:
        i = int(round(x / self.length * self.n_elements))
        return i if abs(i * self.length / self.n_elements - x) <= 1e-9 * self.length else None

    def _local_functions(self, x: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Element index and deflection shape functions at positions x (shape (n,), (n, 4))."""
        tol = 1e-12 * self.length
        if np.any(~np.isfinite(x)) or np.any(x < -tol) or np.any(x > self.length + tol):
            bad = x[~(np.isfinite(x) & (x >= -tol) & (x <= self.length + tol))]
            raise ArgumentError(f"Beam: positions {bad[:5]} m lie outside the beam "
                                f"[0, {self.length}] m")
        le = self.length / self.n_elements
        e = np.clip(np.floor(x / le).astype(int), 0, self.n_elements - 1)
        xi = np.clip(x / le - e, 0.0, 1.0)
        return e, el.deflection_functions(xi, np.full(len(x), le), phi[e])

    def _parse_supports(self, s: str) -> str:
        return parse_supports(s)

    @property
    def _is_free_free(self) -> bool:
        return self.supports == "free-free" and not self.springs

    def _check_mechanism(self) -> None:
        """Refuse supports and springs that leave a rigid-body mode other than free-free's two."""
        if self._is_free_free:
            return
        rows = []
        for d in self.constrained_dofs:
            node, kind = divmod(int(d), 2)
            x = node * self.length / self.n_elements
            rows.append([1.0, x] if kind == 0 else [0.0, 1.0])
        for s in self.springs:
            if s.stiffness > 0:
                rows.append([1.0, s.position])
            if s.rotational_stiffness > 0:
                rows.append([0.0, 1.0])
        if np.linalg.matrix_rank(np.array(rows).reshape(-1, 2), tol=1e-9 * self.length) < 2:
            raise ArgumentError(f"Beam: supports {self.supports!r} with {len(self.springs)} "
                                "springs leave a rigid-body mechanism; hold the beam fully, or "
                                "use 'free-free' without springs")

    def _assembled(self) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        if "km" not in self._cache:
            k, m = self.element_matrices()
            kg, mg = self.assemble(k), self.assemble(m)
            for s in self.springs:
                if s.rotational_stiffness > 0:
                    node = self._node_at(s.position)
                    assert node is not None  # a rotational spring sits at a node: checked on construction
                    d = 2 * node + 1
                    kg = kg + sp.csr_matrix(([s.rotational_stiffness], ([d], [d])),
                                            shape=kg.shape)
            self._cache["km"] = (kg, mg)
        return self._cache["km"]

    def _free(self, a: sp.csr_matrix) -> sp.csr_matrix:
        f = self.free_dofs
        return a[f][:, f].tocsr()
