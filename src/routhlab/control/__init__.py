"""Control of multibody systems in orbit by their internal actuators (hinge torques).

Built so far: linear control at relative equilibria — the input matrix of actuated hinges,
controllability mode by mode (PBH, with the inputs that reach each mode) and the Kalman rank,
LQR with energy-norm default weights, the closed loop as a force for the variational integrators
(``rl.simulate(..., force=ctl)``); the osculating orbit of the centre of mass along any run,
with the energy and angular momentum split between orbit and body; optimal manoeuvres by DMOC
(``transfer``: the forced discrete Euler–Lagrange equations as constraints, IPOPT through CasADi),
replayed by the forced simulation; reorientation by shape loops against the geometric phase
(``shape_loop``); orbit pumping by shape oscillation against the averaged resonant theory
(``pumping``) and the free apse precession of a near-circular orbit (``apse_precession``).
See docs/control.md for what is not built yet.
"""

from .linear import (Attraction, ControlError, LinearControl, Mode, controllability, feedback_from_data, input_matrix,
                     lqr, region_of_attraction)
from .orbit import OrbitElements, centre_of_mass, orbit_elements
from .phase import ApsePrecession, Pumping, ShapeLoop, apse_precession, connection_and_curvature, pumping, shape_loop
from .transfer import Plan, Replay, load_plan, transfer

__all__ = ["Attraction", "ControlError", "LinearControl", "Mode", "controllability", "input_matrix", "lqr",
           "region_of_attraction", "feedback_from_data", "OrbitElements",
           "centre_of_mass", "orbit_elements", "Plan", "Replay", "transfer", "load_plan",
           "ShapeLoop", "connection_and_curvature", "shape_loop", "Pumping", "pumping", "ApsePrecession",
           "apse_precession"]
