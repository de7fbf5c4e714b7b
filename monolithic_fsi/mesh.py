"""Hexahedral meshes of the latex wall (a cylindrical-shell sector) and their file I/O.

Coordinates (DESIGN.md section 1): x along the duct, y up from the plate, z along the latex
cylinder's axis. A shell point at angle theta (from the downward vertical) and radius r is
``x = r sin(theta)``, ``y = y_axis - r cos(theta)``. Units: SI (m).

Structured mesh: nodes on a (r, theta, z) tensor grid; element local axes (xi1, xi2, xi3) =
(r, theta, z), which makes the element map orientation-positive. Named boundary facet sets:

- ``inner`` (r = R - e, wet by the water), ``outer`` (r = R, wet by the air),
- ``theta_min``, ``theta_max`` (sector only), ``end_zmin``, ``end_zmax``,
- ``clamped`` (window meshes): the union of theta_min, theta_max, end_zmin, end_zmax -- the
  faces through the thickness where the latex rests on the support.

File formats (meshio): the boundary tags are stored per cell as integer cell data
``face:<name>`` of shape (n_cells, 6): entry [c, f] = 1 if local face f of hexahedron c
(VTK node order) belongs to boundary <name>. Local faces, in VTK node numbering:
f0 = (0,3,7,4), f1 = (1,2,6,5), f2 = (0,1,5,4), f3 = (3,2,6,7), f4 = (0,1,2,3), f5 = (4,5,6,7).
Gmsh files (.msh) carry the tags as physical groups of boundary quads instead.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from skfem import MeshHex

from .errors import InputError

# paper values (DESIGN.md section 1)
R_OUTER = 0.0245  # m, D / 2
THICKNESS = 0.3e-3  # m
HC0 = 1.84e-3  # m, lowest line of the outer surface at P_ext = 0
# assumed default window: see docs/structure.md (window study)
WINDOW_A = 12e-3  # m, half-length along x on the outer surface
WINDOW_B = 9.5e-3  # m, half-length along z

REQUIRED_TAGS = ("clamped", "inner", "outer")

# skfem MeshHex1 local node k sits at offset (d1, d2, d3) in (xi1, xi2, xi3)
_SKFEM_OFFSETS = np.array([[0, 0, 0], [0, 0, 1], [0, 1, 0], [1, 0, 0],
                           [0, 1, 1], [1, 0, 1], [1, 1, 0], [1, 1, 1]])
# VTK local node v = skfem local node _SKFEM_OF_VTK[v]
_SKFEM_OF_VTK = np.array([0, 3, 6, 2, 1, 5, 7, 4])
_VTK_OF_SKFEM = np.argsort(_SKFEM_OF_VTK)
# VTK corners: for corner c, three neighbours (a, b, d) such that
# det(x_a - x_c, x_b - x_c, x_d - x_c) > 0 for a well-oriented hexahedron
_VTK_CORNER_NEIGHBOURS = np.array([[1, 3, 4], [2, 0, 5], [3, 1, 6], [0, 2, 7],
                                   [7, 5, 0], [4, 6, 1], [5, 7, 2], [6, 4, 3]])
_VTK_FACES = np.array([[0, 3, 7, 4], [1, 2, 6, 5], [0, 1, 5, 4],
                       [3, 2, 6, 7], [0, 1, 2, 3], [4, 5, 6, 7]])
_FACE_PREFIX = "face:"


@dataclass(frozen=True)
class ShellMeshSpec:
    """A structured hex mesh of a cylindrical shell (window sector or full ring).

    The sector spans theta in [-theta_max, theta_max] with theta_max = asin(a / R_outer), unless
    ``theta_range`` is given (then ``a`` is ignored). ``full_ring`` closes the mesh in theta
    (verification only: no 'clamped' set, no theta faces). z spans [-b, b].
    """

    R_outer: float = R_OUTER
    thickness: float = THICKNESS
    a: float = WINDOW_A
    b: float = WINDOW_B
    y_axis: float = HC0 + R_OUTER
    n_circ: int = 15
    n_axial: int = 10
    n_thick: int = 1
    theta_range: tuple[float, float] | None = None
    full_ring: bool = False

    def validate(self) -> None:
        n_circ_min = 3 if self.full_ring else 1
        checks = [
            ("R_outer", self.R_outer > 0, "> 0"),
            ("thickness", 0 < self.thickness < self.R_outer, "in (0, R_outer)"),
            ("b", self.b > 0, "> 0"),
            ("n_circ", int(self.n_circ) == self.n_circ and self.n_circ >= n_circ_min,
             ">= 1 (>= 3 for a ring)"),
            ("n_axial", int(self.n_axial) == self.n_axial and self.n_axial >= 1, ">= 1"),
            ("n_thick", int(self.n_thick) == self.n_thick and self.n_thick >= 1, ">= 1"),
        ]
        if not self.full_ring and self.theta_range is None:
            checks.append(("a", 0 < self.a < self.R_outer, "in (0, R_outer)"))
        for name, ok, rng in checks:
            if not ok:
                raise InputError(f"mesh.{name} = {getattr(self, name)!r} must be {rng}")
        if self.theta_range is not None and not self.full_ring:
            t0, t1 = self.theta_range
            if not (-math.pi < t0 < t1 < math.pi):
                raise InputError(f"mesh.theta_range = {self.theta_range!r} must satisfy "
                                 "-pi < theta_min < theta_max < pi")

    @property
    def thetas(self) -> tuple[float, float]:
        if self.full_ring:
            return (0.0, 2 * math.pi)
        if self.theta_range is not None:
            return (float(self.theta_range[0]), float(self.theta_range[1]))
        t = math.asin(self.a / self.R_outer)
        return (-t, t)

    @property
    def n_elements(self) -> int:
        return self.n_circ * self.n_axial * self.n_thick


def paper_mesh_spec(**overrides) -> ShellMeshSpec:
    """The paper's mesh: 150 regular Hex8, 15 around x 10 along z x 1 through the thickness."""
    return ShellMeshSpec(**{"n_circ": 15, "n_axial": 10, "n_thick": 1, **overrides})


def shell_point(theta, r, z, y_axis: float) -> np.ndarray:
    """Cartesian coordinates (3, ...) of shell points given (theta, r, z)."""
    theta, r, z = np.broadcast_arrays(np.asarray(theta, float), np.asarray(r, float),
                                      np.asarray(z, float))
    return np.stack([r * np.sin(theta), y_axis - r * np.cos(theta), z])


def _grid_index(spec: ShellMeshSpec):
    """Node index array idx[j_r, i_theta, k_z] of the structured grid."""
    nr, nz = spec.n_thick + 1, spec.n_axial + 1
    nt = spec.n_circ if spec.full_ring else spec.n_circ + 1
    return np.arange(nr * nt * nz).reshape(nr, nt, nz), nt


def shell_mesh(spec: ShellMeshSpec) -> MeshHex:
    """Generate the skfem hex mesh of ``spec`` with its named boundaries (see module doc)."""
    spec.validate()
    t0, t1 = spec.thetas
    idx, nt = _grid_index(spec)
    r = np.linspace(spec.R_outer - spec.thickness, spec.R_outer, spec.n_thick + 1)
    th = np.linspace(t0, t1, spec.n_circ + 1)[:nt]
    z = np.linspace(-spec.b, spec.b, spec.n_axial + 1)
    R, T, Z = np.meshgrid(r, th, z, indexing="ij")
    p = shell_point(T, R, Z, spec.y_axis).reshape(3, -1)

    # element (j, i, k) -> its 8 nodes in skfem local order
    j, i, k = np.meshgrid(np.arange(spec.n_thick), np.arange(spec.n_circ),
                          np.arange(spec.n_axial), indexing="ij")
    j, i, k = j.ravel(), i.ravel(), k.ravel()
    t = np.empty((8, j.size), dtype=np.int64)
    for loc, (d1, d2, d3) in enumerate(_SKFEM_OFFSETS):
        t[loc] = idx[j + d1, (i + d2) % nt, k + d3]
    mesh = MeshHex(p, t)
    return mesh.with_boundaries(_structured_tags(mesh, spec, idx))


def _facets_of_nodes(mesh: MeshHex, node_mask: np.ndarray) -> np.ndarray:
    """Boundary facets whose four nodes all satisfy node_mask."""
    bf = mesh.boundary_facets()
    return bf[np.all(node_mask[mesh.facets[:, bf]], axis=0)]


def _structured_tags(mesh: MeshHex, spec: ShellMeshSpec, idx: np.ndarray) -> dict:
    n = mesh.p.shape[1]

    def mask(sel):
        m = np.zeros(n, dtype=bool)
        m[np.asarray(sel).ravel()] = True
        return m

    tags = {
        "inner": _facets_of_nodes(mesh, mask(idx[0])),
        "outer": _facets_of_nodes(mesh, mask(idx[-1])),
        "end_zmin": _facets_of_nodes(mesh, mask(idx[:, :, 0])),
        "end_zmax": _facets_of_nodes(mesh, mask(idx[:, :, -1])),
    }
    if not spec.full_ring:
        tags["theta_min"] = _facets_of_nodes(mesh, mask(idx[:, 0, :]))
        tags["theta_max"] = _facets_of_nodes(mesh, mask(idx[:, -1, :]))
        tags["clamped"] = np.unique(np.concatenate(
            [tags[s] for s in ("theta_min", "theta_max", "end_zmin", "end_zmax")]))
    return tags


# --------------------------------------------------------------------------- checks

def corner_jacobians_vtk(points: np.ndarray, cells_vtk: np.ndarray) -> np.ndarray:
    """Scaled corner Jacobians (n_cells, 8) of hexahedra in VTK order.

    det(e1, e2, e3) / (|e1| |e2| |e3|) with e the three edges leaving each corner: 1 for a
    right-angled corner, <= 0 for an inverted or degenerate corner.
    """
    X = np.asarray(points, float)[np.asarray(cells_vtk)]  # (nc, 8, 3)
    e = X[:, _VTK_CORNER_NEIGHBOURS, :] - X[:, :, None, :]  # (nc, 8, 3, 3)
    det = np.linalg.det(e)
    scale = np.prod(np.linalg.norm(e, axis=-1), axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(scale > 0, det / np.where(scale > 0, scale, 1.0), 0.0)
    return s


def skfem_cells_to_vtk(t: np.ndarray) -> np.ndarray:
    """(8, nc) skfem MeshHex1 connectivity -> (nc, 8) VTK hexahedron connectivity."""
    return np.asarray(t)[_SKFEM_OF_VTK].T


def vtk_cells_to_skfem(cells: np.ndarray) -> np.ndarray:
    """(nc, 8) VTK hexahedron connectivity -> (8, nc) skfem MeshHex1 connectivity."""
    return np.ascontiguousarray(np.asarray(cells).T[_VTK_OF_SKFEM])


def check_mesh(mesh: MeshHex, required: tuple[str, ...] = REQUIRED_TAGS,
               min_scaled_jacobian: float = 1e-6) -> None:
    """Reject a mesh the structural model cannot use. Raises InputError naming the cause.

    - not a first-order hexahedral mesh;
    - an inverted or degenerate element (scaled corner Jacobian <= min_scaled_jacobian);
    - a required boundary tag missing or empty ('clamped' empty: the stiffness is singular).
    """
    if not isinstance(mesh, MeshHex) or mesh.t.shape[0] != 8 or mesh.p.shape[0] != 3:
        raise InputError(f"mesh: expected a hexahedral (8-node) 3D mesh, got {type(mesh).__name__}"
                         f" with cells of {mesh.t.shape[0]} nodes")
    s = corner_jacobians_vtk(mesh.p.T, skfem_cells_to_vtk(mesh.t))
    bad = np.nonzero(np.min(s, axis=1) <= min_scaled_jacobian)[0]
    if bad.size:
        e = int(bad[0])
        c = int(np.argmin(s[e]))
        kind = "inverted" if s[e, c] < 0 else "degenerate"
        raise InputError(f"mesh: element {e} is {kind} (scaled Jacobian {s[e, c]:.3g} at its VTK "
                         f"corner {c}; {bad.size} bad element(s) in all); must be > "
                         f"{min_scaled_jacobian:g}")
    tags = mesh.boundaries or {}
    for name in required:
        if name not in tags:
            raise InputError(f"mesh: boundary tag '{name}' is missing (has: {sorted(tags)})")
        if len(tags[name]) == 0:
            extra = " -- no clamped nodes: the stiffness matrix would be singular" \
                if name == "clamped" else ""
            raise InputError(f"mesh: boundary tag '{name}' is empty{extra}")


# --------------------------------------------------------------------------- file I/O

def _face_facet_index(mesh: MeshHex) -> np.ndarray:
    """(nc, 6) global facet index of each VTK local face of each cell."""
    key = {tuple(f): n for n, f in enumerate(np.sort(mesh.facets, axis=0).T)}
    cells = skfem_cells_to_vtk(mesh.t)
    faces = np.sort(cells[:, _VTK_FACES], axis=-1)  # (nc, 6, 4)
    return np.array([[key[tuple(f)] for f in cf] for cf in faces], dtype=np.int64)


def to_meshio(mesh: MeshHex, point_data: dict | None = None,
              cell_data: dict | None = None):
    """meshio.Mesh of ``mesh`` with its boundary tags as 'face:<name>' cell data."""
    import meshio

    cd = {k: [np.asarray(v)] for k, v in (cell_data or {}).items()}
    if mesh.boundaries:
        f_of = _face_facet_index(mesh)
        for name, facets in mesh.boundaries.items():
            m = np.zeros(mesh.facets.shape[1], dtype=bool)
            m[np.asarray(facets, dtype=np.int64)] = True
            cd[_FACE_PREFIX + name] = [m[f_of].astype(np.int32)]
    return meshio.Mesh(mesh.p.T, [("hexahedron", skfem_cells_to_vtk(mesh.t))],
                       point_data=dict(point_data or {}), cell_data=cd)


def write_mesh(path, mesh: MeshHex, point_data: dict | None = None,
               cell_data: dict | None = None) -> Path:
    """Write ``mesh`` (and optional fields) to .vtu, .xdmf or .msh (gmsh 2.2, tags as groups)."""
    import meshio

    path = Path(path)
    if path.suffix == ".msh":
        _write_msh(path, mesh)
        return path
    if path.suffix not in (".vtu", ".xdmf"):
        raise InputError(f"mesh file '{path}': suffix must be .vtu, .xdmf or .msh")
    meshio.write(path, to_meshio(mesh, point_data, cell_data))
    return path


def _write_msh(path: Path, mesh: MeshHex) -> None:
    import meshio

    names = sorted(mesh.boundaries or {})
    quads, phys = [], []
    for n, name in enumerate(names, start=1):
        f = np.asarray(mesh.boundaries[name], dtype=np.int64)
        quads.append(_oriented_facet_nodes(mesh, f))
        phys.append(np.full(len(f), n))
    cells = [("hexahedron", skfem_cells_to_vtk(mesh.t))]
    cd = {"gmsh:physical": [np.full(mesh.t.shape[1], len(names) + 1)],
          "gmsh:geometrical": [np.full(mesh.t.shape[1], len(names) + 1)]}
    if quads:
        cells.append(("quad", np.vstack(quads)))
        cd["gmsh:physical"].append(np.concatenate(phys))
        cd["gmsh:geometrical"].append(np.concatenate(phys))
    fd = {name: np.array([n, 2]) for n, name in enumerate(names, start=1)}
    fd["wall"] = np.array([len(names) + 1, 3])
    m = meshio.Mesh(mesh.p.T, cells, cell_data=cd, field_data=fd)
    meshio.write(path, m, file_format="gmsh22", binary=False)


def _oriented_facet_nodes(mesh: MeshHex, facets: np.ndarray) -> np.ndarray:
    """(nf, 4) nodes of facets in cyclic order (taken from the owning cell's VTK face)."""
    f_of = _face_facet_index(mesh)
    cells = skfem_cells_to_vtk(mesh.t)
    out = np.empty((len(facets), 4), dtype=np.int64)
    owner = mesh.f2t[0, facets]
    for n, (f, c) in enumerate(zip(facets, owner)):
        lf = int(np.nonzero(f_of[c] == f)[0][0])
        out[n] = cells[c, _VTK_FACES[lf]]
    return out


def from_meshio(m) -> MeshHex:
    """skfem MeshHex from a meshio.Mesh with hexahedra; tags from 'face:<name>' cell data or
    gmsh physical quads. Raises InputError if there are no hexahedra or other 3D cells."""
    blocks = [c for c in m.cells if c.type == "hexahedron"]
    others = [c.type for c in m.cells if c.type not in ("hexahedron", "quad", "line", "vertex",
                                                          "triangle")]
    if not blocks or others:
        raise InputError("mesh: element type must be 'hexahedron' (8-node); found "
                         f"{sorted({c.type for c in m.cells})}")
    nb = [n for n, c in enumerate(m.cells) if c.type == "hexahedron"]
    cells = np.vstack([c.data for c in blocks])
    p = np.asarray(m.points, float)
    if p.shape[1] != 3:
        raise InputError(f"mesh: points must be 3D, got shape {p.shape}")
    s = corner_jacobians_vtk(p, cells)
    bad = np.nonzero(np.min(s, axis=1) <= 1e-6)[0]
    if bad.size:  # check before skfem builds facets on a broken mesh
        e = int(bad[0])
        raise InputError(f"mesh: element {e} is {'inverted' if s[e].min() < 0 else 'degenerate'}"
                         f" (scaled Jacobian {s[e].min():.3g}); {bad.size} bad element(s)")
    mesh = MeshHex(np.ascontiguousarray(p.T), vtk_cells_to_skfem(cells))
    tags = {}
    face_keys = [k for k in m.cell_data if k.startswith(_FACE_PREFIX)]
    if face_keys:
        f_of = _face_facet_index(mesh)
        for k in face_keys:
            flag = np.vstack([np.asarray(m.cell_data[k][n]).reshape(-1, 6) for n in nb])
            tags[k[len(_FACE_PREFIX):]] = np.unique(f_of[flag.astype(bool)])
    elif "gmsh:physical" in m.cell_data:
        tags = _gmsh_tags(mesh, m)
    return mesh.with_boundaries(tags) if tags else mesh


def _gmsh_tags(mesh: MeshHex, m) -> dict:
    key = {tuple(f): n for n, f in enumerate(np.sort(mesh.facets, axis=0).T)}
    names = {int(v[0]): k for k, v in (m.field_data or {}).items()}
    out: dict[str, list] = {}
    for blk, phys in zip(m.cells, m.cell_data["gmsh:physical"]):
        if blk.type != "quad":
            continue
        for q, tag in zip(np.sort(blk.data, axis=1), phys):
            f = key.get(tuple(q))
            if f is not None:
                out.setdefault(names.get(int(tag), str(int(tag))), []).append(f)
    return {k: np.unique(np.array(v, dtype=np.int64)) for k, v in out.items()}


def read_mesh(path, required: tuple[str, ...] = REQUIRED_TAGS) -> MeshHex:
    """Read a hex mesh (.vtu, .xdmf, .msh) with its boundary tags, and check it (check_mesh)."""
    import meshio

    path = Path(path)
    if not path.exists():
        raise InputError(f"mesh file '{path}' does not exist")
    try:
        m = meshio.read(path)
    except Exception as exc:  # meshio raises many types
        raise InputError(f"mesh file '{path}' could not be read: {exc}") from exc
    mesh = from_meshio(m)
    check_mesh(mesh, required)
    return mesh
