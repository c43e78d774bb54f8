"""gpal: informative path planning with Gaussian processes, as a reproducible pipeline."""

__version__ = "0.1.0"
