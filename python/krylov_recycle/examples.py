"""A sequence of SPD systems that is not a lattice, for tests and examples: the P1 finite
element stiffness of ``-div(c grad u) = 1`` on a rectangle, from which elements are
removed one at a time, as a crack growing from the right edge.

The rectangle ``[0, nx] x [0, ny]`` is cut into unit squares, each split by its
diagonal from ``(x, y)`` to ``(x + 1, y + 1)`` into a lower triangle (below that
diagonal) and an upper one. The conductivity ``c`` is constant on each triangle, drawn
from a log-normal law (``exp(N(0, 0.5^2))``, seeded). ``u = 0`` on the left edge
``x = 0``: those nodes are eliminated, the others are the unknowns, numbered row by row.

The crack removes the lower triangles of the squares of row ``ny // 2``, from the right
edge leftwards. Every node keeps an upper triangle, and the upper triangles connect
every node to the left edge, so each matrix of the sequence stays SPD.
"""

import numpy as np
import scipy.sparse as sp


def triangle_stiffness(xy, c):
    """The 3 x 3 P1 stiffness ``c * area * grad(phi_a) . grad(phi_b)`` of the triangle
    with vertices ``xy`` (3 x 2, counter-clockwise)."""
    (x0, y0), (x1, y1), (x2, y2) = xy
    b = np.array([y1 - y2, y2 - y0, y0 - y1])
    g = np.array([x2 - x1, x0 - x2, x1 - x0])
    area = 0.5 * ((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0))
    return c / (4.0 * area) * (np.outer(b, b) + np.outer(g, g))


def poisson_crack_sequence(nx=30, ny=30, steps=10, seed=0):
    """The sequence described in the module docstring.

    Returns
    -------
    K0 : scipy.sparse.csr_array
        The first matrix, ``n = nx * (ny + 1)`` unknowns.
    changes : list of scipy.sparse.csr_array
        ``steps`` symmetric changes ``dK = -K_e`` (minus a removed element's matrix,
        restricted to the unknowns): ``K^k = K^(k-1) + changes[k-1]``.
    f : numpy.ndarray
        The load vector of the unit source.
    """
    if not 1 <= steps <= nx:
        raise ValueError(f"steps = {steps}: expected 1 <= steps <= nx = {nx}")
    rng = np.random.default_rng(seed)
    node = lambda x, y: y * (nx + 1) + x  # noqa: E731
    # Unknown number of each node; -1 on the Dirichlet edge x = 0.
    dof = np.full((ny + 1) * (nx + 1), -1)
    free = [node(x, y) for y in range(ny + 1) for x in range(1, nx + 1)]
    dof[free] = np.arange(len(free))
    n = len(free)
    elements = {}  # (x, y, "lower" | "upper") -> (dofs, Ke) on the unknowns
    rows, cols, vals = [], [], []
    f = np.zeros(n)
    for y in range(ny):
        for x in range(nx):
            for kind, corners in (
                ("lower", [(x, y), (x + 1, y), (x + 1, y + 1)]),
                ("upper", [(x, y), (x + 1, y + 1), (x, y + 1)]),
            ):
                d = dof[[node(*p) for p in corners]]
                ke = triangle_stiffness(np.array(corners, float), np.exp(0.5 * rng.standard_normal()))
                keep = d >= 0
                d, ke = d[keep], ke[np.ix_(keep, keep)]
                elements[(x, y, kind)] = (d, ke)
                rows.append(np.repeat(d, len(d)))
                cols.append(np.tile(d, len(d)))
                vals.append(ke.ravel())
                f[d] += 0.5 / 3.0  # the unit source: area / 3 per vertex
    coo = sp.coo_array((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    K0 = sp.csr_array(coo)
    K0.sum_duplicates()
    changes = []
    for s in range(steps):
        d, ke = elements[(nx - 1 - s, ny // 2, "lower")]
        dk = sp.coo_array((-ke.ravel(), (np.repeat(d, len(d)), np.tile(d, len(d)))), shape=(n, n))
        changes.append(sp.csr_array(dk))
    return K0, changes, f
