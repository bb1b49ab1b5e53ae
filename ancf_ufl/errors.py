"""The errors of bad input, shared by every stage of the pipeline.

Each is a ValueError whose message names the input, the allowed range and a fix.
"""

from __future__ import annotations


class ModelError(ValueError):
    """Bad model input: the message names the input, the allowed range and a fix."""


class FrameworkError(ValueError):
    """A gmsh framework that breaks the tagging convention (:mod:`ancf_ufl.gmsh_io`)."""


class SceneError(ValueError):
    """A bad scene: the message names the key, the allowed values and a fix."""
