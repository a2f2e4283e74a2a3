#!/usr/bin/env python3
"""Render a scene written by `pipeline scene` to a PNG, headless.

    pip install mujoco==3.17.0 && apt-get install libosmesa6    # once
    MUJOCO_GL=osmesa python3 scripts/render_scene.py scenes/mug.xml docs/scene_mug.png

The scene is shown in its first keyframe (the hands' open pose). Writes the PNG with the
standard library only (no Pillow needed).
"""
import argparse
import struct
import sys
import zlib


def write_png(pixels, path):
    height, width, _ = pixels.shape
    raw = b"".join(b"\x00" + pixels[row].tobytes() for row in range(height))

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    with open(path, "wb") as out:
        out.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scene", help="MJCF file written by `pipeline scene`")
    parser.add_argument("png", help="output PNG")
    parser.add_argument("--azimuth", type=float, default=60.0)
    parser.add_argument("--elevation", type=float, default=-25.0)
    parser.add_argument("--distance", type=float, default=0.6)
    args = parser.parse_args()
    try:
        import mujoco
    except ImportError:
        sys.exit("render_scene: needs the Python package mujoco (pip install mujoco==3.17.0)")
    model = mujoco.MjModel.from_xml_path(args.scene)
    data = mujoco.MjData(model)
    if model.nkey > 0:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    renderer = mujoco.Renderer(model, 480, 640)
    camera = mujoco.MjvCamera()
    camera.lookat[:] = [0.0, 0.0, 0.0]
    camera.distance = args.distance
    camera.azimuth = args.azimuth
    camera.elevation = args.elevation
    renderer.update_scene(data, camera)
    write_png(renderer.render(), args.png)
    print(f"render_scene: {args.scene} -> {args.png}")


if __name__ == "__main__":
    main()
