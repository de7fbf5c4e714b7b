"""Shared fixtures. Tests run without writing into the work tree (tmp_path for outputs)."""
import os

import matplotlib

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")
