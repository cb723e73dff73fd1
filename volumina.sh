#!/usr/bin/env bash
# Volumina's one entry point for a fresh machine: sets up the virtual environment
# (Python 3.13, pinned requirements.txt), then runs a job.
#   ./volumina.sh demo [--out DIR]      render the sample CT head in Cycles and EEVEE
#   ./volumina.sh test [pytest args]    run the test suite (--all-versions: on the oldest Blender claimed too)
#   ./volumina.sh render ...            the command line (see --help)
#   ./volumina.sh batch JOBS.json ...   many command lines on a dask cluster (see README)
#   ./volumina.sh scheduler | worker ADDRESS    a dask scheduler, a batch worker on this machine
#   ./volumina.sh build                 build the extension zip into build/
#   ./volumina.sh bench [ingest|fields|render|cardiac|assess|scale|channels|surfaces|...]   run a benchmark, write BENCHMARKS.md
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
caller="$PWD"       # the command line and the batch take relative paths from where they are run
cd "$root"
venv="$root/.venv"

find_python() {     # $1: the Python version a bpy wheel is built for (major.minor)
    local want="$1" c
    for c in "python$want" "$(command -v pyenv >/dev/null 2>&1 && pyenv root 2>/dev/null)/versions/$want"*/bin/"python$want"; do
        if [ -n "$c" ] && command -v "$c" >/dev/null 2>&1 \
           && "$c" -c "import sys; sys.exit(sys.version_info[:2] != tuple(map(int, '$want'.split('.'))))" 2>/dev/null; then
            command -v "$c"; return 0
        fi
    done
    return 1
}

setup_env() {       # $1 environment folder, $2 Python version, $3 pinned requirements, $4 what needs it
    local env="$1" version="$2" reqs="$3" needs="$4"
    local stamp="$env/.requirements.sha" want py
    want="$(sha256sum "$reqs" | cut -d' ' -f1)"
    if [ -x "$env/bin/python" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
        return 0
    fi
    if ! py="$(find_python "$version")"; then
        echo "volumina: Python $version is needed ($needs is built for it) and none was found." >&2
        echo "volumina: install it (e.g. 'pyenv install $version' or your system's python$version) and run again." >&2
        exit 2
    fi
    if [ ! -x "$env/bin/python" ]; then
        echo "volumina: creating $env with $py"
        "$py" -m venv "$env"
    fi
    echo "volumina: installing $reqs into $env (the first run downloads bpy, ~400 MB)"
    "$env/bin/python" -m pip install -q --disable-pip-version-check -r "$reqs"
    echo "$want" > "$stamp"
}

setup() { setup_env "$venv" 3.13 requirements.txt "bpy 5.2.3, the newest Blender tested"; }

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

test_tools() {
    # What the tests check files with, best-effort (a test whose tool is missing says so and
    # skips): the Khronos glTF validator from npm (tools/js, pinned by its package-lock.json),
    # headless Chromium for the model pages, ffmpeg/ffprobe to decode the videos Volumina writes.
    if command -v npm >/dev/null 2>&1; then
        local stamp="$root/tools/js/node_modules/.lock.sha" want
        want="$(sha256sum "$root/tools/js/package-lock.json" | cut -d' ' -f1)"
        if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
            echo "volumina: installing the test tools of tools/js (npm ci: the glTF validator)"
            if (cd "$root/tools/js" && npm ci --silent --no-audit --no-fund >/dev/null 2>&1); then
                echo "$want" > "$stamp"
            else
                echo "volumina: npm ci failed in tools/js; the glTF validator test will be skipped" >&2
            fi
        fi
    fi
    local missing=""
    command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || missing=" chromium"
    command -v ffprobe >/dev/null 2>&1 || missing="$missing ffmpeg"
    if [ -n "$missing" ] && command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" -eq 0 ]; then
        echo "volumina: installing the test tools$missing (Debian packages: the model pages, decoding videos)"
        # shellcheck disable=SC2086
        apt-get install -y -qq $missing >/dev/null 2>&1 \
          || echo "volumina: could not install$missing; the tests that need them will be skipped" >&2
    fi
}

job="${1:-demo}"
[ $# -gt 0 ] && shift
setup
case "$job" in
    demo)   sample_data; exec "$venv/bin/python" "$root"/tools/cli.py demo "$@" ;;
    test)   sample_data; test_tools
            all=0; args=()
            for a in "$@"; do if [ "$a" = --all-versions ]; then all=1; else args+=("$a"); fi; done
            "$venv/bin/python" -m ruff check --quiet "$root" || { echo "volumina: ruff found problems (above)" >&2; exit 1; }
            if [ "$all" = 1 ]; then     # the oldest Blender the manifest claims, in its own environment
                setup_env "$root/.venv-5.2.0" 3.13 requirements-blender-5.2.0.txt "bpy 5.2.0, the oldest Blender claimed"
                echo "volumina: the test suite on Blender 5.2.0 (the manifest's blender_version_min)"
                "$root/.venv-5.2.0/bin/python" -m pytest -q "$root/tests" ${args[@]+"${args[@]}"} || exit $?
                echo "volumina: the test suite on Blender 5.2.3 (requirements.txt)"
            fi
            exec "$venv/bin/python" -m pytest -q "$root/tests" ${args[@]+"${args[@]}"} ;;
    build)  exec "$venv/bin/python" "$root"/tools/build_extension.py "$@" ;;
    batch)  cd "$caller"; exec "$venv/bin/python" "$root"/tools/batch.py "$@" ;;
    worker) PYTHONPATH="$root${PYTHONPATH:+:$PYTHONPATH}" exec "$venv/bin/dask" worker --nthreads 1 "$@" ;;
    scheduler) PYTHONPATH="$root${PYTHONPATH:+:$PYTHONPATH}" exec "$venv/bin/dask" scheduler "$@" ;;
    bench)  which="${1:-render}"; [ $# -gt 0 ] && shift
            "$venv/bin/python" -c "import vtk, scipy" >/dev/null 2>&1 || {
                echo "volumina: installing the benchmarks' own dependencies (bench/requirements.txt: vtk, scipy)"
                "$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$root/bench/requirements.txt"; }
            case "$which" in
                ingest|fields|render|cardiac|assess|fidelity|framing|fuzz|batch|scale|channels|surfaces) exec "$venv/bin/python" "$root/bench/bench_$which.py" "$@" ;;
                *) echo "volumina: bench takes ingest, fields, render, cardiac, assess, fidelity, framing, fuzz, batch, scale, channels or surfaces" >&2; exit 2 ;;
            esac ;;
    setup)  sample_data ;;
    *)      cd "$caller"
            VOLUMINA_SH_JOBS="test, setup, build, bench, batch, worker and scheduler" \
                exec "$venv/bin/python" "$root"/tools/cli.py "$job" "$@" ;;
esac
