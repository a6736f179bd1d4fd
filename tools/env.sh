# shellcheck shell=bash
# Source this file to enter the MRR environment: the venv (the ROS prefix, ENVIRONMENT.md trap 2),
# the colcon install space, and localhost-only DDS discovery.
# ROS_DOMAIN_ID: the user's own if set; otherwise one derived from this checkout's path, so every
# `./mrr` process of one checkout shares a domain while two checkouts (or CI runs) do not collide.
_mrr_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export VIRTUAL_ENV="$_mrr_root/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
if [ -f "$_mrr_root/install/setup.bash" ]; then
  # colcon's setup scripts read unset variables; allow that while sourcing them.
  _mrr_flags=$-
  set +u
  # shellcheck disable=SC1091
  source "$_mrr_root/install/setup.bash"
  case $_mrr_flags in *u*) set -u ;; esac
  unset _mrr_flags
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
  ROS_DOMAIN_ID=$(( $(printf '%s' "$_mrr_root" | cksum | cut -d' ' -f1) % 100 + 1 ))
  export ROS_DOMAIN_ID
fi
export MRR_ROOT="$_mrr_root"
unset _mrr_root
