"""Device protocols, interface LeafSystems and emulators (serial and CAN boards).

Nothing here yet: the drivers arrive with the hardware issue. Stations built from ``diagrams/``
will export the same ``"<device>.<field>"`` ports in simulation and on hardware.
"""
