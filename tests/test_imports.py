"""Start-up: a command imports only what its scene needs (each reference backend's libraries,
trimesh for mesh files, the report's and the cluster's libraries load only when used)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

HEAVY = ("trimesh", "scipy", "networkx", "mitsuba", "pyrender", "OpenGL", "skimage", "flip_evaluator",
         "matplotlib", "jinja2", "dask", "distributed")


def _modules_after(code: str, cwd: Path) -> set[str]:
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys, json; print(json.dumps(sorted(sys.modules)))"],
                         cwd=cwd, capture_output=True, text=True, check=True)
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def test01_rendering_a_generator_scene_imports_no_reference_library(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text('[camera]\nwidth = 32\nheight = 32\n[[lights]]\nposition = [2, 2, 3]\n'
                     '[[objects]]\nmesh = { generator = "icosphere", subdivisions = 2 }\nnormals = "analytic"\n')
    code = ("from phongref.cli import main\n"
            "try:\n    main(['render', 's.toml', '-o', 'x.png'])\nexcept SystemExit as e:\n    assert not e.code\n")
    loaded = _modules_after(code, tmp_path)
    assert (tmp_path / "x.png").stat().st_size > 0
    assert "drjit" in loaded and "phongref.raster.pipeline" in loaded  # it did render
    assert not {m for m in HEAVY if m in loaded}


def test02_a_mesh_format_phongref_does_not_read_itself_loads_trimesh_when_read(tmp_path):
    from phongref.meshes import GENERATORS

    V, F, _ = GENERATORS["icosphere"][0](1)
    facets = "".join("facet normal 0 0 0\n outer loop\n" + "".join(f"  vertex {x} {y} {z}\n" for x, y, z in V[f])
                     + " endloop\nendfacet\n" for f in F)
    (tmp_path / "m.stl").write_text(f"solid m\n{facets}endsolid m\n")
    code = "from phongref.meshes import load_mesh_file\nm = load_mesh_file('m.stl')\nassert len(m.faces) == 80\n"
    loaded = _modules_after(code, tmp_path)
    assert "trimesh" in loaded and "mitsuba" not in loaded and "pyrender" not in loaded


def test03_a_passing_compare_imports_neither_scipy_nor_what_it_does_not_use(tmp_path):
    """``phongref compare`` of a passing image: no SciPy (SSIM is numpy), no FLIP (not judged or
    recorded), no diagnosis, trade, validate, reference library or report; with the reference
    from the cache, not even Dr.Jit."""
    scene = tmp_path / "s.toml"
    scene.write_text('[camera]\nwidth = 40\nheight = 40\n[[lights]]\nposition = [2, 2, 3]\n'
                     '[[objects]]\nmesh = { generator = "icosphere", subdivisions = 2 }\nnormals = "analytic"\n')
    code = ("import os\n"
            "os.environ.pop('PHONGREF_NO_CACHE', None)\n"
            "os.environ['PHONGREF_CACHE_DIR'] = 'cache'\n"
            "from phongref.cli import main\n"
            "for args in (['render', 's.toml', '-o', 'x.png'], ['compare', 's.toml', 'x.png'],):\n"
            "    try:\n        main(args)\n    except SystemExit as e:\n        assert not e.code, args\n")
    rendered = _modules_after(code, tmp_path)  # the reference drawn: phongref's rasterizer ran
    assert "phongref.raster.pipeline" in rendered and "phongref.comparison" in rendered
    cached = _modules_after(code.replace("['render', 's.toml', '-o', 'x.png'], ", ""), tmp_path)
    assert "phongref.comparison" in cached and "phongref.cache" in cached and "drjit" not in cached
    lean = {"scipy", "skimage", "flip_evaluator", "trimesh", "mitsuba", "pyrender", "OpenGL", "matplotlib", "jinja2",
            "dask", "distributed", "phongref.trade", "phongref.validate", "phongref.report", "phongref.mistakes"}
    for loaded in (rendered, cached):
        assert not {m for m in lean if m in loaded}, sorted(m for m in lean if m in loaded)


def test04_dir_of_the_package_is_its_public_names():
    """``dir(phongref)`` lists the public API, the submodules loaded and the dunders, not the names
    the package's own file imports (a teacher's trial saw ``sys``, ``find_spec``, ``TYPE_CHECKING``)."""
    import phongref
    import phongref.scene  # noqa: F401  (a loaded submodule is listed)

    names = dir(phongref)
    assert set(phongref.__all__) <= set(names) and "scene" in names and "__version__" in names
    assert not {"sys", "types", "import_module", "find_spec", "TYPE_CHECKING", "annotations"} & set(names)
