"""Bundled robot descriptions (installed as the package ``pegasus.urdf``)."""
