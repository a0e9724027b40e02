#!/usr/bin/env bash
# Install DECface and what it needs on a fresh Debian/Ubuntu machine (root or sudo).
# Usage: bash scripts/setup.sh [--test]
#
# Works on a stock system: where there is no python3 at all (a minimal image) it installs
# Debian's/Ubuntu's with apt.  The package goes into the Python that runs this script when that
# Python has pip and may install into itself; where it has no pip or is "externally managed"
# (PEP 668: a stock Debian 12 / Ubuntu 24.04 python3), into a virtual environment in .venv
# instead (python3-venv is installed for it when missing), with `decface` linked into
# /usr/local/bin (or ~/.local/bin without root) so the README's commands work as written.
# scripts/test.sh uses whichever Python this chose (recorded in .venv-python).
# DECFACE_VENV=1 makes it use .venv even where the system Python could install.
# PYTHON=/path/to/python picks the Python (default: python3 on PATH).
set -euo pipefail
cd "$(dirname "$0")/.."
SUDO=""
if [ "$(id -u)" != 0 ] && command -v sudo >/dev/null; then SUDO=sudo; fi
# libportaudio2: the sound card (PortAudio, through sounddevice)
pkgs="libportaudio2 libpulse0"
if [ "${1:-}" = "--test" ]; then
  # PulseAudio (reached by PortAudio through the ALSA pulse plugin of libasound2-plugins) gives
  # the sound-card tests a real-time virtual device;
  # Xvfb and xdotool run the Tk window test; espeak-ng and flite are the other TTS engines
  # the engine tests speak with (decface ttsd --engine, decface render --engine); git lists
  # the tracked files for the repository test; chromium is the browser the web page's tests
  # drive (through Playwright, which downloads no browser of its own); iproute2 makes the
  # network namespace a "remote" page is played from; nodejs runs the web page's own modules
  # against the Python that feeds them; libatomic1 is what Playwright's own node driver links
  # (a minimal Debian lacks it: the driver then fails to start).
  pkgs="$pkgs pulseaudio pulseaudio-utils libasound2-plugins xvfb xauth xdotool espeak-ng flite git"
  pkgs="$pkgs chromium iproute2 nodejs libatomic1"
fi
PY=${PYTHON:-python3}
apt_updated=""
apt_install() {
  command -v apt-get >/dev/null || return 0
  local missing=""
  for p in "$@"; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
  if [ -n "$missing" ]; then
    if [ -z "$apt_updated" ]; then $SUDO apt-get update -qq; apt_updated=1; fi
    # shellcheck disable=SC2086  # one word per package
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends \
      $missing >/dev/null
  fi
}
die() { echo "setup: $*" >&2; exit 1; }
# numba compiles the synthesizer's and the renderer's loops the first time they run (25-45 s
# on a loaded 2-core machine) and caches the machine code: beside the modules, in the user's
# ~/.cache/numba where that folder is read-only, or in NUMBA_CACHE_DIR.  Compile them now, then
# check from another folder, in a new process, that the cache is found, so that a user's first
# `decface render` or `decface batch` does not wait.
warm() {
  local py=$1
  echo "setup: compiling the synthesizer and the renderer (numba; once, up to a minute)" >&2
  "$py" -m facesynth.warmup
  if ! (cd / && "$py" -m facesynth.warmup --check); then
    echo "setup: warning: each new process will compile the renderer again (see above)" >&2
  fi
  # root through sudo: the user who asked cannot write root's cache folders, so numba uses
  # theirs (~/.cache/numba); fill it too
  if [ "$(id -u)" = 0 ] && [ -n "${SUDO_USER:-}" ] && [ "$SUDO_USER" != root ]; then
    (cd / && sudo -u "$SUDO_USER" -H "$py" -m facesynth.warmup) \
      || echo "setup: warning: could not warm $SUDO_USER's numba cache" >&2
  fi
}

if ! command -v "$PY" >/dev/null; then
  [ -z "${PYTHON:-}" ] || die "PYTHON=$PYTHON is not a command"
  command -v apt-get >/dev/null || die "no python3 here; install Python 3.11 or newer first"
  echo "setup: no python3 here; installing the system's with apt" >&2
  pkgs="$pkgs python3"
fi
# shellcheck disable=SC2086
apt_install $pkgs
$PY -c 'import sys; sys.exit(sys.version_info < (3, 11))' \
  || die "$($PY -V 2>&1) is too old: DECface needs Python 3.11 or newer (PYTHON=... picks another)"
# the face window (decface face / up on a display) needs tkinter, a separate package on Debian
if ! $PY -c 'import tkinter' >/dev/null 2>&1; then
  apt_install python3-tk
  $PY -c 'import tkinter' >/dev/null 2>&1 \
    || echo "setup: $PY has no tkinter; decface face and up will run headless only" >&2
fi

extras="."
if [ "${1:-}" = "--test" ]; then extras=".[test,bench,align,faces,neural]"; fi

# May this Python's pip install into it?  Not where it has no pip, nor where the distribution
# marks it externally managed (PEP 668) and it is not itself a virtual environment.
managed=$($PY -c 'import os, sys, sysconfig
venv = sys.prefix != sys.base_prefix
marker = os.path.join(sysconfig.get_path("stdlib"), "EXTERNALLY-MANAGED")
print(int(not venv and os.path.exists(marker)))')
if [ -z "${DECFACE_VENV:-}" ] && [ "$managed" = 0 ] && $PY -m pip --version >/dev/null 2>&1; then
  $PY -m pip install -q -e "$extras"
  $PY -c 'import sys; print(sys.executable)' > .venv-python
  warm "$($PY -c 'import sys; print(sys.executable)')"
  exit 0
fi

if [ "$managed" = 1 ]; then
  why="it is externally managed (PEP 668)"
elif [ -n "${DECFACE_VENV:-}" ]; then
  why="DECFACE_VENV is set"
else
  why="it has no pip"
fi
echo "setup: not installing into $($PY -c 'import sys; print(sys.executable)') ($why);" \
     "using a virtual environment in .venv" >&2
if ! $PY -c 'import venv, ensurepip' >/dev/null 2>&1; then
  ver=$($PY -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')
  apt_install "python$ver-venv" 2>/dev/null || apt_install python3-venv
  $PY -c 'import venv, ensurepip' >/dev/null 2>&1 \
    || die "$PY cannot make a virtual environment (install python3-venv)"
fi
# a .venv left without pip (made before python3-venv was there) is made again
if ! { [ -x .venv/bin/python ] && .venv/bin/python -m pip --version >/dev/null 2>&1; }; then
  rm -rf .venv
  $PY -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip >/dev/null 2>&1 || true
.venv/bin/python -m pip install -q -e "$extras"
echo "$PWD/.venv/bin/python" > .venv-python
warm "$PWD/.venv/bin/python"
bindir=/usr/local/bin
if [ ! -w "$bindir" ] && [ -z "$SUDO" ]; then bindir="$HOME/.local/bin"; mkdir -p "$bindir"; fi
$SUDO ln -sf "$PWD/.venv/bin/decface" "$bindir/decface"
if [ "$(command -v decface)" != "$bindir/decface" ]; then
  echo "setup: decface is in $bindir, which is not first on your PATH" \
       "(found: $(command -v decface || echo nothing))" >&2
fi
