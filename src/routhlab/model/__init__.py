"""What the system is: bodies, joints, springs, μ, coordinates; builders; TOML model files."""

from .builders import BUILDERS, chain, dumbbell, hinged_pair, point_mass, rigid_body
from .core import Angle, Lamina, Model, ModelError, PointMass, Polygon, RigidBody, Rod, Segment, TorsionSpring
from .files import ModelFileError, load_model, model_from_dict

__all__ = ["Angle", "Model", "ModelError", "PointMass", "Rod", "Lamina", "Polygon", "RigidBody", "Segment", "TorsionSpring",
           "BUILDERS", "chain", "dumbbell", "hinged_pair", "point_mass", "rigid_body",
           "ModelFileError", "load_model", "model_from_dict"]
