"""routhlab: planar multibody spacecraft in central gravity — mechanics, Routh reduction,
relative equilibria, stability and structure-preserving simulation.

Sanyal, Bloch & McClamroch, Dynamical Systems 19(4), 2004, in general form.
"""

__version__ = "0.1.0"

# model layer
from . import model as models
from .model import (Angle, Lamina, Model, ModelError, ModelFileError, PointMass, Polygon, RigidBody, Rod, Segment,
                    TorsionSpring, load_model)

# mechanics layer
from .mechanics import (ConfigurationError, Mechanics, Reduced, SingularConfigurationError, SingularDirection,
                        mechanics)

# integrators
from . import integrators
from .integrators import Trajectory, load_trajectory, simulate, simulate_ensemble

# the layers above the integrators load on first use (``rl.stability``, ``rl.relative_equilibria``, …):
# they bring SciPy's linear algebra, and a simulation needs neither (a warm run's start, issue 15)
_LAZY = {**{name: (name, None) for name in ("stability", "control", "examples", "equilibria", "paper")},
         **{name: ("equilibria", name) for name in ("EquilibriumError", "EquilibriumFamily", "EquilibriumSet",
                                                     "RelativeEquilibrium", "relative_equilibria")}}


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module 'routhlab' has no attribute {name!r}")
    import importlib
    sub, attr = _LAZY[name]
    mod = importlib.import_module(f".{sub}", __name__)
    value = mod if attr is None else getattr(mod, attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "__version__",
    # model
    "models", "Angle", "Model", "ModelError", "ModelFileError", "PointMass", "Rod", "Lamina", "Polygon", "RigidBody", "Segment",
    "TorsionSpring", "load_model",
    # mechanics
    "mechanics", "Mechanics", "Reduced", "ConfigurationError", "SingularConfigurationError",
    "SingularDirection",
    # equilibria, stability
    "relative_equilibria", "RelativeEquilibrium", "EquilibriumFamily", "EquilibriumSet", "EquilibriumError",
    "stability",
    # integrators
    "integrators", "control", "examples", "simulate", "simulate_ensemble", "Trajectory", "load_trajectory",
]
