#!/usr/bin/env bash
# Checks that every output of every command on the built-in scenarios is byte-identical to the
# outputs of another commit (default: the commit the redesign started from).
#
#   scripts/check-outputs.sh [BASE_REV]
#
# Builds BASE_REV in a git worktree under target/outputs/, runs scripts/outputs.sh with both
# binaries and diffs the two folders. Exit status 0: identical. With BASE_OUTPUTS=DIR the base
# outputs are taken from DIR (written earlier by scripts/outputs.sh) instead of being rebuilt.
set -euo pipefail
cd "$(dirname "$0")/.."
base=${1:-12fc01d}
work=target/outputs
mkdir -p "$work"
rev=$(git rev-parse --short "$base")
wt=$work/base-$rev
if [ -n "${BASE_OUTPUTS:-}" ]; then
    rm -rf "$work/base" && cp -r "$BASE_OUTPUTS" "$work/base"
elif [ ! -x "$wt/target/release/strapsim" ]; then
    git worktree remove --force "$wt" 2>/dev/null || true
    git worktree add --detach "$wt" "$rev" >/dev/null
    (cd "$wt" && cargo build --release -q --bin strapsim)
fi
[ -n "${BASE_OUTPUTS:-}" ] || scripts/outputs.sh "$wt/target/release/strapsim" "$work/base" >/dev/null
cargo build --release -q --bin strapsim
scripts/outputs.sh target/release/strapsim "$work/head" >/dev/null
if diff -r "$work/base" "$work/head" >"$work/diff.txt"; then
    echo "identical: $(find "$work/head" -type f | wc -l) outputs of HEAD and $rev"
else
    echo "DIFFERENT from $rev (see $work/diff.txt):"
    grep -E '^(Only in|Files|diff)' "$work/diff.txt" | head -40
    exit 1
fi
