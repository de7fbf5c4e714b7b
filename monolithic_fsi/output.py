"""Result files of a run: JSON (everything), CSV of the curves, PNG like the paper's Fig. 4."""
from __future__ import annotations

from pathlib import Path

from .io import atomic_savefig, atomic_write_csv, atomic_write_json

CURVE_COLUMNS = ["Pe", "Ps", "Q", "P_c0", "P_c16", "A_c"]


def write_curves_csv(results: dict, path: Path) -> Path:
    rows = [[s[c] for c in CURVE_COLUMNS] for s in results["steps"]]
    return atomic_write_csv(path, [f"{c}" for c in CURVE_COLUMNS], rows)


def plot_curves(results: dict, path: Path, title: str = "") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    Pe = [s["Pe"] for s in results["steps"]]
    fig, (ax_p, ax_a) = plt.subplots(1, 2, figsize=(10, 4))
    ax_p.plot(Pe, [s["P_c0"] for s in results["steps"]], "o-k", label="P_c^0 (x = 0)")
    ax_p.plot(Pe, [s["P_c16"] for s in results["steps"]], "s--", color="0.5", label="P_c^16 (outlet)")
    ax_p.set_xlabel("Pe (Pa)")
    ax_p.set_ylabel("pressure (Pa)")
    ax_p.legend()
    ax_a.plot(Pe, [s["A_c"] * 1e6 for s in results["steps"]], "o-k")
    ax_a.set_xlabel("Pe (Pa)")
    ax_a.set_ylabel("A_c (mm$^2$)")
    for ax in (ax_p, ax_a):
        ax.grid(alpha=0.3)
    fig.suptitle(title or f"{results['scene']}: {results['totals']['method']}")
    fig.tight_layout()
    out = atomic_savefig(fig, path, dpi=120)
    plt.close(fig)
    return out


def write_results(results: dict, scene, json_path: str | Path | None = None, wall_writer=None) -> list[Path]:
    """Write the files the scene's [output] asks for; ``json_path`` overrides the JSON name.

    ``wall_writer(path)`` writes the deformed wall (coupled runs only)."""
    out = Path(scene.output.directory)
    written = []
    if json_path or scene.output.json:
        written.append(atomic_write_json(Path(json_path) if json_path else out / f"{scene.name}.json", results))
    if scene.output.csv:
        written.append(write_curves_csv(results, out / f"{scene.name}_curves.csv"))
    if scene.output.png:
        written.append(plot_curves(results, out / f"{scene.name}_curves.png"))
    if scene.output.vtu and wall_writer is not None:
        written.append(wall_writer(out / f"{scene.name}_wall.vtu"))
    return written
