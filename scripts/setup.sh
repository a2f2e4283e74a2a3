#!/usr/bin/env bash
# Puts MuJoCo 3.17.0 (from the PyPI wheel `mujoco==3.17.0`) into .mujoco/ of this
# checkout, where the build (.cargo/config.toml) and the binaries' rpath look for it.
# Idempotent: does nothing when the library is already there.
#
# --with-chromium also installs Debian's `chromium` (headless screenshots of report.html in
# the tests) when apt-get and root (or sudo) are available; otherwise it says so and the
# screenshot tests skip.
# --with-slurm likewise installs Debian's `slurm-wlm` and `munge`, for the test that runs a
# sharded run on a single-node Slurm cluster it starts on localhost (tests/it/slurm.rs).
set -euo pipefail

with_chromium=0
with_slurm=0
for arg in "$@"; do
  case "$arg" in
    --with-chromium) with_chromium=1 ;;
    --with-slurm) with_slurm=1 ;;
    *) echo "setup: unknown option $arg (known: --with-chromium, --with-slurm)" >&2; exit 2 ;;
  esac
done
apt_updated=0
# apt_install WHAT PACKAGES…: installs Debian packages when apt-get and root (or sudo) are
# there, or says why not (the tests that need them then skip).
apt_install() {
  local what="$1"; shift
  if ! command -v apt-get >/dev/null 2>&1; then
    echo "setup: no apt-get here; install $* yourself to run $what" >&2
    return 0
  fi
  local sudo=""
  if [ "$(id -u)" != 0 ]; then sudo="sudo -n"; fi
  echo "setup: installing $* with apt-get (for $what)"
  if [ "$apt_updated" = 0 ]; then
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get update -qq || true
    apt_updated=1
  fi
  if ! $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$@" >/dev/null; then
    echo "setup: could not install $*; $what will skip" >&2
  fi
}
if [ "$with_chromium" = 1 ]; then
  if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then
    echo "setup: chromium already installed"
  else
    apt_install "the report screenshot tests" chromium
  fi
fi
if [ "$with_slurm" = 1 ]; then
  if command -v sbatch >/dev/null 2>&1 && command -v slurmctld >/dev/null 2>&1 && command -v slurmd >/dev/null 2>&1 && command -v munged >/dev/null 2>&1; then
    echo "setup: slurm and munge already installed"
  else
    apt_install "the Slurm test" slurm-wlm munge
  fi
fi
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
version="3.17.0"
dest="$root/.mujoco"
lib="$dest/lib/libmujoco.so.$version"
python="${PYTHON:-python3}"

if [ -f "$lib" ] && [ -f "$dest/include/mujoco/mujoco.h" ]; then
  echo "setup: MuJoCo $version already in $dest"
  exit 0
fi
if ! command -v "$python" >/dev/null 2>&1; then
  echo "setup: python3 with pip is needed to fetch MuJoCo from PyPI (set PYTHON=... to choose one)" >&2
  exit 2
fi

tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
echo "setup: downloading the mujoco==$version wheel from PyPI"
"$python" -m pip download --quiet --no-deps --only-binary=:all: "mujoco==$version" -d "$tmp"
wheel="$(ls "$tmp"/mujoco-"$version"-*.whl | head -n 1)"
mkdir -p "$dest/lib"
# Unpack into the same folder under temporary names, then rename: an interrupted setup
# leaves either the old state or the complete library, never half a file.
"$python" - "$wheel" "$dest" "$version" <<'PY'
import sys, zipfile, os, shutil
wheel, dest, version = sys.argv[1:4]
libname = f"libmujoco.so.{version}"
found = False
with zipfile.ZipFile(wheel) as z:
    for name in z.namelist():
        if name == f"mujoco/{libname}":
            target = os.path.join(dest, "lib", libname)
            found = True
        elif name.startswith("mujoco/include/mujoco/") and not name.endswith("/"):
            target = os.path.join(dest, "include", name[len("mujoco/include/"):])
        else:
            continue
        os.makedirs(os.path.dirname(target), exist_ok=True)
        partial = target + ".partial"
        with z.open(name) as src, open(partial, "wb") as out:
            shutil.copyfileobj(src, out)
        os.replace(partial, target)
if not found:
    sys.exit(f"setup: the wheel {wheel} has no {libname}")
PY
echo "setup: MuJoCo $version installed in $dest"
