#!/usr/bin/env bash
# Builds the whole-frame arms benchmark (`src/arms.rs`) as a binary of its own beside
# another commit's plugin, so the two commits are timed side by side:
#
#   crates/ik_bench/before.sh b5682de        # prints the binary's path
#   cargo build --release -p ik_bench        # this commit's, as `ik_bench arms`
#
# then run, alternating, `$BEFORE --threads 2` and `target/release/ik_bench arms --threads 2`.
# The other commit is checked out as a git worktree (in $BEFORE_DIR, by default under
# /tmp); its bench gets `arms.rs` as `src/bin/arms.rs`, and `bevy_app` where it lacks it.
# It builds in a target folder of its own ($BEFORE_TARGET_DIR, by default in the
# worktree): the first build is a full release build of the bench's dependencies.
set -euo pipefail
commit=${1:?usage: before.sh COMMIT}
root=$(cd "$(dirname "$0")/../.." && pwd)
dir=${BEFORE_DIR:-/tmp/ik_bench_before_$commit}
if [ ! -d "$dir" ]; then
  git -C "$root" worktree add --detach "$dir" "$commit" >&2
fi
mkdir -p "$dir/crates/ik_bench/src/bin"
cp "$root/crates/ik_bench/src/arms.rs" "$dir/crates/ik_bench/src/bin/arms.rs"
manifest="$dir/crates/ik_bench/Cargo.toml"
if ! grep -q '^bevy_app' "$manifest"; then
  sed -i '/^\[dependencies\]/a bevy_app = { version = "0.18.1", default-features = false, features = ["std"] }' "$manifest"
fi
# A target folder of its own: two checkouts of this workspace building into one folder
# once left the other checkout's binary in place (the same checksum), the build reported
# as fresh.
target=${BEFORE_TARGET_DIR:-$dir/target}
CARGO_TARGET_DIR="$target" cargo build --release --manifest-path "$dir/Cargo.toml" -p ik_bench --bin arms >&2
echo "$target/release/arms"
