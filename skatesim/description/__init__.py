"""The backend-agnostic description of a robot, a terrain and a scene.

Plain typed dataclasses, validated at construction. Every engine compiles from these
and from nothing else, so any parameter that affects the physics lives here, once:
:mod:`~skatesim.description.robot` (bodies, joints, actuators, geoms, sites) and
:mod:`~skatesim.description.scene` (terrain, contact options, the scene).
"""
from skatesim.description.robot import (Actuator, Body, DescriptionError, Geom, Inertial, Joint, Robot, Site,
                                        GEOM_KINDS, JOINT_KINDS)
from skatesim.description.scene import MAX_TERRAIN_HEIGHT, ContactOptions, Scene, Terrain

__all__ = ["Actuator", "Body", "ContactOptions", "DescriptionError", "GEOM_KINDS", "Geom", "Inertial", "JOINT_KINDS",
           "Joint", "MAX_TERRAIN_HEIGHT", "Robot", "Scene", "Site", "Terrain"]
