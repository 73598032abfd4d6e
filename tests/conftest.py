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


def model(p, n, *, eye, lights, material, specular="phong", viewer_dir=None, normalization="none"):
    """The Phong model in numpy, float64, written from the formula (not from phongref.shade).

    ``viewer_dir``: the view direction of a viewer at infinity (v = −viewer_dir), else v points at
    ``eye``; ``normalization = "energy"``: spec · (α + 2)/(2π) (phong) or (α + 8)/(8π) (blinn)."""
    p, n = np.atleast_2d(p), unit(np.atleast_2d(n))
    out = np.zeros_like(p)
    v = unit(eye - p) if viewer_dir is None else np.broadcast_to(-unit(viewer_dir), p.shape)
    for L in lights:
        out += np.multiply(material.ambient, L.ambient)
        l = unit(np.subtract(L.position, p)) if L.kind == "point" else np.broadcast_to(-unit(L.direction), p.shape)
        ndl = np.sum(n * l, axis=-1, keepdims=True)
        out += np.multiply(material.diffuse, L.diffuse) * np.maximum(ndl, 0)
        if specular == "phong":
            x = np.sum(v * (2 * ndl * n - l), axis=-1, keepdims=True)
        else:
            x = np.sum(n * unit(l + v), axis=-1, keepdims=True)
        s = np.where(ndl > 0, np.maximum(x, 0) ** material.shininess, 0.0)
        if normalization == "energy":
            k = 2.0 if specular == "phong" else 8.0
            s = s * (material.shininess + k) / (k * np.pi)
        out += np.multiply(material.specular, L.specular) * s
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
