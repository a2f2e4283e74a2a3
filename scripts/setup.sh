#!/usr/bin/env bash
# Puts MuJoCo 3.17.0 (from the PyPI wheel `mujoco==3.17.0`) into .mujoco/ of this
# checkout, where the build (.cargo/config.toml) and the binaries' rpath look for it.
# Idempotent: does nothing when the library is already there.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
version="3.17.0"
dest="$root/.mujoco"
lib="$dest/lib/libmujoco.so.$version"
python="${PYTHON:-python3}"

if [ -f "$lib" ] && [ -e "$dest/lib/libmujoco.so" ]; then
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
rm -rf "$dest.partial"
mkdir -p "$dest.partial/lib" "$dest.partial/include"
"$python" - "$wheel" "$dest.partial" "$version" <<'PY'
import sys, zipfile, os, shutil
wheel, dest, version = sys.argv[1:4]
with zipfile.ZipFile(wheel) as z:
    for name in z.namelist():
        if name == f"mujoco/libmujoco.so.{version}":
            target = os.path.join(dest, "lib", os.path.basename(name))
        elif name.startswith("mujoco/include/mujoco/") and not name.endswith("/"):
            target = os.path.join(dest, "include", name[len("mujoco/include/"):])
        else:
            continue
        os.makedirs(os.path.dirname(target), exist_ok=True)
        with z.open(name) as src, open(target, "wb") as out:
            shutil.copyfileobj(src, out)
if not os.path.exists(os.path.join(dest, "lib", f"libmujoco.so.{version}")):
    sys.exit(f"setup: the wheel {wheel} has no libmujoco.so.{version}")
PY
# The wheel ships only the versioned name; the linker wants the plain one.
ln -sf "libmujoco.so.$version" "$dest.partial/lib/libmujoco.so"
rm -rf "$dest"
mv "$dest.partial" "$dest"
echo "setup: MuJoCo $version installed in $dest"
