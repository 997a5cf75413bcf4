"""Memory budgets of streamed outputs: a piece holds at most 256 MiB, or a quarter of the
memory available if that is less, and never fewer than two samples."""

from spallkit.io import memory


def test_a_piece_is_a_quarter_of_the_memory_available(monkeypatch):
    monkeypatch.setattr(memory, "available_bytes", lambda: 4.0e8)  # 400 MB: 100 MB a piece
    assert memory.piece_samples(1000.0, 10**9) == 100_000


def test_a_piece_is_at_most_256_mib(monkeypatch):
    monkeypatch.setattr(memory, "available_bytes", lambda: 64.0 * 2**30)
    assert memory.piece_samples(1024.0, 10**9) == 2**18
    monkeypatch.setattr(memory, "available_bytes", lambda: None)  # unknown: the same cap
    assert memory.piece_samples(1024.0, 10**9) == 2**18


def test_a_piece_is_never_longer_than_the_record_nor_shorter_than_two(monkeypatch):
    monkeypatch.setattr(memory, "available_bytes", lambda: 1.0e3)
    assert memory.piece_samples(1.0e6, 10**9) == 2
    assert memory.piece_samples(8.0, 5) == 5


def test_the_memory_available_is_positive_where_known():
    free = memory.available_bytes()
    assert free is None or free > 0
