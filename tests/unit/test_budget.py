"""The triangle limit from memory (core.budget): plain arithmetic, no GPU."""

from __future__ import annotations

from shadow_addon.core import budget


def test_software_renderers_get_half_the_free_memory(monkeypatch):
    monkeypatch.delenv("SHADOW_TOOLKIT_GPU_MEMORY_MB", raising=False)
    monkeypatch.setattr(budget, "_available_ram", lambda: 16 << 30)
    assert budget.gpu_memory_budget("llvmpipe (LLVM 15.0.6, 256 bits)")[0] == 8 << 30
    assert budget.gpu_memory_budget("NVIDIA GeForce RTX 4070")[0] == budget.DEFAULT_GPU_BUDGET


def test_the_refusal_gives_the_estimate_and_the_budget(monkeypatch):
    monkeypatch.setenv("SHADOW_TOOLKIT_GPU_MEMORY_MB", "256")
    limit, source = budget.triangle_limit("any")
    assert limit == (256 << 20) // budget.BYTES_PER_TRIANGLE and source == "SHADOW_TOOLKIT_GPU_MEMORY_MB"
    assert budget.too_large(limit, 1, "any") is None
    line = budget.too_large(2_100_000, 3, "any")
    assert "2,100,000 triangles (3 mesh instances)" in line and "1.0 GiB" in line and "0.2 GiB" in line


def test_a_two_million_triangle_mesh_fits_a_default_budget(monkeypatch):
    monkeypatch.delenv("SHADOW_TOOLKIT_GPU_MEMORY_MB", raising=False)
    assert budget.too_large(2_100_000, 1, "NVIDIA GeForce RTX 4070") is None
    assert budget.too_large(4_000_000, 1, "AMD Radeon") is None
