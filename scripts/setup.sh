#!/usr/bin/env bash
# One-command, idempotent set-up of monolithic_fsi on a fresh Debian machine.
#
#   1. system BLAS/LAPACK (PETSc links against them),
#   2. the project's virtual environment in .venv,
#   3. PETSc from PyPI sources (no MPI, no Fortran, no CUDA), then petsc4py without build
#      isolation so that it links against that PETSc instead of building a second one,
#   4. the package itself (editable) with its test extra.
#
# A stamp file records a finished set-up keyed by the hash of pyproject.toml and this script,
# so a second run returns at once; pip's wheel cache makes a forced re-run take seconds.
# Progress goes to stderr. Set MFSI_FORCE_SETUP=1 to redo every step.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${MFSI_VENV:-$root/.venv}"
stamp="$venv/.mfsi-setup-done"
key="$(cat "$root/pyproject.toml" "$root/scripts/setup.sh" | sha256sum | cut -d' ' -f1)"

say() { printf '[setup %s] %s\n' "$(date +%H:%M:%S)" "$*" >&2; }

if [[ "${MFSI_FORCE_SETUP:-0}" != 1 && -f "$stamp" && "$(cat "$stamp")" == "$key" ]]; then
  exit 0
fi
t0=$SECONDS

# A PETSC_DIR/PETSC_ARCH left in the environment makes petsc4py look for a PETSc that is not
# the one pip builds: drop them for the whole set-up.
unset PETSC_DIR PETSC_ARCH

if ! ldconfig -p 2>/dev/null | grep -q 'libopenblas\.so' || ! ldconfig -p | grep -q 'liblapack\.so'; then
  say "installing system BLAS/LAPACK (apt)"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >&2
  apt-get install -y -qq libopenblas-dev liblapack-dev >&2
fi

if [[ ! -x "$venv/bin/python" ]]; then
  say "creating virtual environment $venv"
  python3 -m venv "$venv"
fi
py="$venv/bin/python"
log="$venv/setup.log"
# pip's own chatter (build-backend warnings) goes to a log, shown only when a step fails
pip() {
  if ! "$py" -m pip --disable-pip-version-check "$@" >>"$log" 2>&1; then
    tail -n 40 "$log" >&2
    say "pip $* failed (full log: $log)"
    return 1
  fi
}

say "build tools"
pip install -q --upgrade pip
pip install -q numpy cython setuptools wheel

# The machine's mpicc does not work and an nvcc is present: configure PETSc without both.
export PETSC_CONFIGURE_OPTIONS="--with-mpi=0 --with-fc=0 --with-cuda=0"
if ! "$py" -c 'import petsc' 2>/dev/null; then
  say "PETSc (a source build takes ~7 min the first time; cached wheel afterwards)"
  pip install -q petsc
fi
if ! "$py" -c 'import petsc4py; petsc4py.init(); from petsc4py import PETSc' 2>/dev/null; then
  say "petsc4py (a source build takes ~7 min the first time; cached wheel afterwards)"
  pip install -q --no-build-isolation petsc4py
fi

say "monolithic_fsi and its dependencies"
pip install -q -e "$root[test]"

"$py" - <<'PY' >&2
import petsc4py, skfem, meshio, sksundae, scipy, numpy
petsc4py.init()
from petsc4py import PETSc
print("[setup] PETSc", ".".join(map(str, PETSc.Sys.getVersion())), "| scikit-fem", skfem.__version__,
      "| meshio", meshio.__version__, "| numpy", numpy.__version__)
PY
echo "$key" > "$stamp"
say "done in $((SECONDS - t0)) s"
