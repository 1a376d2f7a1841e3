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
