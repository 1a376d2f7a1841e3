# Shared by the peer scripts (source it): the Python venv in tests/peers/.venv and a built
# kinetrace binary.
peers_dir="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$peers_dir/../.." && pwd)"
venv="$peers_dir/.venv"

# peer_venv_at DIR REQUIREMENTS.txt: create the venv DIR once and install the requirements.
peer_venv_at() {
    if [ ! -x "$1/bin/python" ]; then
        python3 -m venv "$1"
    fi
    "$1/bin/python" -m pip install --quiet --disable-pip-version-check -r "$2"
}

# peer_venv REQUIREMENTS.txt: the shared venv tests/peers/.venv with the requirements.
peer_venv() {
    peer_venv_at "$venv" "$1"
}

# peer_kinetrace: set KINETRACE_BIN to a release build unless the caller gave one.
peer_kinetrace() {
    if [ -z "${KINETRACE_BIN:-}" ]; then
        (cd "$root" && cargo build --quiet --release -p kinetrace-server)
        KINETRACE_BIN="${CARGO_TARGET_DIR:-$root/target}/release/kinetrace"
    fi
}

# peer_mitsuba_llvm VARIANT: for an llvm_* Mitsuba variant, point Dr.Jit at a libLLVM 19
# (DRJIT_LIBLLVM_PATH), installing Debian's libllvm19 (apt-get, as root or through sudo) when
# there is none. The PyPI wheel ships no libLLVM; Dr.Jit 1.x aborted inside the older system
# libLLVM 14/15 of Debian 12. Does nothing for other variants or when DRJIT_LIBLLVM_PATH is set.
peer_mitsuba_llvm() {
    if [[ "$1" != llvm_* || -n "${DRJIT_LIBLLVM_PATH:-}" ]]; then
        return
    fi
    find_llvm() {
        for f in /usr/lib/*-linux-gnu/libLLVM-19.so /usr/lib/llvm-19/lib/libLLVM.so; do
            if [ -e "$f" ]; then echo "$f"; return; fi
        done
    }
    local lib sudo=""
    lib="$(find_llvm)"
    if [ -z "$lib" ]; then
        [ "$(id -u)" -eq 0 ] || sudo="sudo"
        echo "installing libllvm19 for Mitsuba's $1 (apt-get)" >&2
        $sudo apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq libllvm19 >/dev/null
        lib="$(find_llvm)"
    fi
    [ -n "$lib" ] || { echo "no libLLVM 19 found after installing libllvm19" >&2; exit 1; }
    export DRJIT_LIBLLVM_PATH="$lib"
}
