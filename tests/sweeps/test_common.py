"""sweeps.common.choose_chunk: the simulation chunk an MJX sweep takes when --chunk is 0."""

import jax

from sweeps import common


class FakeGPU:
    platform = "gpu"
    device_kind = "Fake H100"

    def __init__(self, free):
        self.free = free

    def memory_stats(self):
        return {"bytes_limit": 80 * 2**30, "bytes_in_use": 80 * 2**30 - self.free}


def test_cpu_keeps_small_chunks():
    assert common.choose_chunk(128, 65536)[0] == common.CPU_CHUNK
    assert common.choose_chunk(128, 100)[0] == 100


def test_accelerator_takes_whole_calls_up_to_every_object(monkeypatch):
    monkeypatch.setattr(jax, "devices", lambda: [FakeGPU(60 * 2**30)])
    assert common.choose_chunk(16384, 65536)[0] == 65536  # all in one chunk (4 calls)
    assert common.choose_chunk(16384, 1000)[0] == 1000  # fewer than one call: all of them
    # little free memory: whole calls that fit, at least one call
    small = 16384 * 3 * common.CHUNK_BYTES_PER_OBJECT * 4 + 1
    monkeypatch.setattr(jax, "devices", lambda: [FakeGPU(small)])
    assert common.choose_chunk(16384, 10**6)[0] == 3 * 16384
    monkeypatch.setattr(jax, "devices", lambda: [FakeGPU(1)])
    assert common.choose_chunk(16384, 10**6)[0] == 16384


def test_a_resumed_folder_keeps_its_chunk(tmp_path, monkeypatch):
    opts = {"objects": 65536, "chunk": 0}
    folder = common.RunFolder(str(tmp_path), opts)
    folder.record(chunk_chosen=32768, chunk_why="test")
    prev = common.recorded(str(tmp_path), opts, "chunk_chosen")
    monkeypatch.setattr(jax, "devices", lambda: [FakeGPU(60 * 2**30)])
    assert common.choose_chunk(16384, 65536, prev)[0] == 32768
    assert common.recorded(str(tmp_path), {**opts, "objects": 4096}, "chunk_chosen") is None
    assert common.recorded(str(tmp_path / "none"), opts, "chunk_chosen") is None
