"""The OpenGL worker process: pyrender on Mesa OSMesa running phongref's GLSL.

Runs in a child process (see :mod:`phongref.references.opengl`): it receives
plain numpy messages over a :class:`Pipe`, keeps one ``OffscreenRenderer`` per
image size and a few scenes' meshes (GL buffers) by key, and answers
``("ok", (uint8 image, seconds))`` or ``("error", message)``. It imports no Dr.Jit.

Messages: ``{"key", "frame", "objects"?}`` renders a frame of the meshes stored
under ``key`` (sent with ``objects`` the first time): ``frame`` holds everything
that may change per frame — image size, camera, background, culling, the shader
pair and its defines, light uniforms and each material slot's uniforms — so a
camera, light or material change never re-sends a mesh. ``{"drop": key}`` forgets
a scene; ``None`` ends the worker.
"""

from __future__ import annotations

import os
import pickle
import sys
import tempfile
import time
import traceback
from collections import OrderedDict
from importlib import resources

__all__ = ["Pipe", "open_pipe", "serve", "main", "KEEP_SCENES"]

#: Scenes (meshes) the worker keeps at once.
KEEP_SCENES = 8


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


class Pipe:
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


def open_pipe() -> Pipe:
    """The child's end of the protocol: stdin, and a copy of stdout of its own (stdout itself then
    goes to stderr, so anything a library prints cannot corrupt the protocol)."""
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    return Pipe(sys.stdin.buffer, out)


def serve(conn: Pipe, answer) -> None:
    """Send ``answer(message)`` (a ``(status, value)`` pair) for each message ``conn`` receives,
    or ``("error", the exception's last line)`` where it raises, until ``None`` or the end of input."""
    while True:
        try:
            message = conn.recv()
        except EOFError:
            return
        if message is None:
            return
        try:
            conn.send(answer(message))
        except Exception:  # reported to the parent as this frame's error
            conn.send(("error", traceback.format_exc(limit=4).strip().splitlines()[-1]))


def _serve(conn) -> None:
    os.environ["PYOPENGL_PLATFORM"] = "osmesa"
    import numpy as np

    if not hasattr(np, "infty"):  # pyrender's Mesh.bounds still uses np.infty (removed in numpy 2)
        np.infty = np.inf
    import pyrender
    from pyrender.shader_program import ShaderProgramCache

    shader_dir = _prepare_shader_dir()
    state = {"renderer": None, "size": None, "frame": None, "materials": {}}
    scenes: OrderedDict = OrderedDict()  # key -> (pyrender.Scene, camera node, [(primitive, material slot)])

    class Cache(ShaderProgramCache):
        """Every mesh program pyrender asks for becomes the current frame's shader pair."""

        def get_program(self, vertex_shader, fragment_shader, geometry_shader=None, defines=None):
            f = state["frame"]
            ours = dict(defines or {})
            ours.update(f["defines"])
            return super().get_program(f["shader"] + ".vert", f["shader"] + ".frag", defines=ours)

    class Camera(pyrender.camera.Camera):
        def __init__(self):
            super().__init__(znear=0.01, zfar=100.0)
            self._P = np.eye(4)

        def get_projection_matrix(self, width=None, height=None):
            return self._P

    def set_uniforms(program, material):
        for name, value in state["frame"]["uniforms"].items():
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

    def build(objects):
        scene = pyrender.Scene(bg_color=np.zeros(4), ambient_light=np.zeros(3))
        prims = []
        for obj in objects:
            prim = pyrender.Primitive(positions=obj["positions"], normals=obj["normals"],
                                      tangents=obj.get("tangents"), indices=obj["faces"], mode=4)
            prims.append((prim, obj["material"]))
            scene.add(pyrender.Mesh([prim]))
        node = scene.add(Camera())
        return scene, node, prims

    def answer(message):
        if "drop" in message:
            scenes.pop(message["drop"], None)
            return "ok", None
        key = message["key"]
        if "objects" in message:
            scenes[key] = build(message["objects"])
            while len(scenes) > KEEP_SCENES:
                scenes.popitem(last=False)
        if key not in scenes:  # evicted (or never sent): the parent sends the meshes again
            return "missing", key
        scenes.move_to_end(key)
        scene, node, prims = scenes[key]
        f = state["frame"] = message["frame"]
        state["materials"] = {id(prim): f["materials"][slot] for prim, slot in prims}
        node.camera._P = f["projection"]
        scene.set_pose(node, f["camera_pose"])
        scene.bg_color = np.append(f["background"], 1.0)
        r = renderer_for(f["width"], f["height"])
        flags = pyrender.RenderFlags.SKIP_CULL_FACES if f["cull"] == "none" else pyrender.RenderFlags.NONE
        t0 = time.perf_counter()
        color, _ = r.render(scene, flags=flags)  # includes glReadPixels into numpy
        seconds = time.perf_counter() - t0
        return "ok", (np.ascontiguousarray(color[..., :3]), seconds)

    serve(conn, answer)


def main() -> None:
    _serve(open_pipe())


if __name__ == "__main__":
    main()
