#!/usr/bin/env bash
# The repository speaks of the project, never of how the work on it was organised: no
# work periods, no team roles, no tracker numbers. Fails, listing the lines, when a tracked
# text file has such a word. Binary files are skipped; so is this script, which has to spell
# the patterns out.
#
# Usage: scripts/check_words.sh    (from anywhere inside the repository)
set -euo pipefail
cd "$(git -C "$(dirname "$0")" rev-parse --show-toplevel)"

# Extended regular expressions, matched case-insensitively, one per line.
patterns=(
    '\bs[e]ssions?\b'          # a numbered or named work period
    '\bthe l[e]ad\b'           # a team role ("leader" is a car and stays allowed)
    '\biss[u]es? ?#?[0-9]+'    # a tracker number, with or without a hash
    '\biss[u]e-[0-9]+'
    "\biss[u]e's\b"
    '\bthe iss[u]e\b'
)
# Legitimate uses: pytest's fixture scope.
allowed='scope="s''ession"'

self="scripts/check_words.sh"
found=0
for pattern in "${patterns[@]}"; do
    # -I skips binary files; the pathspec leaves this script out.
    if hits=$(git grep -n -I -i -E -e "$pattern" -- . ":(exclude)$self" | grep -v -F "$allowed"); then
        echo "$hits"
        found=1
    fi
done
if [ "$found" -ne 0 ]; then
    echo "check_words: the lines above speak of how the work was organised, not of the project" >&2
    exit 1
fi
echo "check_words: ok"
