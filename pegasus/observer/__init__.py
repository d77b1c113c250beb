"""State estimation for output feedback: the H-infinity observer, velocity, Dahl state."""
