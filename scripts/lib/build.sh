# Sourced by the runner scripts: build_release ROOT TARGET NAME
#
# Builds exactly what the README's `cargo test --workspace --release` builds
# (`--no-run`: the same units with the same features, dev-dependencies
# included), so one build serves both commands: after the test command this
# compiles nothing, and after this the test command compiles no library or
# binary again. `cargo build -p agent` would resolve features differently
# and rebuild zenoh and everything above it. cbba-agent and cbba-report are
# then in TARGET/release. Compiling lines are shown; the full cargo output
# goes to TARGET/tmp/NAME-build.log and its tail is printed on failure.
build_release() {
    local root=$1 target=$2 name=$3 log
    mkdir -p "$target/tmp" || return 1
    log="$target/tmp/$name-build.log"
    if ! (cd "$root" && "${CARGO:-cargo}" test --workspace --release --no-run) \
        2> >(tee "$log" | grep --line-buffered -E '^ +Compiling ' >&2); then
        tail -n 30 "$log" >&2
        echo "$name: cargo test --workspace --release --no-run failed (log: $log)" >&2
        return 1
    fi
}
