"""Triangle meshes: the :class:`Mesh` noun, mesh files and the built-in generators.

One module per concern: :mod:`.mesh` (the noun and :func:`validate_mesh`), :mod:`.files`
(:func:`load_mesh_file`, dispatching to :mod:`.obj`, :mod:`.ply`, :mod:`.off` or trimesh),
:mod:`.polygons` (:func:`triangulate`), :mod:`.text` (bulk text parsing), :mod:`.mtl`
(materials), :mod:`.orientation` (topology, winding) and :mod:`.generators`. The names below
are the package's public interface.
"""

from .files import load_mesh_file
from .generators import GENERATORS, generate, generator_defaults
from .mesh import Mesh, validate_mesh
from .mtl import read_mtl, resolve_materials
from .polygons import triangulate
from .orientation import (Topology, Winding, orient_outward, repeated_faces, sharp_edges, topology, winding,
                          zero_area_count, zero_area_faces)

__all__ = ["Mesh", "validate_mesh", "load_mesh_file", "read_mtl", "triangulate", "Winding", "winding",
           "orient_outward", "resolve_materials", "generate", "generator_defaults", "GENERATORS", "Topology",
           "topology", "sharp_edges", "repeated_faces", "zero_area_count", "zero_area_faces"]
