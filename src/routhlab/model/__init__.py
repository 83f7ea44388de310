"""What the system is: bodies, joints, springs, μ, coordinates; builders; TOML model files."""

from .builders import BUILDERS, chain, dumbbell, hinged_pair, point_mass
from .core import Angle, Model, ModelError, PointMass, RigidBody, Segment, TorsionSpring
from .files import ModelFileError, load_model, model_from_dict

__all__ = ["Angle", "Model", "ModelError", "PointMass", "RigidBody", "Segment", "TorsionSpring",
           "BUILDERS", "chain", "dumbbell", "hinged_pair", "point_mass",
           "ModelFileError", "load_model", "model_from_dict"]
