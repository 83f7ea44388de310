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

# equilibria and stability layers
from . import stability
from .equilibria import EquilibriumError, EquilibriumFamily, EquilibriumSet, RelativeEquilibrium, relative_equilibria

# integrators
from . import integrators
from .integrators import Trajectory, load_trajectory, simulate, simulate_ensemble
from . import control
from . import examples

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
