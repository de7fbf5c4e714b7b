"""Wall dynamics: the modal reduction of the latex window (``modal``), IDA time integration
(``ida``), the reduced coupled model (``reduced``), linear stability (``stability``) and the
scene-level runs (``run``). docs/dynamics.md has the model, its assumptions and its numbers."""
