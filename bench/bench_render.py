"""Benchmark: images per second of Volumina's GLSL ray caster against what a user would
pick instead: VTK's CPU ray caster (vtkFixedPointVolumeRayCastMapper) and VTK's GPU ray
caster on the same OpenGL, with Volumina's NumPy reference as the floor. Same study (the
CT head), transfer function (ct-bone, shaded with the same Blinn-Phong coefficients and a
headlight), one-voxel step, trilinear, pixels read back every image; the headline view is
orthographic from the front filling the image, a 3/4 perspective view is a second row.

Each renderer runs in its own process (their OpenGL contexts stay apart); the rounds are
interleaved (every renderer once per round) and each figure is the median over rounds, so
a busy moment of the machine falls on all of them alike. Volumina's GPU figure is a batch
of --batch images (as the parameter assessment renders them); VTK renders one image per
Render() and reads it back.

    ./volumina.sh bench render [--rounds 3] [--sizes 128 256] [--json OUT] [--no-write-md]

vtk is a benchmark-only dependency (bench/requirements.txt; `./volumina.sh bench` installs it).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from measure import ROOT, replace_section  # noqa: E402

RENDERERS = ("volumina-gpu", "vtk-fixed", "vtk-gpu", "volumina-ref")
# vtkFixedPointVolumeRayCastMapper ends a ray when its remaining opacity, in 15-bit fixed point,
# falls below 0xff: 0.78 %. Volumina's default is 0.1 % (the reference's); both are timed.
VTK_TERMINATION = 0xFF / 2 ** 15
VIEWS = ("front", "three-quarter")


def _views(volume):
    """{view: (eye, target, up, projection, scale or fov)} in world mm, and the box."""
    import numpy as np
    zs, ys, xs = volume.shape
    corners = np.array([volume.index_to_world() @ np.array([z, y, x, 1.0])
                        for z in (-0.5, zs - 0.5) for y in (-0.5, ys - 0.5) for x in (-0.5, xs - 0.5)])[:, :3]
    centre = corners.mean(0)
    ext = corners.max(0) - corners.min(0)
    front = dict(eye=centre + np.array([0.0, -2000.0, 0.0]), target=centre, up=(0.0, 0.0, 1.0),
                 projection="ortho", scale_mm=float(max(ext[0], ext[2])) * 1.02)
    d = np.array([0.6, -1.0, 0.35])
    three = dict(eye=centre + d / np.linalg.norm(d) * 1.7 * float(np.linalg.norm(ext)), target=centre,
                 up=(0.0, 0.0, 1.0), projection="perspective", fov=0.6)
    return {"front": front, "three-quarter": three}


def child_volumina(renderer: str, sizes, batch: int, frames: int) -> dict:
    import bpy
    bpy.utils.expose_bundled_modules()
    import numpy as np

    from volumina.core import raycast as R
    from volumina.core.camera import Camera
    from volumina.core.io.samples import load_sample
    from volumina.core.transfer import preset
    volume = load_sample("ct-head")
    tf = preset("ct-bone")
    out = {}
    casters = {}
    if renderer == "volumina-gpu":
        from volumina.shaders.gpu_raycast import GPURayCaster, View
        casters = {"img_per_s": GPURayCaster(volume, tf=tf, model="shaded"),
                   "img_per_s_vtk_termination": GPURayCaster(volume, tf=tf, model="shaded",
                                                             early_termination=VTK_TERMINATION)}
    for view, spec in _views(volume).items():
        kw = {k: spec[k] for k in ("projection", "scale_mm", "fov") if k in spec}
        cam = Camera.look_at(spec["eye"], spec["target"], up=spec["up"], **kw)
        for size in sizes:
            row = out[f"{view}/{size}"] = {}
            ref = R.render(volume, cam, size, size, tf=tf, model="shaded").image if size == sizes[0] else None
            for metric, caster in casters.items():
                views = [View(cam) for _ in range(batch)]
                caster.render_batch(views[:2], size, size)                    # warm-up
                t = time.perf_counter()
                images = caster.render_batch(views, size, size)
                row[metric] = batch / (time.perf_counter() - t)
                if ref is not None:
                    d = np.abs(images[0] - ref)
                    row[metric.replace("img_per_s", "agree")] = [float(d.max()), float(d.mean())]
                if metric == "img_per_s":
                    _save(f"{renderer}_{view}_{size}", images[0], linear=True)
            if not casters:
                t = time.perf_counter()
                for _ in range(frames):
                    R.render(volume, cam, size, size, tf=tf, model="shaded")
                row["img_per_s"] = frames / (time.perf_counter() - t)
    return out


def child_vtk(renderer: str, sizes, frames: int) -> dict:
    import numpy as np
    import vtk
    from vtk.util import numpy_support

    from volumina.core.cast_settings import Shading
    from volumina.core.io.samples import load_sample
    from volumina.core.transfer import preset
    volume = load_sample("ct-head")
    tf, shading = preset("ct-bone"), Shading()
    zs, ys, xs = volume.shape
    image = vtk.vtkImageData()               # VTK's grid is (x, y, z) = the array's reversed axes
    image.SetDimensions(xs, ys, zs)
    image.SetSpacing(*reversed([float(s) for s in volume.spacing]))
    image.GetPointData().SetScalars(numpy_support.numpy_to_vtk(np.ascontiguousarray(volume.data).ravel(), deep=True))
    prop = vtk.vtkVolumeProperty()
    opacity, color = vtk.vtkPiecewiseFunction(), vtk.vtkColorTransferFunction()
    for x, a in tf.opacity_points:
        opacity.AddPoint(x, a)
    for x, rgb in tf.color_stops:
        color.AddRGBPoint(x, *rgb)
    prop.SetScalarOpacity(opacity)
    prop.SetColor(color)
    prop.SetScalarOpacityUnitDistance(1.0)      # opacity per mm, as Volumina's
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOn()
    prop.SetAmbient(shading.ambient)
    prop.SetDiffuse(shading.diffuse)
    prop.SetSpecular(shading.specular)
    prop.SetSpecularPower(shading.shininess)
    mapper = vtk.vtkFixedPointVolumeRayCastMapper() if renderer == "vtk-fixed" else vtk.vtkGPUVolumeRayCastMapper()
    mapper.SetInputData(image)
    mapper.SetAutoAdjustSampleDistances(0)
    mapper.SetSampleDistance(float(min(volume.spacing)))     # one voxel
    if renderer == "vtk-fixed":
        mapper.SetImageSampleDistance(1.0)
        mapper.SetNumberOfThreads(os.cpu_count() or 1)
    actor = vtk.vtkVolume()
    actor.SetMapper(mapper)
    actor.SetProperty(prop)
    # world mm (LPS) -> VTK's frame: index (z, y, x) scaled by the spacing, axes reversed
    to_index = np.linalg.inv(volume.index_to_world())

    def vtk_point(p):
        zyx = (to_index @ np.append(p, 1.0))[:3]
        return (zyx * np.asarray(volume.spacing))[::-1]

    out = {}
    for view, spec in _views(volume).items():
        for size in sizes:
            window = vtk.vtkRenderWindow()
            window.SetOffScreenRendering(1)
            window.SetSize(size, size)
            renderer_ = vtk.vtkRenderer()
            window.AddRenderer(renderer_)
            renderer_.AddVolume(actor)
            cam = renderer_.GetActiveCamera()
            eye, target = vtk_point(spec["eye"]), vtk_point(spec["target"])
            up = vtk_point(spec["target"] + np.asarray(spec["up"])) - target
            cam.SetFocalPoint(*target)
            cam.SetPosition(*eye)
            cam.SetViewUp(*up)
            if spec["projection"] == "ortho":
                cam.ParallelProjectionOn()
                cam.SetParallelScale(spec["scale_mm"] / 2)
            else:
                cam.SetViewAngle(np.degrees(spec["fov"]))
            renderer_.ResetCameraClippingRange()
            pixels = vtk.vtkUnsignedCharArray()
            for _ in range(2):                                   # warm-up
                window.Render()
            t = time.perf_counter()
            for _ in range(frames):
                window.Render()
                window.GetRGBACharPixelData(0, 0, size - 1, size - 1, 0, pixels)
            out[f"{view}/{size}"] = {"img_per_s": frames / (time.perf_counter() - t)}
            _save(f"{renderer}_{view}_{size}",
                  numpy_support.vtk_to_numpy(pixels).reshape(size, size, 4)[::-1].astype(np.float32) / 255)
            window.Finalize()
    return out


def _save(name: str, rgba, linear: bool = False) -> None:
    """Each renderer's image, opaque on black, to look at: VOLUMINA_BENCH_IMAGES=folder."""
    folder = os.environ.get("VOLUMINA_BENCH_IMAGES")
    if folder:
        import numpy as np

        from volumina.core.io.png import write_png
        rgb = rgba[..., :3] if linear else rgba[..., :3] ** 2.2     # (VTK's bytes are display values)
        write_png(os.path.join(folder, f"{name}.png"), np.clip(rgb, 0, 1).astype(np.float32))


def run_child(renderer: str, args) -> dict:
    with tempfile.NamedTemporaryFile("r", suffix=".json") as result:
        cmd = [sys.executable, os.path.abspath(__file__), "--child", renderer, "--result", result.name,
               "--sizes", *map(str, args.sizes), "--batch", str(args.batch), "--frames", str(args.frames)]
        subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return json.load(result)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--frames", type=int, default=10, help="images per timing for VTK")
    ap.add_argument("--sizes", type=int, nargs="+", default=[128, 256])
    ap.add_argument("--json", metavar="OUT")
    ap.add_argument("--no-write-md", action="store_true")
    ap.add_argument("--child")
    ap.add_argument("--result")
    args = ap.parse_args()
    sys.path.insert(0, ROOT)
    if args.child:
        frames = 1 if args.child == "volumina-ref" else args.frames
        res = (child_vtk(args.child, args.sizes, frames) if args.child.startswith("vtk")
               else child_volumina(args.child, args.sizes, args.batch, frames))
        with open(args.result, "w") as f:
            json.dump(res, f)
        return
    runs = {r: [] for r in RENDERERS}
    for k in range(args.rounds):
        for r in RENDERERS:
            runs[r].append(run_child(r, args))
            print(f"round {k + 1}: {r} " + ", ".join(f"{key} {v['img_per_s']:.2f} img/s"
                                                     for key, v in runs[r][-1].items()), flush=True)
    def median(r, key, metric="img_per_s"):
        return statistics.median(run[key][metric] for run in runs[r])

    keys = list(runs["volumina-gpu"][0])
    med = {r: {key: median(r, key) for key in keys} for r in RENDERERS}
    early = {key: median("volumina-gpu", key, "img_per_s_vtk_termination") for key in keys}
    front = runs["volumina-gpu"][0][f"front/{args.sizes[0]}"]
    agree, agree_vtk = front["agree"], front["agree_vtk_termination"]
    rows = [{"renderer": r, "view": key.split("/")[0], "size": int(key.split("/")[1]), "img_per_s": v}
            for r in RENDERERS for key, v in med[r].items()]
    rows += [{"renderer": "volumina-gpu", "termination": VTK_TERMINATION, "view": key.split("/")[0],
              "size": int(key.split("/")[1]), "img_per_s": v} for key, v in early.items()]
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "rounds": args.rounds, "cores": os.cpu_count(),
                       "gpu_vs_reference_front": {"max": agree[0], "mean": agree[1]},
                       "gpu_vtk_termination_vs_reference_front": {"max": agree_vtk[0], "mean": agree_vtk[1]}},
                      f, indent=1)
    lines = [f"CT head 256x256x108 (int16), ct-bone, shaded (Blinn-Phong 0.1/0.9/0.2, power 20, headlight), "
             f"one-voxel step, trilinear, pixels read back every image; {os.cpu_count()} cores, Mesa llvmpipe "
             f"(software OpenGL) for both GPU casters. Median of {args.rounds} interleaved rounds, each renderer "
             f"in its own process, run {time.strftime('%Y-%m-%d')}. Volumina GPU = batch of {args.batch}; VTK "
             f"{_vtk_version()} renders and reads back one image per Render().", "",
             "| view | image | Volumina GPU (rays end at 0.1 %) | Volumina GPU, rays end at 0.78 % like VTK's "
             "| VTK fixed-point (CPU) | VTK GPU | Volumina NumPy reference | Volumina GPU / VTK fixed-point: "
             "0.1 % / 0.78 % | Volumina GPU / VTK GPU |",
             "|---|---|---|---|---|---|---|---|---|"]
    for view in VIEWS:
        for size in args.sizes:
            key = f"{view}/{size}"
            g, f_, vg, ref = (med[r][key] for r in ("volumina-gpu", "vtk-fixed", "vtk-gpu", "volumina-ref"))
            name = "front, orthographic (headline)" if view == "front" else "3/4, perspective"
            lines.append(f"| {name} | {size}x{size} | {g:.1f} img/s | {early[key]:.1f} | {f_:.1f} | {vg:.1f} | "
                         f"{ref:.2f} | {g / f_:.2f}x / {early[key] / f_:.2f}x | {g / vg:.1f}x |")
    lines += ["", f"Volumina GPU against the NumPy reference on the front view at {args.sizes[0]} px, largest / "
              f"mean pixel difference (RGBA in [0, 1]): {agree[0]:.1e} / {agree[1]:.1e} at its default "
              f"termination, {agree_vtk[0]:.1e} / {agree_vtk[1]:.1e} ending rays at VTK's 0.78 %. VTK's "
              "fixed-point caster also quantizes (15-bit opacities, encoded normals, tables per scalar "
              "value); its image is darker than Volumina's at the same coefficients."]
    body = "\n".join(lines)
    print(body)
    if not args.no_write_md:
        replace_section(os.path.join(ROOT, "BENCHMARKS.md"), "Ray casting (images per second)", body)


def _vtk_version() -> str:
    try:
        out = subprocess.run([sys.executable, "-c", "import vtk; print(vtk.vtkVersion.GetVTKVersion())"],
                             capture_output=True, text=True, check=True)
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "?"


if __name__ == "__main__":
    main()
