#!/usr/bin/env bash
# Entry point of the README's commands. Sets the project up on first use (scripts/setup.sh:
# system BLAS, PETSc, petsc4py, the virtual environment, the package; seconds once done), then:
#   ./fsi test [PYTEST ARGS]      run the test suite (the CI command)
#   ./fsi COMMAND [ARGS]          run `monolithic-fsi COMMAND ARGS` (validate, run, compare, ...)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
bash "$root/scripts/setup.sh"
venv="${MFSI_VENV:-$root/.venv}"
unset PETSC_DIR PETSC_ARCH
export MPLBACKEND=Agg
if [[ "${1:-}" == "test" ]]; then
  shift
  cd "$root"
  exec "$venv/bin/python" -m pytest "$@"
fi
exec "$venv/bin/monolithic-fsi" "$@"
