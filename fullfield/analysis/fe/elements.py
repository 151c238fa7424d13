"""Two-node plane beam elements: Euler-Bernoulli and Timoshenko, consistent mass.

Each node carries a transverse deflection ``w`` (m) and a rotation ``theta`` (rad, positive
counter-clockwise, ``theta = dw/dx`` for Euler-Bernoulli, the section rotation ``psi`` for
Timoshenko). The element DOFs are ordered ``(w_a, theta_a, w_b, theta_b)``.

All functions are vectorised over elements and accept complex inputs, so that the exact
derivative of an element matrix with respect to a section parameter is obtained by the complex
step (``imag(f(p + i h)) / h`` with ``h = 1e-30``), which has no subtraction error.

The Timoshenko element is the exact-interpolation ("interdependent") element of Friedman and
Kosmatka (1993) with the shear parameter ``Phi = 12 E I / (kappa G A L^2)``; at ``Phi = 0`` it is
the Hermite-cubic Euler-Bernoulli element.
"""
from __future__ import annotations

import numpy as np

__all__ = ["THEORIES", "deflection_functions", "deformation_coefficients", "deformation_operator", "deformations",
           "element_matrices", "mass", "rotation_functions", "section_properties", "shear_parameter", "stiffness"]

THEORIES = ("euler", "timoshenko")


def section_properties(height: np.ndarray, width: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Area and second moment of a rectangular section.

    Parameters
    ----------
    height, width : ndarray, shape (n_elements,)
        Section height (in the bending plane) and width, m.

    Returns
    -------
    area : ndarray, shape (n_elements,)
        ``A = b h``, m^2.
    inertia : ndarray, shape (n_elements,)
        ``I = b h^3 / 12``, m^4.
    """
    return width * height, width * height**3 / 12.0


def shear_parameter(
    height: np.ndarray, length: np.ndarray, theory: str, poisson: float, shear_coefficient: float
) -> np.ndarray:
    """Timoshenko shear parameter ``Phi = 12 E I / (kappa G A L^2)`` of each element.

    With ``G = E / (2 (1 + nu))`` and ``I / A = h^2 / 12`` it depends on the height only:
    ``Phi = 2 (1 + nu) h^2 / (kappa L^2)``. Zero for Euler-Bernoulli.

    Parameters
    ----------
    height, length : ndarray, shape (n_elements,)
        Section height and element length, m.
    theory : {"euler", "timoshenko"}
        Beam theory; ``"euler"`` gives zero (no shear deformation).
    poisson, shear_coefficient : float
        Poisson's ratio and the shear coefficient kappa.

    Returns
    -------
    ndarray, shape (n_elements,)
    """
    if theory == "euler":
        return np.zeros_like(height * length)
    return 2.0 * (1.0 + poisson) * height**2 / (shear_coefficient * length**2)


def stiffness(E, inertia, length, phi) -> np.ndarray:
    """Element stiffness matrices.

    Parameters
    ----------
    E, inertia, length, phi : ndarray, shape (n_elements,)
        Young's modulus (Pa), second moment (m^4), length (m), shear parameter (-).

    Returns
    -------
    ndarray, shape (n_elements, 4, 4)
        N/m, N, N m in the DOF order (w_a, theta_a, w_b, theta_b).
    """
    L = length
    c = E * inertia / ((1.0 + phi) * L**3)
    k = np.empty(np.shape(L) + (4, 4), dtype=np.result_type(c, phi, L))
    k[:, 0, 0] = 12.0
    k[:, 0, 1] = 6.0 * L
    k[:, 0, 2] = -12.0
    k[:, 0, 3] = 6.0 * L
    k[:, 1, 1] = (4.0 + phi) * L**2
    k[:, 1, 2] = -6.0 * L
    k[:, 1, 3] = (2.0 - phi) * L**2
    k[:, 2, 2] = 12.0
    k[:, 2, 3] = -6.0 * L
    k[:, 3, 3] = (4.0 + phi) * L**2
    _symmetrise(k)
    return k * c[:, None, None]


def mass(density, area, inertia, length, phi, rotary: bool) -> np.ndarray:
    """Consistent element mass matrices from the element's own interpolation.

    ``M = rho A L int N^T N dxi`` (+ ``rho I L int N_psi^T N_psi dxi`` with ``rotary``), with
    the deflection functions ``N`` and, for Timoshenko, the section-rotation functions
    ``N_psi`` of the same exact interpolation. The integrands are polynomials of degree 6, so
    a 4-point Gauss rule integrates them exactly. At ``phi = 0`` without rotary inertia this is
    the classical ``rho A L / 420`` Euler-Bernoulli matrix.

    Parameters
    ----------
    density, area, inertia, length, phi : ndarray, shape (n_elements,)
        kg/m^3, m^2, m^4, m, -.
    rotary : bool
        Include the rotary inertia of the section (Timoshenko).

    Returns
    -------
    ndarray, shape (n_elements, 4, 4)
        kg, kg m, kg m^2.
    """
    xi, wq = _gauss4()
    n_e = np.shape(length)[0]
    nw = deflection_functions(np.tile(xi, n_e), np.repeat(length, 4), np.repeat(phi, 4))
    nw = nw.reshape(n_e, 4, 4)                                   # (element, gauss point, dof)
    m = np.einsum("g,egi,egj->eij", wq, nw, nw) * (density * area * length)[:, None, None]
    if rotary:
        npsi = rotation_functions(np.tile(xi, n_e), np.repeat(length, 4), np.repeat(phi, 4))
        npsi = npsi.reshape(n_e, 4, 4)
        m = m + np.einsum("g,egi,egj->eij", wq, npsi, npsi) * (
            density * inertia * length)[:, None, None]
    return m


def rotation_functions(xi, length, phi) -> np.ndarray:
    """Shape functions of the section rotation inside an element (exact interpolation).

    ``psi(xi) = N_psi(xi) . (w_a, theta_a, w_b, theta_b)``; at ``phi = 0`` they are the
    derivatives ``dN/dx`` of the Hermite cubics.

    Parameters
    ----------
    xi : ndarray, shape (n,)
        Local coordinate in [0, 1] of each evaluation point.
    length, phi : ndarray, shape (n,)
        Length (m) and shear parameter of the element each point lies in.

    Returns
    -------
    ndarray, shape (n, 4)
        1/m for the deflection DOFs, - for the rotation DOFs.
    """
    p = phi
    d = 1.0 + p
    n = np.empty(np.shape(xi) + (4,), dtype=np.result_type(xi, length, p))
    n[:, 0] = 6.0 * (xi * xi - xi) / (d * length)
    n[:, 1] = (3.0 * xi * xi - (4.0 + p) * xi + 1.0 + p) / d
    n[:, 2] = -n[:, 0]
    n[:, 3] = (3.0 * xi * xi - (2.0 - p) * xi) / d
    return n


def _gauss4() -> tuple[np.ndarray, np.ndarray]:
    """4-point Gauss-Legendre points and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(4)
    return 0.5 * (x + 1.0), 0.5 * w


def deflection_functions(xi, length, phi) -> np.ndarray:
    """Shape functions of the transverse deflection inside an element.

    ``w(xi) = N(xi) . (w_a, theta_a, w_b, theta_b)``; Hermite cubics at ``phi = 0``, the exact
    Timoshenko interpolation otherwise.

    Parameters
    ----------
    xi : ndarray, shape (n,)
        Local coordinate in [0, 1] of each evaluation point.
    length, phi : ndarray, shape (n,)
        Length (m) and shear parameter of the element each point lies in.

    Returns
    -------
    ndarray, shape (n, 4)
    """
    x2 = xi * xi
    x3 = x2 * xi
    p = phi
    d = 1.0 + p
    n = np.empty(np.shape(xi) + (4,), dtype=np.result_type(xi, length, p))
    n[:, 0] = (2 * x3 - 3 * x2 - p * xi + 1 + p) / d
    n[:, 1] = length * (x3 - (2 + p / 2) * x2 + (1 + p / 2) * xi) / d
    n[:, 2] = (-2 * x3 + 3 * x2 + p * xi) / d
    n[:, 3] = length * (x3 - (1 - p / 2) * x2 - (p / 2) * xi) / d
    return n


def deformation_coefficients(E, inertia, length, phi) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness of the two deformation modes of each element.

    The element strain energy is ``2 U = a d1^2 + b d2^2`` with ``d1 = theta_b - theta_a`` and
    ``d2 = theta_a + theta_b - 2 (w_b - w_a) / L`` (:func:`deformations`); ``K = B^T diag(a, b) B``
    (:func:`deformation_operator`) equals :func:`stiffness`. Rigid-body motion gives exactly
    zero deformations, so quadratic forms with smooth shapes are evaluated without the
    cancellation of ``phi^T K phi``, whose round-off grows like ``n^3`` for short elements.

    Parameters
    ----------
    E, inertia, length, phi : ndarray, shape (n_elements,)
        Young's modulus (Pa), second moment (m^4), length (m), shear parameter (-).

    Returns
    -------
    a, b : ndarray, shape (n_elements,)
        ``a = E I / L`` and ``b = 3 E I / ((1 + phi) L)``, N m.
    """
    ei_l = E * inertia / length
    return ei_l, 3.0 * ei_l / (1.0 + phi)


def deformation_operator(length) -> np.ndarray:
    """Rows mapping element DOFs to the deformations ``(d1, d2)``.

    Parameters
    ----------
    length : ndarray, shape (n_elements,)
        Element lengths, m.

    Returns
    -------
    ndarray, shape (n_elements, 2, 4)
    """
    b = np.zeros(np.shape(length) + (2, 4))
    b[:, 0, 1] = -1.0
    b[:, 0, 3] = 1.0
    b[:, 1, 0] = 2.0 / length
    b[:, 1, 1] = 1.0
    b[:, 1, 2] = -2.0 / length
    b[:, 1, 3] = 1.0
    return b


def deformations(u_e: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Deformations ``(d1, d2)`` of element DOF vectors.

    Parameters
    ----------
    u_e : ndarray, shape (n_elements, 4) or (n_elements, 4, k)
        Element DOF vectors ``(w_a, theta_a, w_b, theta_b)`` (m, rad), one per element, or
        ``k`` of them (e.g. ``k`` modes) per element.
    length : ndarray, shape (n_elements,)
        Element lengths, m.

    Returns
    -------
    ndarray, shape (n_elements, 2) or (n_elements, 2, k)
    """
    wa, ta, wb, tb = (u_e[:, i] for i in range(4))
    L = length if u_e.ndim == 2 else length[:, None]
    return np.stack([tb - ta, ta + tb - 2.0 * (wb - wa) / L], axis=1)


def element_matrices(
    E, height, width, density, length, theory: str, poisson: float, shear_coefficient: float
) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and consistent mass of every element.

    Parameters
    ----------
    E, height, width, density, length : ndarray, shape (n_elements,)
        Pa, m, m, kg/m^3, m (real or complex, for the complex step).
    theory : {"euler", "timoshenko"}
        Beam theory; ``"timoshenko"`` adds shear deformation and rotary inertia.
    poisson, shear_coefficient : float
        Poisson's ratio (for ``G = E / (2 (1 + nu))``) and the shear coefficient kappa; used by
        ``"timoshenko"`` only.

    Returns
    -------
    k, m : ndarray, shape (n_elements, 4, 4)
    """
    area, inertia = section_properties(height, width)
    phi = shear_parameter(height, length, theory, poisson, shear_coefficient)
    k = stiffness(E, inertia, length, phi)
    m = mass(density, area, inertia, length, phi, rotary=theory == "timoshenko")
    return k, m


def _symmetrise(a: np.ndarray) -> None:
    """Copy the upper triangle of each (4, 4) block onto its lower triangle, in place."""
    for i in range(4):
        for j in range(i + 1, 4):
            a[:, j, i] = a[:, i, j]
