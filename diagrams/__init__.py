"""Builders: stations (simulation / hardware), studies and the ``safegrip`` command line."""
