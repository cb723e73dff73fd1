#!/usr/bin/env bash
# Volumina's one entry point for a fresh machine: sets up the virtual environment
# (Python 3.13, pinned requirements.txt), then runs a job.
#   ./volumina.sh demo [--out DIR]      render the sample CT head in Cycles and EEVEE
#   ./volumina.sh test [pytest args]    run the test suite
#   ./volumina.sh render ...            the command line (see --help)
#   ./volumina.sh batch JOBS.json ...   many command lines on a dask cluster (see README)
#   ./volumina.sh scheduler | worker ADDRESS    a dask scheduler, a batch worker on this machine
#   ./volumina.sh build                 build the extension zip into build/
#   ./volumina.sh bench [ingest|fields|render|cardiac|assess]   run a benchmark, write BENCHMARKS.md
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
caller="$PWD"       # the command line and the batch take relative paths from where they are run
cd "$root"
venv="$root/.venv"

find_python() {
    local c
    for c in python3.13 "$(command -v pyenv >/dev/null 2>&1 && pyenv root 2>/dev/null)/versions/"3.13*/bin/python3.13; do
        if [ -n "$c" ] && command -v "$c" >/dev/null 2>&1 \
           && "$c" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 13))' 2>/dev/null; then
            command -v "$c"; return 0
        fi
    done
    return 1
}

setup() {
    local stamp="$venv/.requirements.sha"
    local want
    want="$(sha256sum requirements.txt | cut -d' ' -f1)"
    if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
        return 0
    fi
    local py
    if ! py="$(find_python)"; then
        echo "volumina: Python 3.13 is needed (bpy 5.2.3 is built for it) and none was found." >&2
        echo "volumina: install it (e.g. 'pyenv install 3.13' or your system's python3.13) and run again." >&2
        exit 2
    fi
    if [ ! -x "$venv/bin/python" ]; then
        echo "volumina: creating $venv with $py"
        "$py" -m venv "$venv"
    fi
    echo "volumina: installing pinned requirements (first run downloads bpy, ~400 MB)"
    "$venv/bin/python" -m pip install -q --disable-pip-version-check -r requirements.txt
    echo "$want" > "$stamp"
}

sample_data() {
    # The sample CT head (InVesalius example project). Optional: the phantom stands in without it.
    if dpkg -s invesalius-examples >/dev/null 2>&1 || ! command -v apt-get >/dev/null 2>&1; then
        return 0
    fi
    local sudo=""
    [ "$(id -u)" -eq 0 ] || { command -v sudo >/dev/null 2>&1 && sudo="sudo -n"; } || return 0
    echo "volumina: installing the sample CT head (Debian package invesalius-examples)"
    { $sudo apt-get install -y -qq invesalius-examples >/dev/null 2>&1 \
      || { $sudo apt-get update -qq >/dev/null 2>&1 && $sudo apt-get install -y -qq invesalius-examples >/dev/null 2>&1; }; } \
      || echo "volumina: could not install invesalius-examples; the built-in phantom will be used" >&2
}

job="${1:-demo}"
[ $# -gt 0 ] && shift
setup
case "$job" in
    demo)   sample_data; exec "$venv/bin/python" "$root"/tools/cli.py demo "$@" ;;
    test)   sample_data
            "$venv/bin/python" -m ruff check --quiet "$root" || { echo "volumina: ruff found problems (above)" >&2; exit 1; }
            exec "$venv/bin/python" -m pytest -q "$root/tests" "$@" ;;
    build)  exec "$venv/bin/python" "$root"/tools/build_extension.py "$@" ;;
    batch)  cd "$caller"; exec "$venv/bin/python" "$root"/tools/batch.py "$@" ;;
    worker) PYTHONPATH="$root${PYTHONPATH:+:$PYTHONPATH}" exec "$venv/bin/dask" worker --nthreads 1 "$@" ;;
    scheduler) PYTHONPATH="$root${PYTHONPATH:+:$PYTHONPATH}" exec "$venv/bin/dask" scheduler "$@" ;;
    bench)  which="${1:-render}"; [ $# -gt 0 ] && shift
            "$venv/bin/python" -c "import vtk, scipy" >/dev/null 2>&1 || {
                echo "volumina: installing the benchmarks' own dependencies (bench/requirements.txt: vtk, scipy)"
                "$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$root/bench/requirements.txt"; }
            case "$which" in
                ingest|fields|render|cardiac|assess|fidelity|framing|fuzz|edt|batch) exec "$venv/bin/python" "$root/bench/bench_$which.py" "$@" ;;
                *) echo "volumina: bench takes ingest, fields, render, cardiac, assess, fidelity, framing, fuzz, edt or batch" >&2; exit 2 ;;
            esac ;;
    setup)  sample_data ;;
    *)      cd "$caller"; exec "$venv/bin/python" "$root"/tools/cli.py "$job" "$@" ;;
esac
