#!/usr/bin/env bash
# Installs what the SAPIEN rollout worker (desktop/sapien, Python package gtpfa_sapien) needs,
# on a Debian 12 machine, as root:
#   1. a Vulkan driver SAPIEN accepts (ManiSkill builds render materials even for state-only
#      simulation). Debian 12's own lavapipe (mesa 22.3) is too old, so when SAPIEN finds no
#      rendering device, Mesa from bookworm-backports is installed (mesa-vulkan-drivers, libvulkan1);
#   2. a virtual environment (default: <repo>/.venv-sapien, override with GTPFA_SAPIEN_VENV) with
#      the pinned packages of desktop/sapien/requirements.lock and gtpfa_sapien itself (editable).
# Idempotent: when the venv's stamp matches the lock file and the probe passes, it only probes
# (a few seconds). Prints the Python interpreter to use on its last line.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
venv="${GTPFA_SAPIEN_VENV:-$repo/.venv-sapien}"
py="$venv/bin/python"
lock="$here/requirements.lock"
stamp="$venv/.gtpfa-stamp"
want_stamp="$(cat "$lock" "$here/pyproject.toml" | sha256sum | cut -d' ' -f1)"
log() { printf '[install-sapien] %s\n' "$*" >&2; }

probe() { # exit 0 when SAPIEN finds a rendering device and ManiSkill builds an env
  "$py" -m gtpfa_sapien.probe >/dev/null 2>&1
}

# -- 1. the Python environment -------------------------------------------------------------
if [ ! -x "$py" ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want_stamp" ]; then
  base="${GTPFA_PYTHON:-$(command -v python3.11 || command -v python3)}"
  [ -n "$base" ] || { log "no python3 found; install python3 (3.10-3.12) first"; exit 1; }
  log "creating $venv with $base ($("$base" --version 2>&1))"
  "$base" -m venv "$venv"
  "$py" -m pip install -q --upgrade "pip==24.3.1" >&2
  log "installing pinned packages (first time: ~2-4 min, ~7 GB: torch brings CUDA wheels)"
  "$py" -m pip install -q --disable-pip-version-check -r "$lock" >&2
  "$py" -m pip install -q --disable-pip-version-check --no-deps -e "$here" >&2
  echo "$want_stamp" >"$stamp"
fi

# -- 2. the Vulkan driver ------------------------------------------------------------------
if ! probe; then
  if [ "$(id -u)" != 0 ]; then
    log "SAPIEN finds no Vulkan rendering device and this is not root: run as root, or install"
    log "mesa-vulkan-drivers and libvulkan1 from bookworm-backports (Mesa >= 23) yourself"
    exit 1
  fi
  if ! grep -rqs "bookworm-backports" /etc/apt/sources.list /etc/apt/sources.list.d/; then
    log "adding the bookworm-backports suite"
    # the same mirror as the machine's main Debian suite (deb822 .sources or one-line lists)
    mirror="$(awk '/^URIs:/ {u=$2} /^Suites:/ && / bookworm( |$)/ && u {print u; exit}' \
                 /etc/apt/sources.list.d/*.sources 2>/dev/null || true)"
    [ -n "$mirror" ] || mirror="$(awk '$1=="deb" && $3=="bookworm" {print $2; exit}' \
                 /etc/apt/sources.list /etc/apt/sources.list.d/*.list 2>/dev/null || true)"
    [ -n "$mirror" ] || { log "cannot find the Debian mirror of the bookworm suite in /etc/apt"; exit 1; }
    echo "deb $mirror bookworm-backports main" >/etc/apt/sources.list.d/gtpfa-backports.list
  fi
  log "installing Mesa's Vulkan driver from bookworm-backports"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >&2
  apt-get install -y -qq -t bookworm-backports mesa-vulkan-drivers libvulkan1 >&2
  if ! probe; then
    log "SAPIEN still finds no rendering device; the probe says:"
    "$py" -m gtpfa_sapien.probe >&2 || true
    exit 1
  fi
fi
log "ok: $("$py" -m gtpfa_sapien.probe 2>/dev/null | tail -n1)"
echo "$py"
