"""The OpenGL worker process: pyrender on Mesa OSMesa running phongref's GLSL.

Runs in a child process (see :mod:`phongref.references.opengl`): it receives
plain numpy payloads over a pipe, keeps one ``OffscreenRenderer`` per image size,
and answers ``("ok", uint8 image)`` or ``("error", message)``. It imports no Dr.Jit.
"""

from __future__ import annotations

import os
import pickle
import sys
import tempfile
import time
import traceback
from importlib import resources


def _prepare_shader_dir() -> str:
    """Write each shader as '#version 330 core' + model.glsl + its body into a temporary folder."""
    src = resources.files("phongref") / "shaders"
    model = (src / "model.glsl").read_text()
    out = tempfile.mkdtemp(prefix="phongref-glsl-")
    for entry in src.iterdir():
        if entry.name.endswith((".vert", ".frag")):
            body = entry.read_text()
            with open(os.path.join(out, entry.name), "w") as f:
                f.write("#version 330 core\n" + model + "\n" + body)
    return out


class _Pipe:
    """Length-prefixed pickles over two file objects (the protocol with the parent)."""

    def __init__(self, rfile, wfile):
        self.rfile, self.wfile = rfile, wfile

    def recv(self):
        head = self.rfile.read(8)
        if len(head) < 8:
            raise EOFError
        size = int.from_bytes(head, "little")
        return pickle.loads(self.rfile.read(size))

    def send(self, obj):
        data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
        self.wfile.write(len(data).to_bytes(8, "little") + data)
        self.wfile.flush()


def _serve(conn) -> None:
    os.environ["PYOPENGL_PLATFORM"] = "osmesa"
    import numpy as np

    if not hasattr(np, "infty"):  # pyrender's Mesh.bounds still uses np.infty (removed in numpy 2)
        np.infty = np.inf
    import pyrender
    from pyrender.shader_program import ShaderProgramCache

    shader_dir = _prepare_shader_dir()
    state = {"renderer": None, "size": None, "payload": None}

    class Cache(ShaderProgramCache):
        """Every mesh program pyrender asks for becomes the current mode's shader pair."""

        def get_program(self, vertex_shader, fragment_shader, geometry_shader=None, defines=None):
            p = state["payload"]
            ours = dict(defines or {})
            ours.update(p["defines"])
            return super().get_program(p["shader"] + ".vert", p["shader"] + ".frag", defines=ours)

    class Camera(pyrender.camera.Camera):
        def __init__(self, P):
            super().__init__(znear=0.01, zfar=100.0)
            self._P = P

        def get_projection_matrix(self, width=None, height=None):
            return self._P

    def set_uniforms(program, material):
        p = state["payload"]
        for name, value in p["uniforms"].items():
            program.set_uniform(name, value)
        for name, value in material.items():
            program.set_uniform(name, value)

    def renderer_for(width, height):
        if state["size"] != (width, height):
            if state["renderer"] is not None:
                state["renderer"].delete()
            r = pyrender.OffscreenRenderer(width, height)
            r._renderer._program_cache = Cache(shader_dir=shader_dir)
            draw = r._renderer._bind_and_draw_primitive

            def bind_and_draw(primitive, pose, program, flags):
                set_uniforms(program, state["materials"][id(primitive)])
                return draw(primitive, pose, program, flags)

            r._renderer._bind_and_draw_primitive = bind_and_draw
            state["renderer"], state["size"] = r, (width, height)
        return state["renderer"]

    while True:
        try:
            payload = conn.recv()
        except EOFError:
            return
        if payload is None:
            return
        try:
            if payload.get("repeat"):  # another frame of the cached scene (benchmarks)
                if state.get("key") != payload["key"]:
                    raise RuntimeError("no cached scene for this key")
                payload = state["payload"]
            else:
                state["payload"], state["key"] = payload, payload.get("key")
                scene = pyrender.Scene(bg_color=np.append(payload["background"], 1.0), ambient_light=np.zeros(3))
                state["materials"] = {}
                for obj in payload["objects"]:
                    prim = pyrender.Primitive(positions=obj["positions"], normals=obj["normals"],
                                              tangents=obj.get("tangents"), indices=obj["faces"], mode=4)
                    state["materials"][id(prim)] = obj["material"]
                    scene.add(pyrender.Mesh([prim]))
                scene.add(Camera(payload["projection"]), pose=payload["camera_pose"])
                state["scene"] = scene
            r = renderer_for(payload["width"], payload["height"])
            flags = pyrender.RenderFlags.SKIP_CULL_FACES if payload["cull"] == "none" else pyrender.RenderFlags.NONE
            t0 = time.perf_counter()
            color, _ = r.render(state["scene"], flags=flags)  # includes glReadPixels into numpy
            seconds = time.perf_counter() - t0
            conn.send(("ok", (np.ascontiguousarray(color[..., :3]), seconds)))
        except Exception:  # reported to the parent as this case's error
            conn.send(("error", traceback.format_exc(limit=4).strip().splitlines()[-1]))


def main() -> None:
    # the protocol gets its own copy of stdout; anything a library prints goes to stderr
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    _serve(_Pipe(sys.stdin.buffer, out))


if __name__ == "__main__":
    main()
