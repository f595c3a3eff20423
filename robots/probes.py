"""Single-body probe robots for physics checks against analytic results."""
from __future__ import annotations

from skatesim.description import Body, Geom, Inertial, Robot, Site
from skatesim.robots import robosimian as rs


def free_wheel() -> Robot:
    """RoboSimian's wheel alone, floating, its axle along the body (and world) y.

    The root body's frame is its free state, so the axle is put on y by the
    inertia itself (the wheel's axial moment on iyy)."""
    ixx, iyy, izz = rs.WHEEL.inertia[:3]
    inertial = Inertial(rs.WHEEL.mass, (0, 0, 0), (ixx, izz, iyy, 0, 0, 0))
    wheel = Body("wheel", None, inertial,
                 geoms=(Geom("sphere", (rs.WHEEL_RADIUS,), name="wheel"),),
                 sites=(Site("centre"),))
    return Robot("free_wheel", (wheel,), (), ("centre",), ("wheel",), {}, rs.WHEEL_RADIUS)


def free_ball(mass: float = 1.0, radius: float = 0.1) -> Robot:
    """A uniform solid ball floating free (for rolling and free-fall checks)."""
    I = 0.4 * mass * radius ** 2
    ball = Body("ball", None, Inertial(mass, (0, 0, 0), (I, I, I, 0, 0, 0)),
                geoms=(Geom("sphere", (radius,), name="ball"),), sites=(Site("centre"),))
    return Robot("free_ball", (ball,), (), ("centre",), ("ball",), {}, radius)


def rolling_acceleration(robot: Robot, gravity: float, slope_rad: float) -> float:
    """Analytic a = g sin(theta) / (1 + I / (m r^2)) of a wheel rolling without slip."""
    import math

    body = robot.bodies[0]
    m, I = body.inertial.mass, body.inertial.inertia[1]  # about the axle (y)
    r = body.geoms[0].size[0]
    return gravity * math.sin(slope_rad) / (1 + I / (m * r * r))
