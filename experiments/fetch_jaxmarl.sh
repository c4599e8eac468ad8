#!/usr/bin/env bash
# Fetch JaxMARL's baselines (baselines/ of FLAIROx/JaxMARL, at a pinned commit) into .jaxmarl/,
# the gitignored checkout that jaxauv.study.peers runs them from, unchanged.
#
#   bash experiments/fetch_jaxmarl.sh                  # clone from GitHub
#   JAXMARL_SOURCE=/path/to/JaxMARL bash experiments/fetch_jaxmarl.sh   # a local clone (or a
#                                                       # bare git dir) holding the commit
#   JAXMARL_DEST=elsewhere bash experiments/fetch_jaxmarl.sh            # another folder
#
# The commit is the one whose baselines run with the installed jaxmarl 0.2.0 package and jax
# 0.10 (docs/jaxmarl.md, "JaxMARL's baselines beside jaxauv's"). The checkout holds baselines/
# and JAXMARL_COMMIT (the commit it came from); the jaxmarl package itself comes from pip.
set -euo pipefail

COMMIT=c793d095618c6d3edfb5632802348f57b70a4b94
URL=https://github.com/FLAIROx/JaxMARL
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
DEST=${JAXMARL_DEST:-$ROOT/.jaxmarl}
SOURCE=${JAXMARL_SOURCE:-}

if [[ -f $DEST/JAXMARL_COMMIT && $(cat "$DEST/JAXMARL_COMMIT") == "$COMMIT" ]]; then
    echo "$DEST already holds JaxMARL $COMMIT"
    exit 0
fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

if [[ -z $SOURCE ]]; then
    # only the history down to the pinned commit is needed; a blobless clone keeps it small
    if ! git clone --quiet --filter=blob:none --no-checkout "$URL" "$work/JaxMARL"; then
        cat >&2 <<EOF
Could not clone $URL (offline?).
On a machine that can reach it:  git clone $URL && git -C JaxMARL checkout $COMMIT
then copy that clone here and run:
    JAXMARL_SOURCE=/path/to/JaxMARL bash experiments/fetch_jaxmarl.sh
(or copy its baselines/ folder to $DEST/baselines and write $COMMIT to $DEST/JAXMARL_COMMIT).
EOF
        exit 1
    fi
    # fetch the blobs of baselines/ in one batch (git archive alone would fetch them one by one)
    git -C "$work/JaxMARL" checkout --quiet "$COMMIT" -- baselines
    SOURCE=$work/JaxMARL
fi

# a work tree's .git, or a bare git directory
if git -C "$SOURCE" rev-parse --git-dir >/dev/null 2>&1; then
    GIT=(git -C "$SOURCE")
else
    GIT=(git --git-dir="$SOURCE")
fi
if ! "${GIT[@]}" cat-file -e "$COMMIT^{commit}" 2>/dev/null; then
    echo "$SOURCE does not hold JaxMARL commit $COMMIT: fetch it there first" >&2
    exit 1
fi

mkdir -p "$work/out"
"${GIT[@]}" archive "$COMMIT" baselines | tar -x -C "$work/out"
echo "$COMMIT" > "$work/out/JAXMARL_COMMIT"
rm -rf "$DEST"
mkdir -p "$(dirname "$DEST")"
mv "$work/out" "$DEST"
echo "JaxMARL $COMMIT baselines in $DEST"
