"""Studies that solve a scene many times: the coupling methods side by side (``compare``), the
paper's validation protocol (``validation``), the speed/accuracy trade-off (``tradeoff``)."""
