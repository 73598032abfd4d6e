"""Scene assembly: every object's mesh in world space, and what the scene requires.

:func:`requirements` decides, from the scene alone, which terms, light kinds and
attributes the shading needs; :func:`assemble` then loads and transforms only
those (vertex normals are not even computed for flat shading, or for a scene
whose only term is ambient). :class:`DeviceGeometry` is that geometry as Dr.Jit
arrays; :func:`geometry_key` names what it depends on, so prepared renderers can
reuse it across frames (a camera, light or material change keeps it).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from .backend import device_array
from .errors import SceneError
from .meshes import Mesh, generate, load_mesh_file, validate_mesh
from .normals import face_normals, vertex_normals
from .scene import Material, Scene

__all__ = ["Needs", "Geometry", "DeviceGeometry", "requirements", "assemble", "object_mesh", "mesh_key",
           "geometry_key", "scene_materials", "frame_origin", "relative_to"]


@dataclass(frozen=True)
class Needs:
    """What a scene's shading requires.

    Attributes
    ----------
    ambient : bool
        Some Ra·La product is non-zero.
    lights : tuple of (bool, bool)
        Per light: (diffuse term needed, specular term needed).
    normals : bool
        Some diffuse or specular term is needed.
    positions : bool
        Shading needs surface positions: a point light with a diffuse or
        specular term, or a specular term seen by a perspective (finite) viewer.
    vertex_normals : bool
        Normals are needed and the shading mode interpolates them (Gouraud, Phong).
    """

    ambient: bool
    lights: tuple[tuple[bool, bool], ...]
    normals: bool
    positions: bool
    vertex_normals: bool

    def describe(self) -> dict:
        return {"ambient": self.ambient, "lights": [list(t) for t in self.lights],
                "normals": self.normals, "positions": self.positions,
                "vertex_normals": self.vertex_normals}


def _any_product(a, b) -> bool:
    return bool(np.any(np.asarray(a) * np.asarray(b) > 0))


def requirements(scene: Scene, *, shading: str | None = None) -> Needs:
    """The terms and attributes ``scene`` needs (see :class:`Needs`)."""
    shading = shading or scene.render.shading
    materials = [o.material for o in scene.objects]
    ambient = any(_any_product(m.ambient, L.ambient) for m in materials for L in scene.lights)
    per_light = tuple(
        (any(_any_product(m.diffuse, L.diffuse) for m in materials),
         any(_any_product(m.specular, L.specular) for m in materials))
        for L in scene.lights
    )
    normals = any(d or s for d, s in per_light)
    positions = any(
        (d or s) and L.kind == "point" for (d, s), L in zip(per_light, scene.lights)
    ) or (scene.camera.projection == "perspective" and any(s for _, s in per_light))
    from .shade import SHADING_MODES

    return Needs(ambient, per_light, normals, positions,
                 vertex_normals=normals and SHADING_MODES[shading].vertex_normals)


@dataclass(frozen=True, eq=False)
class Geometry:
    """All objects of a scene concatenated, in world space.

    Attributes
    ----------
    vertices : ndarray, [n, 3] float64
    faces : ndarray, [m, 3] int64
    normals : ndarray, [n, 3] float64 or None
        Unit vertex normals (zero where none exists); None when not needed.
    face_object : ndarray, [m] int32
        Index into ``scene.objects`` per triangle.
    face_material : ndarray, [m] int32
        Index into ``materials`` per triangle.
    materials : tuple of Material
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None
    face_object: np.ndarray
    face_material: np.ndarray
    materials: tuple[Material, ...]


def frame_origin(scene: Scene) -> tuple[float, float, float]:
    """The point a frame is rendered relative to: the eye (``render.origin = "camera"``) or (0, 0, 0)."""
    return tuple(scene.camera.eye) if scene.render.origin == "camera" else (0.0, 0.0, 0.0)


def relative_to(scene: Scene, origin) -> Scene:
    """``scene`` translated by −``origin`` in float64: the eye and target, point lights and object
    translations (what the exact surfaces read); assembled vertices are moved with
    ``Geometry.vertices - origin`` instead, so nothing is assembled again."""
    o = np.asarray(origin, dtype=np.float64)
    if not o.any():
        return scene
    move = lambda p: tuple(float(c) for c in np.asarray(p, dtype=np.float64) - o)  # noqa: E731
    camera = replace(scene.camera, eye=move(scene.camera.eye), target=move(scene.camera.target))
    lights = tuple(replace(L, position=move(L.position)) if L.kind == "point" else L for L in scene.lights)
    objects = tuple(replace(obj, transform=replace(obj.transform, translate=move(obj.transform.translate)))
                    for obj in scene.objects)
    return replace(scene, camera=camera, lights=lights, objects=objects)


def scene_materials(scene: Scene) -> tuple[Material, ...]:
    """The materials a frame of ``scene`` shades with, indexed by :attr:`Geometry.face_material`."""
    return tuple(o.material for o in scene.objects)


_CACHE: dict = {}


def mesh_key(obj, base_dir: Path, where: str = "object") -> tuple:
    """What an object's mesh depends on: the generator table, the file and its modification
    time, or the identity of a :class:`Mesh` built in Python."""
    if isinstance(obj.mesh, Mesh):
        return ("mesh", id(obj.mesh))
    if isinstance(obj.mesh, dict):
        return ("gen", repr(sorted(obj.mesh.items())))
    path = Path(obj.mesh)
    path = path if path.is_absolute() else Path(base_dir) / path
    try:
        stamp = path.stat().st_mtime_ns
    except OSError:
        raise SceneError(f"{where}.mesh", str(path), "mesh file not found") from None
    return ("file", str(path), stamp)


#: SceneObject fields that never change the geometry (materials are per frame).
_NOT_GEOMETRY = ("mesh", "material", "name", "where")


def geometry_key(scene: Scene) -> tuple:
    """Everything :func:`assemble` reads from ``scene`` but the needs: per object its mesh key,
    transform and normal options. Equal keys give equal geometry."""
    return tuple(
        (mesh_key(o, scene.base_dir, f"objects[{i}]"),
         tuple((f.name, getattr(o, f.name)) for f in fields(o) if f.name not in _NOT_GEOMETRY))
        for i, o in enumerate(scene.objects))


def object_mesh(obj, base_dir: Path, where: str) -> Mesh:
    """The validated mesh of one scene object, in object space (cached per file/generator)."""
    if isinstance(obj.mesh, Mesh):
        return validate_mesh(obj.mesh, f"{where}.mesh")
    key = mesh_key(obj, base_dir, where)
    if key[0] == "gen":
        make = lambda: generate(obj.mesh, f"{where}.mesh")  # noqa: E731
    else:
        make = lambda: load_mesh_file(Path(key[1]), f"{where}.mesh")  # noqa: E731
    if key not in _CACHE:
        if len(_CACHE) > 64:
            _CACHE.clear()
        _CACHE[key] = make()
    return _CACHE[key]


def _object_normals(mesh: Mesh, mode: str, where: str) -> np.ndarray:
    if mode == "file":
        if mesh.normals is None:
            raise SceneError(f"{where}.normals", "file", f"the mesh {mesh.name!r} stores no vertex normals; "
                             "use 'uniform', 'area', 'angle', 'face' or 'analytic'")
        return mesh.normals
    if mode == "analytic":
        if mesh.analytic is None:
            raise SceneError(f"{where}.normals", "analytic", f"the mesh {mesh.name!r} has no analytic normals "
                             "(only generators know their exact surface)")
        return mesh.analytic
    return vertex_normals(mesh.vertices, mesh.faces, weighting=mode)


def assemble(scene: Scene, needs: Needs) -> Geometry:
    """Load, transform and concatenate the scene's objects; compute normals only if ``needs`` says so."""
    Vs, Fs, Ns, objs = [], [], [], []
    offset = 0
    for i, obj in enumerate(scene.objects):
        where = f"objects[{i}]"
        mesh = object_mesh(obj, scene.base_dir, where)
        V, F = mesh.vertices, mesh.faces
        N = None
        if obj.normals == "face":
            # faceted: every triangle gets its own three vertices carrying its face normal
            if needs.vertex_normals:
                N = np.repeat(face_normals(V, F), 3, axis=0)
            V, F = V[F].reshape(-1, 3), np.arange(3 * len(F), dtype=np.int64).reshape(-1, 3)
        elif needs.vertex_normals:
            N = _object_normals(mesh, obj.normals, where)
        M = obj.transform.matrix()
        Vw = V @ M[:3, :3].T + M[:3, 3]
        if not np.isfinite(Vw).all():
            raise SceneError(f"{where}.transform", obj.transform, "makes vertex positions overflow")
        if np.linalg.det(M[:3, :3]) < 0:
            F = F[:, [0, 2, 1]]  # a mirroring transform flips the winding: keep CCW outward
        if N is not None:
            normal_matrix = np.linalg.inv(M[:3, :3]).T
            Nw = N @ normal_matrix.T
            norm = np.linalg.norm(Nw, axis=1, keepdims=True)
            Ns.append(np.divide(Nw, norm, out=np.zeros_like(Nw), where=norm > 0))
        Vs.append(Vw)
        Fs.append(F + offset)
        objs.append(np.full(len(F), i, dtype=np.int32))
        offset += len(V)
    return Geometry(
        vertices=np.concatenate(Vs), faces=np.concatenate(Fs),
        normals=np.concatenate(Ns) if Ns else None,
        face_object=np.concatenate(objs),
        face_material=np.concatenate(objs),
        materials=scene_materials(scene),
    )


@dataclass(frozen=True, eq=False)
class DeviceGeometry:
    """:class:`Geometry` as Dr.Jit arrays of one :class:`~phongref.backend.Types` (only the needed attributes).

    ``vertices`` Array3 [n]; ``faces`` 3 × UInt32 [m]; ``normals`` Array3 [n] or None;
    ``face_material`` UInt32 [m] and ``vertex_material`` UInt32 [n] (None with one material);
    ``materials`` the frame's materials (replaced per frame with :meth:`with_materials`).
    """

    vertices: object
    faces: tuple
    normals: object | None
    face_material: object | None
    vertex_material: object | None
    materials: tuple

    @classmethod
    def upload(cls, T, geo: Geometry, origin=(0.0, 0.0, 0.0)) -> "DeviceGeometry":
        """Upload ``geo`` with its vertices relative to ``origin`` (subtracted in float64, then cast)."""
        dtype = np.float64 if T.double else np.float32
        V = cls.positions(geo, origin, dtype)
        several = len(geo.materials) > 1
        vertex_material = None
        if several:
            vm = np.zeros(len(geo.vertices), dtype=np.uint32)
            for k in range(3):
                vm[geo.faces[:, k]] = geo.face_material
            vertex_material = device_array(T.UInt32, vm)
        normals = None
        if geo.normals is not None:
            normals = T.Array3(*(device_array(T.Float, geo.normals[:, k].astype(dtype)) for k in range(3)))
        return cls(
            vertices=T.Array3(*(device_array(T.Float, V[:, k]) for k in range(3))),
            faces=tuple(device_array(T.UInt32, geo.faces[:, k].astype(np.uint32)) for k in range(3)),
            normals=normals,
            face_material=device_array(T.UInt32, geo.face_material.astype(np.uint32)) if several else None,
            vertex_material=vertex_material,
            materials=geo.materials,
        )

    @staticmethod
    def positions(geo: Geometry, origin, dtype) -> np.ndarray:
        o = np.asarray(origin, dtype=np.float64)
        V = geo.vertices - o if o.any() else geo.vertices
        return np.ascontiguousarray(V.astype(dtype))

    def rebased(self, T, geo: Geometry, origin) -> "DeviceGeometry":
        """The same device arrays with the vertices re-uploaded relative to another ``origin``."""
        V = self.positions(geo, origin, np.float64 if T.double else np.float32)
        return replace(self, vertices=T.Array3(*(device_array(T.Float, V[:, k]) for k in range(3))))

    def with_materials(self, materials: tuple) -> "DeviceGeometry":
        """The same device arrays shaded with other materials (one per :attr:`Geometry.materials` slot)."""
        if len(materials) != len(self.materials):
            raise SceneError("materials", f"{len(materials)} materials",
                             f"expected {len(self.materials)}, one per material slot of the prepared geometry")
        return self if materials == self.materials else replace(self, materials=tuple(materials))
