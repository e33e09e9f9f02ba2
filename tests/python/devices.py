"""Devices shared by the tests."""

from flatfall import Box, Cylinder, Device


def skewed_device() -> Device:
    """Centres of mass off every axis: A is full, so a3 != 0 and f12 != 0."""
    return Device(
        base=Box(0.8, (0.32, 0.22, 0.012), (0.1, 0.02, 0.01)),
        rotor1=Cylinder(0.2, 0.12, 0.006, (0.15, 0.01, -0.005)),
        rotor2=Cylinder(0.1, 0.012, 0.06, (0.0, 0.03, 0.004)),
        hinge=Cylinder(0.3, 0.22, 0.006, (0.0, -0.05, 0.01)),
    )


DEVICES = {"laptop": Device.paper_laptop(), "skewed": skewed_device()}
