"""Regenerate the vehicle picture the README shows: the MuJoCo twin's vehicle
(mjcf/scene.xml) rendered offscreen with ``mujoco.Renderer``, into
docs/figures/vehicle.png.

    python docs/make_pictures.py [--out PATH] [--width W] [--height H] [--no-axes]

The picture is the vehicle at rest (qpos0: body FLU = world, z up) seen from
above, ahead and a little to port, so that all six thrusters show; an orange arrow on each
thruster is its thrust axis (the direction a positive command pushes the
vehicle), labelled F1–F6 as in the allocation matrix. Offscreen OpenGL needs
no display: ``MUJOCO_GL=egl`` is the default set here (``osmesa`` also works
where libOSMesa is installed).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402  (after MUJOCO_GL: it picks the OpenGL backend on import)
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "mjcf" / "scene.xml"
OUT = ROOT / "docs" / "figures" / "vehicle.png"

# Free camera: look-at point (world, m), distance (m), azimuth and elevation
# (deg; MuJoCo's convention: azimuth about world z, 180 = looking aft from
# ahead, elevation negative = from above), vertical field of view (deg), and
# the extent (m) the near/far planes and the shadow map scale with.
CAMERA = {"lookat": (0.0, 0.0, -0.01), "distance": 1.1, "azimuth": 190.0, "elevation": -58.0,
          "fovy": 30.0, "extent": 1.0}
ARROW_LENGTH = 0.09  # m, from the duct's front face
ARROW_RGBA = (1.0, 0.5, 0.0, 1.0)


def _thrust_arrows(model: mujoco.MjModel, data: mujoco.MjData, scene: mujoco.MjvScene) -> None:
    """Append one arrow per thruster site to ``scene``: along the site's x (the
    thrust axis, world frame), starting 0.03 m ahead of the site."""
    for i in range(model.nu):
        if model.actuator_trntype[i] != mujoco.mjtTrn.mjTRN_SITE:
            continue
        if scene.ngeom >= scene.maxgeom:
            raise RuntimeError("scene full: raise max_geom of the Renderer")
        sid = model.actuator_trnid[i, 0]
        axis = data.site_xmat[sid].reshape(3, 3)[:, 0]
        start = data.site_xpos[sid] + 0.03 * axis
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                            np.array(ARROW_RGBA, dtype=np.float32))
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, 0.006, start, start + ARROW_LENGTH * axis)
        geom.label = model.actuator(i).name
        scene.ngeom += 1


def render_vehicle(path: str | Path = OUT, width: int = 1280, height: int = 960, axes: bool = True,
                   scene_xml: str | Path = SCENE, camera: dict | None = None, seabed: bool = False) -> Path:
    """Render the vehicle of ``scene_xml`` at qpos0 to the PNG ``path`` (pixels
    ``width`` × ``height``), with the thrust-axis arrows if ``axes``; ``camera``
    overrides keys of ``CAMERA``; the seabed (geom group 0) 30 m below is
    left out unless ``seabed``. Returns the path written."""
    settings = {**CAMERA, **(camera or {})}
    model = mujoco.MjModel.from_xml_path(str(scene_xml))
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    model.vis.global_.fovy = settings["fovy"]
    # The seabed 30 m down makes the scene's extent 30 m, and a directional
    # light's shadow map spans ± that (1.5 cm texels, speckled shadows on the
    # vehicle); sized to the vehicle instead (visual only: near/far planes,
    # shadow map).
    model.stat.extent = settings["extent"]
    model.stat.center[:] = settings["lookat"]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = settings["lookat"]
    cam.distance, cam.azimuth, cam.elevation = settings["distance"], settings["azimuth"], settings["elevation"]
    opt = mujoco.MjvOption()
    opt.geomgroup[0] = seabed
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        renderer.update_scene(data, camera=cam, scene_option=opt)
        if axes:
            _thrust_arrows(model, data, renderer.scene)
        pixels = renderer.render()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(pixels).save(path, optimize=True)
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT, help="PNG to write (default docs/figures/vehicle.png)")
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=960)
    ap.add_argument("--no-axes", action="store_true", help="leave out the thrust-axis arrows and labels")
    args = ap.parse_args()
    print(render_vehicle(args.out, args.width, args.height, axes=not args.no_axes))


if __name__ == "__main__":
    main()
