# Sourced by the runner scripts: where the release binaries are, and the one
# build that makes them.

# release_dir ROOT: CARGO_TARGET_DIR (relative to ROOT) or ROOT/target, then
# /release: where cbba-agent, cbba-report and cbba-scenario are.
release_dir() {
    local target="${CARGO_TARGET_DIR:-$1/target}"
    [[ "$target" = /* ]] || target="$1/$target"
    echo "$target/release"
}

# build_release ROOT NAME: builds exactly what the README's `cargo test
# --workspace --release` builds (`--no-run`: the same units with the same
# features, dev-dependencies included), so one build serves both commands:
# after the test command this compiles nothing, and after this the test
# command compiles no library or binary again. `cargo build -p agent` would
# resolve features differently and rebuild zenoh and everything above it.
# Compiling lines are shown; the full cargo output goes to
# TARGET/tmp/NAME-build.log and its tail is printed on failure.
build_release() {
    local root=$1 name=$2 target log
    target="$(dirname "$(release_dir "$root")")"
    mkdir -p "$target/tmp" || return 1
    log="$target/tmp/$name-build.log"
    if ! (cd "$root" && "${CARGO:-cargo}" test --workspace --release --no-run) \
        2> >(tee "$log" | grep --line-buffered -E '^ +Compiling ' >&2); then
        tail -n 30 "$log" >&2
        echo "$name: cargo test --workspace --release --no-run failed (log: $log)" >&2
        return 1
    fi
}

# release_bins ROOT BUILD NAME BINARY...: sets BIN to release_dir ROOT,
# builds first when BUILD is 1, and checks that each BINARY is there.
# Returns 1 when the build failed, 2 when a binary is missing.
release_bins() {
    local root=$1 build=$2 name=$3 b
    shift 3
    BIN="$(release_dir "$root")"
    [ "$build" = 0 ] || build_release "$root" "$name" || return 1
    for b in "$@"; do
        [ -x "$BIN/$b" ] || { echo "$name.sh: $BIN/$b: not built (run without --no-build)" >&2; return 2; }
    done
}
