"""The shipped vehicle files (``NAME.yaml``, read by :mod:`autopilot.vehicle_files`): a package so they install."""
