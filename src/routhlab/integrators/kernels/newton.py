"""One stopping rule and one residual measure for every scheme (compiled in each model's module).

The Newton driver itself is in ``driver.py`` (one source, instantiated per scheme). A scheme's
residual is measured per component against the sizes of its own terms (|y|, |h v|, |pA|, Δt|R_x|
term by term, Δt|Q|), so it is dimensionless and meaningful where a component vanishes (a point
mass at an apsis has y = m ṙ = 0; dividing by max|y| gave |residual| = 3.5e+282 there).
"""

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

if TYPE_CHECKING:
    from ...mechanics.kernels.linalg import lu_solve

#: the residual counts as converged at a quarter of the tolerance, or at its rounding floor:
#: within FLOOR_WINDOW·tol and no longer falling by STALL (10 %), or within tol after a pass that
#: cut it by JUMP (a quadratic step from far above: the iterate is at the floor, and one more pass
#: would only measure it — a full-Newton midpoint step took 2.9 residuals instead of 2.35).
#: Stopping at tol or at a 2× stall instead leaves a correlated error in the simplified Newton of
#: the Gauss methods (linear convergence, ~1e-2 per pass, never a JUMP): the energy of gauss12
#: drifted ~1 ulp per 10⁵ orbits (measured, bench/bench_million_orbits.py)
FLOOR_WINDOW = 1e3
STALL = 0.9
JUMP = 1e-4


@njit(cache=True, nogil=True, inline='always')
def converged(res, prev, tol):
    """The one stopping rule (see FLOOR_WINDOW)."""
    return res <= 0.25 * tol or (res <= FLOOR_WINDOW * tol and res >= STALL * prev) or (res <= tol and
                                                                                        res <= JUMP * prev)


@njit(cache=True, nogil=True, inline='always')
def scaled_max(G, sc, n):
    """max_i |G_i| / sc_i over the first n components (a component whose terms all vanish
    has G_i = 0 and counts as 0); NaN if any component is NaN (``max`` would drop it: a diverged
    iterate then measured 0 and was taken as converged — gauss16 at 4 steps per orbit returned a
    state of 1e116 under status 0)."""
    r = 0.0
    for i in range(n):
        q = abs(G[i]) / max(sc[i], 1e-300)
        if q > r:
            r = q
        elif q != q:
            return np.nan
    return r


@njit(cache=True, nogil=True, inline='always')
def newton_correction(J, G, dv, LU, rr, v, n):
    """v −= J⁻¹G over the first n unknowns (the full-Newton pages' correction); False if J is
    singular."""
    if not lu_solve(J, G, dv, LU, rr):
        return False
    for i in range(n):
        v[i] -= dv[i]
    return True
