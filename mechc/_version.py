"""The one place mechc's version is written: pyproject.toml reads it from here (setuptools'
dynamic ``version``), and ``mechc.__version__``, ``mechc --version`` and the result files'
``mechc_version`` import it, without the cost of importlib.metadata."""

__version__ = "0.1.0"
