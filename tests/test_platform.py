"""The start-up check: an unusable libLLVM is one line with the fix, not an abort."""

from __future__ import annotations

import subprocess
import sys

import pytest

from phongref import PlatformError, _platform


def test01_finds_the_installed_llvm():
    path, version = _platform.find_libllvm()
    assert path is not None and version >= _platform.MIN_LLVM


def test02_old_llvm_is_one_line_with_the_fix(monkeypatch):
    monkeypatch.setattr(_platform, "_checked", False)
    monkeypatch.setattr(_platform, "find_libllvm", lambda: ("/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1", 15))
    with pytest.raises(PlatformError) as info:
        _platform.check_llvm()
    message = str(info.value)
    assert "\n" not in message and "15" in message and "apt-get install libllvm19" in message


def test03_cli_reports_it_and_exits_2(tmp_path):
    from test_scene import TOML

    scene = tmp_path / "s.toml"
    scene.write_text(TOML)
    env_code = ("import phongref._platform as p; p.find_libllvm = lambda: (None, None); "
                "from phongref.cli import main; main()")
    proc = subprocess.run([sys.executable, "-c", env_code, "render", str(scene), "-o", str(tmp_path / "o.png")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "libllvm19" in lines[0]


def test04_cuda_without_a_gpu_is_a_clear_error():
    import drjit as dr

    from phongref import SceneError
    from phongref.backend import types

    if dr.has_backend(dr.JitBackend.CUDA):
        pytest.skip("this machine has a CUDA device")
    with pytest.raises(SceneError, match="no CUDA device"):
        types("cuda", "single")
