"""Robustness campaigns (``auv-campaign``): many closed-loop runs drawn from distributions, on Dask."""
