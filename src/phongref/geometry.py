"""Scene assembly: every object's mesh in world space, and what the scene requires.

:func:`requirements` decides, from the scene alone, which terms, light kinds and
attributes the shading needs; :func:`assemble` then loads and transforms only
those (vertex normals are not even computed for flat shading, or for a scene
whose only term is ambient). :class:`DeviceGeometry` is that geometry as Dr.Jit
arrays; :func:`geometry_key` names what it depends on, so prepared renderers can
reuse it across frames (a camera, light or material change keeps it). Each object's
mesh comes from :mod:`phongref.sources` (:func:`object_mesh`, :func:`mesh_key`, re-exported
here); :func:`assemble` issues the scene's warnings (:mod:`phongref.checks`) for callers
that assemble without a renderer.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from .backend import device_array
from .checks import warn_scene
from .errors import SceneError
from .meshes import Mesh, orient_outward, resolve_materials, topology, zero_area_count
from .modes import MODES
from .progress import step
from .normals import object_normals, polygon_flat
from .scene import Material, Scene
from .sources import mesh_key, object_mesh  # re-exported: assembly's callers name them here

__all__ = ["Needs", "Geometry", "DeviceGeometry", "requirements", "assemble", "clear_assembled", "object_mesh",
           "mesh_key", "geometry_key", "scene_materials", "object_materials", "frame_origin", "relative_to",
           "first_use_order", "blank_reason"]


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
        specular term, or a specular term seen by a viewer at the eye
        (:attr:`~phongref.scene.Scene.local_viewer`: perspective, or ``render.viewer = "local"``),
        or a point light whose ambient term is attenuated (``attenuate_ambient``).
    vertex_normals : bool
        Normals are needed and the shading mode interpolates them (Gouraud, Phong), or flat
        shading lights with the provoking vertex's own (``render.flat_normal = "vertex"``).
    two_sided : bool
        Normals are needed and back faces are drawn and lit with −n
        (:attr:`~phongref.scene.Scene.back_faces_lit`): the facing of each sample is needed.
    """

    ambient: bool
    lights: tuple[tuple[bool, bool], ...]
    normals: bool
    positions: bool
    vertex_normals: bool
    two_sided: bool = False

    def describe(self) -> dict:
        return {"ambient": self.ambient, "lights": [list(t) for t in self.lights],
                "normals": self.normals, "positions": self.positions,
                "vertex_normals": self.vertex_normals, "two_sided": self.two_sided}


def _any_product(a, b) -> bool:
    """Whether some channel of two validated RGB triples has a positive product (IEEE doubles, as
    numpy's would be; plain Python: a frame asks this a dozen times, 4 µs each through numpy)."""
    return any(x * y > 0 for x, y in zip(a, b))


def requirements(scene: Scene, *, shading: str | None = None) -> Needs:
    """The terms and attributes ``scene`` needs (see :class:`Needs`)."""
    shading = shading or scene.render.shading
    materials = scene_materials(scene)
    ambient = any(_any_product(m.ambient, L.ambient) for m in materials for L in scene.lights)
    fresnel = scene.render.fresnel != "none"  # Schlick's F ≥ (1 − v·h)^5 lights a black Rs too
    per_light = tuple(
        (any(_any_product(m.diffuse, L.diffuse) for m in materials),
         any(_any_product(m.specular, L.specular) for m in materials) or (fresnel and any(c > 0 for c in L.specular)))
        for L in scene.lights
    )
    normals = any(d or s for d, s in per_light)
    dimmed = any(L.attenuate_ambient and L.attenuation_factors is not None
                 and any(_any_product(m.ambient, L.ambient) for m in materials) for L in scene.lights)
    positions = any(
        (d or s) and L.kind == "point" for (d, s), L in zip(per_light, scene.lights)
    ) or (scene.local_viewer and any(s for _, s in per_light)) or dimmed
    vertex_normals = MODES[shading].vertex_normals or (shading == "flat" and scene.render.flat_normal == "vertex")
    return Needs(ambient, per_light, normals, positions,
                 vertex_normals=normals and vertex_normals,
                 two_sided=normals and scene.back_faces_lit)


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
    flat_points, flat_normals : ndarray, [m, 3] float64 or None
        Where flat shading evaluates each triangle and with which unit normal, when some
        object asks for ``flat_per = "polygon"`` (its polygon's area centroid and Newell
        normal; other triangles their own centroid and face normal); None: per triangle.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None
    face_object: np.ndarray
    face_material: np.ndarray
    materials: tuple[Material, ...]
    flat_points: np.ndarray | None = None
    flat_normals: np.ndarray | None = None


def object_materials(obj, base_dir: Path, where: str = "object"):
    """One object's material slots and its faces' index into them.

    A :class:`Material` is one slot; otherwise the mesh file's materials where it has any
    (:func:`phongref.meshes.resolve_materials`), else the default ``Material()``.

    Returns
    -------
    materials : tuple of Material
    face_material : ndarray, [m] int64 or None (every face uses slot 0)
    """
    if isinstance(obj.material, Material):
        return (obj.material,), None
    if isinstance(obj.mesh, dict):  # generators have no materials
        return (Material(where=f"{where}.material"),), None
    mesh = obj.mesh if isinstance(obj.mesh, Mesh) else object_mesh(obj, base_dir, where)
    materials, face_material, _ = resolve_materials(mesh, obj.material, where)
    return materials, face_material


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
    """The materials a frame of ``scene`` shades with, indexed by :attr:`Geometry.face_material`:
    every object's slots (:func:`object_materials`), in object order."""
    return tuple(m for i, o in enumerate(scene.objects)
                 for m in object_materials(o, scene.base_dir, f"objects[{i}]")[0])


#: SceneObject fields that never change the geometry (materials are per frame).
_NOT_GEOMETRY = ("mesh", "material", "name", "where")


def geometry_key(scene: Scene) -> tuple:
    """Everything :func:`assemble` reads from ``scene`` but the needs: per object its mesh key,
    transform, normal options and whether it uses its file's material slots. Equal keys give
    equal geometry."""
    return tuple(
        (mesh_key(o, scene.base_dir, f"objects[{i}]"),
         tuple((f.name, getattr(o, f.name)) for f in fields(o) if f.name not in _NOT_GEOMETRY),
         len(object_materials(o, scene.base_dir, f"objects[{i}]")[0]))
        for i, o in enumerate(scene.objects))


_ORIENTED: dict = {}  # mesh key -> the mesh with outward winding


def _split_by_material(F: np.ndarray, face_material: np.ndarray):
    """Vertices split so that each belongs to one material: (source vertex per new vertex, faces)."""
    key = np.stack([F.reshape(-1), np.repeat(face_material, 3)], axis=1)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return F.reshape(-1)[first], inverse.reshape(-1, 3).astype(np.int64)


#: Assembled geometries kept by :func:`assemble` (least recently used dropped), keyed by
#: :func:`geometry_key` (which holds the files' modification times) and the needed normals.
ASSEMBLED = 2
_ASSEMBLED: OrderedDict = OrderedDict()


def clear_assembled() -> None:
    """Forget the geometries :func:`assemble` keeps."""
    _ASSEMBLED.clear()


def assemble(scene: Scene, needs: Needs) -> Geometry:
    """Load, transform and concatenate the scene's objects; compute normals only if ``needs`` says so.

    Per object: ``orient = "outward"`` repairs the winding; vertex normals follow
    ``normals``, ``weld`` and ``crease_deg`` (:func:`phongref.normals.object_normals`;
    creases and faceted normals split vertices); a vertex shared by faces of different
    materials is split, so that per-vertex (Gouraud) shading has one material per vertex.
    The last :data:`ASSEMBLED` results are kept: the same geometry asked again (another
    backend, a second ``prepare``) is not assembled again; an edited mesh file is.
    """
    warn_scene(scene)
    key = (geometry_key(scene), needs.vertex_normals)
    got = _ASSEMBLED.get(key)
    if got is None:
        with step("assembly", f"{len(scene.objects)} objects"):
            got = _ASSEMBLED[key] = _assemble(scene, needs)
        while len(_ASSEMBLED) > ASSEMBLED:
            _ASSEMBLED.popitem(last=False)
    _ASSEMBLED.move_to_end(key)
    materials = scene_materials(scene)
    return got if got.materials == materials else replace(got, materials=materials)


def _assemble(scene: Scene, needs: Needs) -> Geometry:
    Vs, Fs, Ns, objs, mats, flats = [], [], [], [], [], []
    offset = slot = 0
    polygons = any(o.flat_per == "polygon" for o in scene.objects)
    for i, obj in enumerate(scene.objects):
        where = f"objects[{i}]"
        mesh = object_mesh(obj, scene.base_dir, where)
        if obj.orient == "outward" and not isinstance(obj.mesh, dict):  # generators are outward already
            key = mesh_key(obj, scene.base_dir, where)
            if key not in _ORIENTED:  # trimesh's traversal: once per mesh
                if len(_ORIENTED) > 16:
                    _ORIENTED.clear()
                _ORIENTED[key] = orient_outward(mesh)
            mesh = _ORIENTED[key]
        V, F = mesh.vertices, mesh.faces
        N = None
        if needs.vertex_normals:
            source, F, N = object_normals(mesh, obj.normals, weld_positions=obj.weld, crease_deg=obj.crease_deg,
                                          where=where, welded=lambda m=mesh: topology(m).welded)  # cached per mesh
            if source is not None:
                V = V[source]
        materials, face_material = object_materials(obj, scene.base_dir, where)
        if face_material is not None:
            source, F = _split_by_material(F, face_material)
            V, N = V[source], None if N is None else N[source]
        M = obj.transform.matrix()
        identity = bool((M == np.eye(4)).all())  # a scan placed as it is: no pass over its vertices
        Vw = V if identity else V @ M[:3, :3].T + M[:3, 3]
        if not identity and not np.isfinite(Vw).all():
            raise SceneError(f"{where}.transform", obj.transform, "makes vertex positions overflow")
        if np.linalg.det(M[:3, :3]) < 0:
            F = F[:, [0, 2, 1]]  # a mirroring transform flips the winding: keep CCW outward
        if N is not None:
            Nw = N if identity else N @ np.linalg.inv(M[:3, :3])
            norm = np.sqrt(np.add.reduce(Nw * Nw, axis=1))[:, None]
            Ns.append(np.divide(Nw, norm, out=np.zeros_like(Nw), where=norm > 0))
        if polygons:
            # world space: the area centroid is affine-covariant, the vector area transforms as a normal
            poly = mesh.face_polygon if obj.flat_per == "polygon" and mesh.face_polygon is not None \
                else np.arange(len(F))
            flats.append(polygon_flat(Vw, F, poly))
        Vs.append(Vw)
        Fs.append(F + offset if offset else F)
        objs.append(np.full(len(F), i, dtype=np.int32))
        mats.append(slot + (np.zeros(len(F), dtype=np.int32) if face_material is None
                            else face_material.astype(np.int32)))
        offset += len(V)
        slot += len(materials)
    return Geometry(
        vertices=_joined(Vs), faces=_joined(Fs),
        normals=_joined(Ns) if Ns else None,
        face_object=_joined(objs),
        face_material=_joined(mats),
        materials=scene_materials(scene),
        flat_points=_joined([p for p, _ in flats]) if flats else None,
        flat_normals=_joined([n for _, n in flats]) if flats else None,
    )


def _joined(parts: list) -> np.ndarray:
    """The objects' arrays one after another (one object's array as it is: no copy of a scan)."""
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


def first_use_order(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The vertices ``faces`` [m, 3] use, in the order the faces first use them, and the faces
    re-indexed to that order: (order [k] — new vertex i is old vertex ``order[i]``; faces [m, 3]).

    Vertices then lie in memory near the faces that use them: a triangle's three vertex records
    are read from a few cache lines, not from all over the mesh (an icosphere's subdivision
    appends each level's midpoints after the last level: 327 680 triangles, their set-up 1.7 →
    0.7 ms a frame). Unused vertices are left out. Linear: no sort (5 M triangles of random
    vertices: 0.33 s)."""
    nv = int(faces.max()) + 1 if faces.size else 0
    flat = faces.ravel().astype(np.int64 if max(faces.size, nv) >= 2 ** 31 else np.int32, copy=False)
    n = len(flat)
    positions = np.arange(n, dtype=flat.dtype)
    first = np.empty(nv, dtype=flat.dtype)
    # one of each vertex's uses (numpy writes the reversed list in order: its first use; any other
    # would do as well, each vertex is picked once either way), then the uses that were picked
    first[flat[::-1]] = positions[::-1]
    order = flat[first[flat] == positions]
    new = np.empty(nv, dtype=flat.dtype)
    new[order] = np.arange(len(order), dtype=flat.dtype)
    return order, new[faces]


def _in_order(A: np.ndarray | None, order: np.ndarray | None):
    """Per-vertex rows ``A`` in the upload's vertex order (:attr:`DeviceGeometry.vertex_order`; None: as they are)."""
    return A if A is None or order is None else A[order]


@dataclass(frozen=True, eq=False)
class DeviceGeometry:
    """:class:`Geometry` as Dr.Jit arrays of one :class:`~phongref.backend.Types` (only the needed attributes).

    ``vertices`` Array3 [n]; ``faces`` 3 × UInt32 [m]; ``normals`` Array3 [n] or None;
    ``face_material`` UInt32 [m] and ``vertex_material`` UInt32 [n] (None with one material);
    ``materials`` the frame's materials (replaced per frame with :meth:`with_materials`);
    ``flat_points``, ``flat_normals`` Array3 [m] or None (:attr:`Geometry.flat_points`);
    ``vertex_order``: the geometry's vertices these hold (:func:`first_use_order`), or None (all,
    in their order).
    """

    vertices: object
    faces: tuple
    normals: object | None
    face_material: object | None
    vertex_material: object | None
    materials: tuple
    flat_points: object | None = None
    flat_normals: object | None = None
    vertex_order: np.ndarray | None = None

    @classmethod
    def upload(cls, T, geo: Geometry, origin=(0.0, 0.0, 0.0), *, locality: bool = False) -> "DeviceGeometry":
        """Upload ``geo`` with its vertices relative to ``origin`` (subtracted in float64, then cast);
        ``locality``: the vertices the faces use, in the order they first use them
        (:func:`first_use_order`; every per-vertex value is the same, so is every image)."""
        with step("upload", f"{len(geo.faces)} triangles"):
            return cls._upload(T, geo, origin, locality)

    @classmethod
    def _upload(cls, T, geo: Geometry, origin, locality: bool) -> "DeviceGeometry":
        dtype = np.float64 if T.double else np.float32
        order, faces = first_use_order(geo.faces) if locality and len(geo.faces) else (None, geo.faces)
        V = _in_order(cls.positions(geo, origin, dtype), order)
        several = len(geo.materials) > 1
        vertex_material = None
        if several:
            vm = np.zeros(len(V), dtype=np.uint32)
            for k in range(3):
                vm[faces[:, k]] = geo.face_material
            vertex_material = device_array(T.UInt32, vm)

        def array3(A):
            return None if A is None else T.Array3(*(device_array(T.Float, A[:, k].astype(dtype)) for k in range(3)))

        normals = array3(_in_order(geo.normals, order))
        return cls(
            vertices=T.Array3(*(device_array(T.Float, V[:, k]) for k in range(3))),
            faces=tuple(device_array(T.UInt32, faces[:, k].astype(np.uint32)) for k in range(3)),
            normals=normals,
            face_material=device_array(T.UInt32, geo.face_material.astype(np.uint32)) if several else None,
            vertex_material=vertex_material,
            materials=geo.materials,
            flat_points=array3(cls.positions(geo, origin, dtype, "flat_points")),
            flat_normals=array3(geo.flat_normals),
            vertex_order=order,
        )

    @staticmethod
    def positions(geo: Geometry, origin, dtype, what: str = "vertices") -> np.ndarray | None:
        """``geo.vertices`` (or another point array, ``what``) relative to ``origin``, in ``dtype``."""
        P = getattr(geo, what)
        if P is None:
            return None
        o = np.asarray(origin, dtype=np.float64)
        P = P - o if o.any() else P
        return np.ascontiguousarray(P.astype(dtype))

    def rebased(self, T, geo: Geometry, origin) -> "DeviceGeometry":
        """The same device arrays with the vertices (and flat points) re-uploaded relative to another ``origin``."""
        dtype = np.float64 if T.double else np.float32
        V = _in_order(self.positions(geo, origin, dtype), self.vertex_order)
        F = self.positions(geo, origin, dtype, "flat_points")
        return replace(self, vertices=T.Array3(*(device_array(T.Float, V[:, k]) for k in range(3))),
                       flat_points=None if F is None else T.Array3(*(device_array(T.Float, F[:, k]) for k in range(3))))

    def with_materials(self, materials: tuple) -> "DeviceGeometry":
        """The same device arrays shaded with other materials (one per :attr:`Geometry.materials` slot)."""
        if len(materials) != len(self.materials):
            raise SceneError("materials", f"{len(materials)} materials",
                             f"expected {len(self.materials)}, one per material slot of the prepared geometry")
        return self if materials == self.materials else replace(self, materials=tuple(materials))


def blank_reason(scene: Scene) -> str:
    """Why a lit scene's image may be the background everywhere, as one warning's text: every
    triangle of zero area, the eye inside an object whose back faces are culled (its inside is
    all back faces), or else the camera (its eye, target, near and far)."""
    geo = assemble(scene, requirements(scene, shading="flat"))
    V, F = geo.vertices, geo.faces
    head = "nothing of the scene is in view: the image is the background everywhere"
    if zero_area_count(V, F) == len(F):
        return f"{head} (every triangle of the scene has zero area)"
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    if scene.render.cull == "back":
        for i in range(len(scene.objects)):
            P = V[np.unique(F[geo.face_object == i])]
            if len(P) and np.all(P.min(axis=0) < eye) and np.all(eye < P.max(axis=0)):
                return (f"{head} (the eye is inside objects[{i}]'s bounds, where only its back faces would show: "
                        "render.cull = 'none' draws them; else check camera.eye, target, near and far)")
    return f"{head} (check camera.eye, target, near and far)"
