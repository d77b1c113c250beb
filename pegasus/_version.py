"""The pegasus version: the one place it is written.

The build reads it (``[tool.setuptools.dynamic]`` in pyproject.toml), ``pegasus.__version__``
re-exports it, and ``pegasus --version``, saved results and sweep tables print it.
"""

__version__ = "0.1.0"
