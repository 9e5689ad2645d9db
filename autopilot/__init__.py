"""AUV autopilot: saturated adaptive backstepping control (Rezazadegan et al. 2015)."""
__version__ = "0.1.0"
