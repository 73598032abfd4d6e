"""Lean anchors: the plainest prepared programs that draw the benchmark's image.

    .venv/bin/python benchmarks/lean_anchors.py [--runs N]

What `phongref bench` measures phongref's rasterizer against. Each anchor is prepared once for
one scene (one mesh, one point light, one material: the bench's icosphere) and its ``render()``
draws one frame and reads it back to numpy:

- :class:`LeanPyrender`: one Phong GLSL vertex/fragment pair (the scene's light, material and
  eye compiled in as constants) drawn by pyrender in an OSMesa context *in this process*, back
  faces culled, colour (and pyrender's depth) read back.
- :class:`LeanMitsuba`: one ``ray_intersect`` per pixel centre and the Phong model evaluated at
  the hit (``si.p``, ``si.sh_frame.n``), clamped, read back as one tensor.

Both do no more than the image needs (they are at least as lean as the programs that measured
the speed issue's table). The bench checks, in the same run, that each produces the same image
as the rasterizer (SSIM ≥ 0.999): a fast anchor that draws something else would be no anchor.
"""

from __future__ import annotations

import os
import tempfile

import numpy as np

__all__ = ["LeanPyrender", "LeanMitsuba", "ANCHORS", "lean_inputs"]

VERT = """#version 330 core
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
uniform mat4 M; uniform mat4 V; uniform mat4 P;
out vec3 fp; out vec3 fn;
void main() {
    vec4 wp = M * vec4(position, 1.0);
    fp = wp.xyz; fn = mat3(M) * normal;
    gl_Position = P * V * wp;
}
"""

FRAG = """#version 330 core
in vec3 fp; in vec3 fn; out vec4 frag_color;
void main() {
    vec3 n = normalize(fn);
    vec3 l = normalize(vec3(%(light)s) - fp);
    vec3 v = normalize(vec3(%(eye)s) - fp);
    float d = dot(n, l);
    float s = d > 0.0 ? pow(max(dot(v, 2.0 * d * n - l), 0.0), %(alpha)s) : 0.0;
    frag_color = vec4(vec3(%(ka)s) + vec3(%(kd)s) * max(d, 0.0) + vec3(%(ks)s) * s, 1.0);
}
"""


def lean_inputs(scene):
    """What a lean anchor needs from a one-object, one-point-light phongref scene (world space).

    Returns a dict: vertices, faces, normals (unit vertex normals), eye, light, ka, kd, ks
    (material × light products), alpha, and the camera.
    """
    from phongref.geometry import assemble, requirements

    if len(scene.objects) != 1 or len(scene.lights) != 1 or scene.lights[0].kind != "point":
        raise ValueError("a lean anchor draws one object lit by one point light")
    if scene.render.shading != "phong" or scene.render.ssaa != 1:
        raise ValueError("a lean anchor draws Phong shading at one sample per pixel")
    geo = assemble(scene, requirements(scene))
    L, m = scene.lights[0], scene.objects[0].material
    return {
        "vertices": geo.vertices.astype(np.float32), "faces": geo.faces.astype(np.uint32),
        "normals": geo.normals.astype(np.float32), "camera": scene.camera,
        "eye": np.asarray(scene.camera.eye, dtype=np.float64), "light": np.asarray(L.position, dtype=np.float64),
        "ka": np.multiply(m.ambient, L.ambient), "kd": np.multiply(m.diffuse, L.diffuse),
        "ks": np.multiply(m.specular, L.specular), "alpha": float(m.shininess),
    }


def _glsl_vec(v) -> str:
    return ", ".join(f"{float(x):.9g}" for x in v)


class LeanPyrender:
    """One Phong GLSL pair in pyrender's OSMesa context, in-process; prepared once."""

    name = "lean-pyrender"

    def __init__(self, scene):
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
        import pyrender
        from pyrender.shader_program import ShaderProgramCache

        from phongref.camera import view_matrix

        d = lean_inputs(scene)
        cam = d["camera"]
        self._dir = tempfile.TemporaryDirectory(prefix="phongref-lean-gl")
        with open(os.path.join(self._dir.name, "lean.vert"), "w") as f:
            f.write(VERT)
        with open(os.path.join(self._dir.name, "lean.frag"), "w") as f:
            f.write(FRAG % {"light": _glsl_vec(d["light"]), "eye": _glsl_vec(d["eye"]), "ka": _glsl_vec(d["ka"]),
                            "kd": _glsl_vec(d["kd"]), "ks": _glsl_vec(d["ks"]), "alpha": f"{d['alpha']:.9g}"})

        class _Cache(ShaderProgramCache):  # every draw uses the one lean program
            def get_program(self, vertex_shader, fragment_shader, geometry_shader=None, defines=None):
                return super().get_program("lean.vert", "lean.frag", None, defines)

        prim = pyrender.Primitive(positions=d["vertices"], normals=d["normals"], indices=d["faces"])
        self._scene = pyrender.Scene(bg_color=[*scene.render.background, 1.0], ambient_light=[0, 0, 0])
        self._scene.add(pyrender.Mesh([prim]))
        camera = pyrender.PerspectiveCamera(yfov=np.radians(cam.fov_y), znear=cam.near, zfar=cam.far,
                                            aspectRatio=cam.aspect)
        self._scene.add(camera, pose=np.linalg.inv(view_matrix(cam)))
        self._r = pyrender.OffscreenRenderer(cam.width, cam.height)
        self._r._renderer._program_cache = _Cache(shader_dir=self._dir.name)
        self._flags = pyrender.RenderFlags.NONE

    def render(self) -> np.ndarray:
        colour, _ = self._r.render(self._scene, flags=self._flags)
        return colour.astype(np.float32) * (1.0 / 255.0)

    def close(self) -> None:
        self._r.delete()
        self._dir.cleanup()


class LeanMitsuba:
    """One ``ray_intersect`` per pixel centre, the model at the hit; BVH and sensor built once."""

    name = "lean-mitsuba"

    def __init__(self, scene):
        import drjit as dr
        import mitsuba as mi

        if mi.variant() is None:
            mi.set_variant("cuda_ad_rgb" if os.environ.get("PHONGREF_DEVICE") == "cuda" else "llvm_ad_rgb")
        d = lean_inputs(scene)
        cam = d["camera"]
        mesh = mi.Mesh("lean", len(d["vertices"]), len(d["faces"]), has_vertex_normals=True)
        p = mi.traverse(mesh)
        p["vertex_positions"] = mi.Float(d["vertices"].ravel())
        p["faces"] = mi.UInt32(d["faces"].ravel())
        p["vertex_normals"] = mi.Float(d["normals"].ravel())
        p.update()
        self._scene = mi.load_dict({"type": "scene", "m": mesh})
        self._sensor = mi.load_dict({
            "type": "perspective", "fov": cam.fov_y, "fov_axis": "y", "near_clip": cam.near, "far_clip": cam.far,
            "to_world": mi.ScalarTransform4f().look_at(origin=list(cam.eye), target=list(cam.target),
                                                       up=list(cam.up)),
            "film": {"type": "hdrfilm", "width": cam.width, "height": cam.height}})
        # constants as Python floats: literals in the kernel, as a hand-written program has them
        self._c = {k: [float(x) for x in np.ravel(d[k])] for k in ("light", "eye", "ka", "kd", "ks")}
        self._alpha = d["alpha"]
        self._mi, self._dr = mi, dr
        self._w, self._h = cam.width, cam.height

    def render(self) -> np.ndarray:
        mi, dr, c, w, h = self._mi, self._dr, self._c, self._w, self._h
        idx = dr.arange(mi.UInt32, w * h)
        y = idx // w
        x = idx - y * w
        pos = mi.Point2f((mi.Float(x) + 0.5) / w, (mi.Float(y) + 0.5) / h)
        ray, _ = self._sensor.sample_ray(0.0, 0.0, pos, mi.Point2f(0.5))
        si = self._scene.ray_intersect(ray)
        n, p = si.sh_frame.n, si.p
        l = dr.normalize(mi.Point3f(*c["light"]) - p)
        v = dr.normalize(mi.Point3f(*c["eye"]) - p)
        ndl = dr.dot(n, l)
        s = dr.select(ndl > 0, dr.power(dr.maximum(dr.dot(v, 2 * ndl * n - l), 0), self._alpha), 0)
        rgb = mi.Color3f(*c["ka"]) + mi.Color3f(*c["kd"]) * dr.maximum(ndl, 0) + mi.Color3f(*c["ks"]) * s
        rgb = dr.select(si.is_valid(), dr.clip(rgb, 0.0, 1.0), 0.0)
        return np.array(mi.TensorXf(dr.ravel(rgb), shape=(h, w, 3)))

    def close(self) -> None:
        pass


#: name -> class; each takes a scene and has ``render() -> [H, W, 3] float32`` and ``close()``.
ANCHORS = {LeanPyrender.name: LeanPyrender, LeanMitsuba.name: LeanMitsuba}


def main() -> None:
    """Each lean anchor's warm frame and its SSIM against phongref's raster frame, per grid cell."""
    import argparse
    import statistics
    import time

    from phongref import render
    from phongref.bench import sphere_scene
    from phongref.metrics import ssim

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    print(f"{'triangles':>10} {'pixels':>7} " + " ".join(f"{n + ' ms':>16} {'SSIM':>7}" for n in ANCHORS))
    for sub in (3, 5, 7):
        for size in (512, 1024):
            scene = sphere_scene(sub, size)
            raster = render(scene)
            cols = []
            for cls in ANCHORS.values():
                anchor = cls(scene)
                image = anchor.render()
                times = []
                for _ in range(args.runs):
                    t = time.perf_counter()
                    anchor.render()
                    times.append(time.perf_counter() - t)
                anchor.close()
                cols.append(f"{1000 * statistics.median(times):>16.1f} {ssim(image, raster):>7.4f}")
            print(f"{20 * 4 ** sub:>10} {size:>6}² " + " ".join(cols), flush=True)


if __name__ == "__main__":
    main()
