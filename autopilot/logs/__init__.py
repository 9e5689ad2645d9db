"""Flight logs in the formats the field's viewers open (MCAP for PlotJuggler and Foxglove)."""
