"""safegrip's algorithms: one LeafSystem per module over a pure-numpy core."""
