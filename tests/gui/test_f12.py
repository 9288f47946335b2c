"""F12 twice, and after a move, in a real Blender 4.3 window (scn_f12.py): the second render reads no mesh and
builds no batch, and every picture equals a fresh render's (each render job has its own GPU context: the engine
keeps batches and caches, frees its framebuffers per frame)."""

from __future__ import annotations


def test_f12_again_keeps_the_work_and_the_picture(blender):
    run = blender("scn_f12.py", "f12", timeout=400)
    run.assert_clean()
    rec = run.records
    assert rec["mean_first"] > 0.01  # something was rendered
    first, second, moved = rec["job_first"], rec["job_second"], rec["job_moved"]
    assert first["mesh_reads"] >= 2 and first.get("gbuffer_batch_built", 0) >= 2
    assert second.get("mesh_reads", 0) == 0 and not any(k.endswith("batch_built") for k in second), second
    assert moved.get("mesh_reads", 0) == 0, moved
    assert rec["second_vs_first"] <= 1e-6  # the kept work renders the same picture
    assert rec["moved_vs_fresh"] <= 1e-6  # after a move: the same picture as a fresh render
    assert rec["moved_vs_first"] > 0.05  # and the move shows
    assert rec["held_second"] == 1  # the renderer stays between F12s
