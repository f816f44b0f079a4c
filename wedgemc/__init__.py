"""wedgemc: where in parameter space a friction-wedge suspension gets stuck."""

__version__ = "0.1.0"
