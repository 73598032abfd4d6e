"""Shared fixtures: small scenes, and a numpy evaluation of the model written independently."""

from __future__ import annotations

import os
import shutil
import tempfile

import drjit as dr
import numpy as np
import pytest

from phongref import Camera, Light, RenderSettings, Scene, SceneObject
from phongref.meshes import Mesh

SLOW = os.environ.get("PHONGREF_SLOW") == "1"

# The reference cache (phongref.cache): never the user's own, and off unless a test turns it on
# (the ``reference_cache`` fixture): a test that changes phongref's behaviour in-process (a
# monkeypatched renderer) would otherwise read an image its change cannot reach. Subprocesses
# inherit both.
_CACHE_ROOT = tempfile.mkdtemp(prefix="phongref-test-cache-")
os.environ["PHONGREF_CACHE_DIR"] = _CACHE_ROOT
os.environ["PHONGREF_NO_CACHE"] = "1"
os.environ.pop("PHONGREF_CACHE_SIZE", None)


def pytest_sessionfinish(session, exitstatus):
    shutil.rmtree(_CACHE_ROOT, ignore_errors=True)


@pytest.fixture
def reference_cache(tmp_path, monkeypatch):
    """The reference cache on, in a fresh folder of its own (returned)."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("PHONGREF_CACHE_DIR", str(folder))
    monkeypatch.delenv("PHONGREF_NO_CACHE", raising=False)
    return folder


def pytest_collection_modifyitems(config, items):
    if SLOW:
        return
    skip = pytest.mark.skip(reason="exhaustive variant: PHONGREF_SLOW=1 runs it (CI runs the bounded sample)")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(params=["llvm", "cuda"])
def device(request):
    """Each Dr.Jit backend this machine has (CUDA is skipped without a GPU)."""
    backend = {"llvm": dr.JitBackend.LLVM, "cuda": dr.JitBackend.CUDA}[request.param]
    if not dr.has_backend(backend):
        pytest.skip(f"no {request.param} backend on this machine")
    return request.param


def core_distributions(dist: str = "phongref") -> set[str]:
    """The distributions the core install of ``dist`` brings (its requirements outside every extra, and
    theirs, recursively, with their environment markers evaluated here), ``dist`` included, as
    canonical names; from the installed metadata (a requirement not installed here is listed, not
    followed)."""
    from importlib import metadata

    from packaging.requirements import Requirement

    from phongref.environment import canonical_name

    seen, todo = set(), [dist]
    while todo:
        name = canonical_name(todo.pop())
        if name in seen:
            continue
        seen.add(name)
        try:
            requires = metadata.requires(name) or []
        except metadata.PackageNotFoundError:
            continue
        for line in requires:
            req = Requirement(line)
            if req.marker is None or req.marker.evaluate({"extra": ""}):
                todo.append(req.name)
    return seen


_WITHOUT = """
import sys, importlib.abc, json
BLOCKED = set(json.loads(sys.argv.pop(1)))
class NotInstalled(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
sys.meta_path.insert(0, NotInstalled())
from phongref.cli import main
try:
    main(sys.argv[1:])
except SystemExit as exc:
    code = exc.code
loaded = sorted({m.split(".")[0] for m in sys.modules} & BLOCKED)
print(json.dumps({"exit": code, "loaded": loaded}))
"""


def light_blocked() -> list[str]:
    """The top-level modules a core install (``pip install phongref``, no extra) does not have: those of
    every installed distribution outside the core requirements' closure (Dr.Jit, Mitsuba, pyrender,
    PyOpenGL, trimesh, SciPy, scikit-image, VTK, Dask, pytest, ...)."""
    from importlib import metadata

    from phongref.environment import canonical_name as canon

    core = core_distributions()
    owners = metadata.packages_distributions()
    return sorted(m for m, dists in owners.items() if not any(canon(d) in core for d in dists))


def cli_without(blocked, *args):
    """``phongref ARGS`` in a child process where the top-level modules ``blocked`` cannot be imported
    (as when they are not installed): ``exit`` (its exit status), ``loaded`` (blocked modules that
    got imported anyway: none), ``stdout``, ``stderr``."""
    import json
    import subprocess
    import sys
    from types import SimpleNamespace

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    done = subprocess.run([sys.executable, "-c", _WITHOUT, json.dumps(sorted(blocked)), *map(str, args)],
                          capture_output=True, text=True, env=env)
    last = json.loads(done.stdout.strip().splitlines()[-1])
    return SimpleNamespace(exit=last["exit"], loaded=last["loaded"], stdout=done.stdout, stderr=done.stderr)


def backend_missing(name: str) -> str | None:
    """What this machine lacks to render with backend ``name`` (None: it renders here): OSMesa for
    pyrender, Mitsuba for the ray casters, each peer's runtime."""
    from phongref.environment import importable
    from phongref.errors import SceneError
    from phongref.references import gl_fixed, three_peer, vtk_peer

    if name.startswith("pyrender"):
        return None if importable("pyrender") else "pyrender is not installed"
    if name.startswith("mitsuba") or name == "truth":
        return None if importable("mitsuba") else "Mitsuba is not installed"
    peer = {"gl-fixed": gl_fixed, "vtk": vtk_peer, "three": three_peer}.get(name)
    try:
        peer is None or peer.runtime()
    except SceneError as err:
        return str(err)
    return None


def make_scene(*, mesh=None, objects=None, lights=None, camera=None, **render) -> Scene:
    if objects is None:
        objects = (SceneObject(mesh=mesh or {"generator": "icosphere", "subdivisions": 2}, normals="analytic"),)
    if lights is None:
        lights = (Light(kind="point", position=(2.0, 2.0, 3.0), ambient=(0.2, 0.2, 0.2)),)
    return Scene(camera=camera or Camera(width=64, height=64), render=RenderSettings(**render),
                 lights=tuple(lights), objects=tuple(objects))


def triangle_mesh(P, normals=None) -> Mesh:
    P = np.asarray(P, dtype=float)
    return Mesh(P, np.array([[0, 1, 2]]), None if normals is None else np.asarray(normals, float), None, "tri")


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def model(p, n, *, eye, lights, material, specular="phong", viewer_dir=None, normalization="none",
          attenuate=False, specular_nl=False, fresnel=False):
    """The Phong model in numpy, float64, written from the formula (not from phongref.shade).

    ``viewer_dir``: the view direction of a viewer at infinity (v = −viewer_dir), else v points at
    ``eye``; ``normalization = "energy"``: spec · (α + 2)/(2π) (phong) or (α + 8)/(8π) (blinn),
    ``"brdf"``: spec · (α + 2)/8. ``attenuate``: each point light's ``attenuation`` (kc, kl, kq) or
    inverse-square ``falloff`` divides its diffuse and specular terms by kc + kl·d + kq·d² (and its
    ambient with ``attenuate_ambient``); ``specular_nl``: spec · max(0, n·l); ``fresnel``: Rs
    replaced by Schlick's Rs + (1 − Rs)(1 − v·h)^5."""
    p, n = np.atleast_2d(p), unit(np.atleast_2d(n))
    out = np.zeros_like(p)
    v = unit(eye - p) if viewer_dir is None else np.broadcast_to(-unit(viewer_dir), p.shape)
    for L in lights:
        att = np.ones((len(p), 1))
        if attenuate and L.kind == "point" and (L.attenuation is not None or L.falloff == "inverse_square"):
            kc, kl, kq = L.attenuation if L.attenuation is not None else (0.0, 0.0, 1.0)
            d = np.linalg.norm(np.subtract(L.position, p), axis=-1, keepdims=True)
            att = 1.0 / (kc + kl * d + kq * d * d)
        out += np.multiply(material.ambient, L.ambient) * (att if L.attenuate_ambient else 1.0)
        l = unit(np.subtract(L.position, p)) if L.kind == "point" else np.broadcast_to(-unit(L.direction), p.shape)
        ndl = np.sum(n * l, axis=-1, keepdims=True)
        out += np.multiply(material.diffuse, L.diffuse) * np.maximum(ndl, 0) * att
        if specular == "phong":
            x = np.sum(v * (2 * ndl * n - l), axis=-1, keepdims=True)
        else:
            x = np.sum(n * unit(l + v), axis=-1, keepdims=True)
        s = np.where(ndl > 0, np.maximum(x, 0) ** material.shininess, 0.0)
        if normalization == "energy":
            k = 2.0 if specular == "phong" else 8.0
            s = s * (material.shininess + k) / (k * np.pi)
        elif normalization == "brdf":
            s = s * (material.shininess + 2.0) / 8.0
        if specular_nl:
            s = s * np.maximum(ndl, 0)
        rs = np.asarray(material.specular, dtype=np.float64)
        if fresnel:
            vh = np.clip(np.sum(v * unit(l + v), axis=-1, keepdims=True), 0.0, 1.0)
            rs = rs + (1.0 - rs) * (1.0 - vh) ** 5
        out += rs * np.asarray(L.specular) * s * att
    return out


@pytest.fixture
def assemble_calls(monkeypatch):
    """Counts the rasterizer's geometry assemblies: ``calls["n"]`` (a prepared renderer should not repeat them)."""
    import phongref.raster.pipeline as pipeline

    calls = {"n": 0}
    original = pipeline.assemble

    def counting(*args, **kwargs):
        calls["n"] += 1
        return original(*args, **kwargs)

    monkeypatch.setattr(pipeline, "assemble", counting)
    return calls
