"""Pack Gymnasium-Robotics' code and its Fetch assets (MIT) as a small wheel in .whl/, for the lent
GPU machine.

The full gymnasium-robotics wheel (25 MB, mostly the meshes of its other robots) does not fit the
64 MiB that travels with the working tree beside the other wheels.  The Fetch envs read only its
Fetch assets (``aac_jax.envs.fetch_model.asset_dir`` locates the package without importing it),
and the validation's reference runs its own Fetch envs, which need its Python code as well.  This
writes ``.whl/gymnasium_robotics-<version>+fetch-py3-none-any.whl`` holding the installed package's
Python modules and its Fetch XMLs, meshes and textures under the package's own paths, and removes
any other gymnasium-robotics wheel from .whl/.  Its ``import`` also needs pettingzoo, imageio,
jinja2 and markupsafe (DEVELOPERS.md, "GPU runs").  Run it here, after filling .whl/:

    python experiments/device_fetch_assets.py
"""

from __future__ import annotations

import base64
import glob
import hashlib
import importlib.metadata
import importlib.util
import os
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PARTS = ("envs/assets/fetch", "envs/assets/stls/fetch", "envs/assets/textures")


def _record_line(name: str, data: bytes) -> str:
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"{name},sha256={digest},{len(data)}"


def main() -> None:
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.origin:
        raise SystemExit("gymnasium-robotics is not installed here: make install installs it")
    package = os.path.dirname(spec.origin)
    version = importlib.metadata.version("gymnasium-robotics")
    tag = f"{version}+fetch"
    info = f"gymnasium_robotics-{tag}.dist-info"
    files = {}
    for path in sorted(glob.glob(os.path.join(package, "**", "*.py"), recursive=True)):
        with open(path, "rb") as f:
            files[os.path.relpath(path, os.path.dirname(package)).replace(os.sep, "/")] = f.read()
    for part in PARTS:
        for path in sorted(glob.glob(os.path.join(package, part, "*"))):
            with open(path, "rb") as f:
                files[os.path.relpath(path, os.path.dirname(package)).replace(os.sep, "/")] = f.read()
    licence = os.path.join(os.path.dirname(package), f"gymnasium_robotics-{version}.dist-info", "licenses", "LICENSE")
    if os.path.exists(licence):
        with open(licence, "rb") as f:
            files[f"{info}/licenses/LICENSE"] = f.read()
    files[f"{info}/METADATA"] = f"Metadata-Version: 2.1\nName: gymnasium-robotics\nVersion: {tag}\n".encode()
    files[f"{info}/WHEEL"] = b"Wheel-Version: 1.0\nGenerator: aac-jax\nRoot-Is-Purelib: true\nTag: py3-none-any\n"
    record = [_record_line(name, data) for name, data in files.items()] + [f"{info}/RECORD,,"]
    files[f"{info}/RECORD"] = ("\n".join(record) + "\n").encode()
    folder = os.path.join(ROOT, ".whl")
    os.makedirs(folder, exist_ok=True)
    for full in glob.glob(os.path.join(folder, "gymnasium_robotics-*.whl")):
        os.remove(full)
    out = os.path.join(folder, f"gymnasium_robotics-{tag}-py3-none-any.whl")
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as wheel:
        for name, data in files.items():
            wheel.writestr(name, data)
    print(f"wrote {out} ({os.path.getsize(out) / 2**20:.1f} MiB, {len(files)} files)")


if __name__ == "__main__":
    main()
