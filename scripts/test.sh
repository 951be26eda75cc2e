#!/usr/bin/env bash
# The project's one test command (the README's, and what .ci/run calls).
# Installs what the tests need when it is missing, checks formatting and lints, then runs
# every test of the workspace, with the Embree backend and the slow tests enabled, and the
# independent validation against Mitsuba 3 when its script exists.
set -euo pipefail
cd "$(dirname "$0")/.."

as_root() {
  if [ "$(id -u)" = 0 ]; then "$@"
  elif command -v sudo >/dev/null 2>&1; then sudo "$@"
  else echo "error: installing ${need_apt[*]} needs root or sudo; install them by hand and rerun" >&2; exit 1
  fi
}

need_apt=()
dpkg -s libembree-dev >/dev/null 2>&1 || need_apt+=(libembree-dev)
# Mesa's lavapipe (software Vulkan) for the GPU tests, Xvfb for the viewer's window test.
for p in mesa-vulkan-drivers libvulkan1 xvfb xauth; do
  dpkg -s "$p" >/dev/null 2>&1 || need_apt+=("$p")
done
# The Mitsuba 3 validation makes a Python venv (validation/setup.sh).
if ! command -v python3 >/dev/null 2>&1; then
  need_apt+=(python3 python3-venv)
elif ! python3 -c 'import ensurepip, venv' >/dev/null 2>&1; then
  need_apt+=(python3-venv)
fi
if [ ${#need_apt[@]} -gt 0 ]; then
  echo "installing ${need_apt[*]} (apt)"
  as_root apt-get update -qq
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need_apt[@]}" >/dev/null
fi
if ! cargo nextest --version >/dev/null 2>&1; then
  echo "installing cargo-nextest"
  cargo install --locked cargo-nextest
fi

# Habits first: formatting and lints are part of the tests.
cargo fmt --all --check
cargo clippy --workspace --all-targets --all-features --quiet -- -D warnings

export PRT_SLOW_TESTS=1
# In CI the GPU tests must run (on lavapipe): a missing adapter fails them instead of skipping.
if [ -n "${CI:-}" ]; then export PRT_REQUIRE_GPU=1; fi
cargo nextest run --workspace --all-features --no-fail-fast

# The sharded bake on a real one-node Slurm cluster (installs slurm-wlm and munge when
# missing), with the binary the tests just built.
PRT_BIN="$(cd "${CARGO_TARGET_DIR:-target}" && pwd)/debug/prt" bash scripts/slurm_test.sh

if [ -f validation/run.sh ]; then
  bash validation/run.sh
fi
