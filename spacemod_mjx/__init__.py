"""spacemod_mjx: evolve space modular robots and train their pursuit controllers with MuJoCo MJX."""

__version__ = "0.1.0"
