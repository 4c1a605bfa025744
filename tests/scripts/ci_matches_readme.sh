#!/usr/bin/env bash
# The README opens with two set-up commands; CI must run the second (the test command) verbatim.
set -euo pipefail
root=$1
test_command=$(sed -n '/^```sh$/,/^```$/p' "$root/README.md" | grep -v '^```' | sed -n 2p)
if [ -z "$test_command" ]; then
    echo "README.md: no second set-up command found"
    exit 1
fi
if ! grep -qxF "$test_command" "$root/.ci/run"; then
    echo ".ci/run does not run the README's test command: $test_command"
    exit 1
fi
echo "1 passed, 0 failed"
