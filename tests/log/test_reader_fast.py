"""The reader's fast record parsing against mcap's own (breakup_chunk, MessageIndex.read)."""

import dataclasses
import io
import zlib

import pytest
from mcap.data_stream import ReadDataStream
from mcap.records import Chunk, MessageIndex
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk

from pbrl.log.reader import _chunk_records, _message_index
from tests.helpers import write_tiny_log


def _records(path):
    with open(path, "rb") as f:
        return list(StreamReader(f, emit_chunks=True, validate_crcs=True).records)


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_chunk_records_equal_mcaps_breakup_chunk(tmp_path, compression):
    write_tiny_log(tmp_path / "log.mcap", episodes=3, compression=compression)
    chunks = [r for r in _records(tmp_path / "log.mcap") if isinstance(r, Chunk)]
    assert len(chunks) == 3 and {c.compression for c in chunks} == {"" if compression == "none" else compression}
    for chunk in chunks:
        assert _chunk_records(chunk) == breakup_chunk(chunk, validate_crc=True)  # schemas, channels, messages


def test_chunk_damage_is_refused(tmp_path):
    write_tiny_log(tmp_path / "tiny.mcap", generations=1)
    chunk = next(r for r in _records(tmp_path / "tiny.mcap") if isinstance(r, Chunk))
    plain = dataclasses.replace(chunk, compression="", data=_decompressed(chunk))
    with pytest.raises(CRCValidationError):  # mcap's own check, on the chunk's decompressed bytes
        _chunk_records(dataclasses.replace(plain, data=_flip(plain.data, 40)))
    with pytest.raises(ValueError, match="opcode"):  # the first record's opcode, CRC fixed up
        bad = bytes([0x7F]) + plain.data[1:]
        _chunk_records(dataclasses.replace(plain, data=bad, uncompressed_crc=zlib.crc32(bad)))
    with pytest.raises(ValueError, match="past the chunk's end"):
        bad = plain.data[:-3]
        _chunk_records(
            dataclasses.replace(plain, data=bad, uncompressed_size=len(bad), uncompressed_crc=zlib.crc32(bad))
        )


def test_message_index_equals_mcaps(tmp_path):
    write_tiny_log(tmp_path / "tiny.mcap", generations=2)
    indexes = [r for r in _records(tmp_path / "tiny.mcap") if isinstance(r, MessageIndex)]
    assert indexes and any(len(r.records) == 4 for r in indexes)
    for index in indexes:
        content = index.channel_id.to_bytes(2, "little") + (16 * len(index.records)).to_bytes(4, "little")
        content += b"".join(t.to_bytes(8, "little") + o.to_bytes(8, "little") for t, o in index.records)
        assert _message_index(content) == MessageIndex.read(ReadDataStream(io.BytesIO(content))) == index
    with pytest.raises(ValueError):
        _message_index(content[:-1])


def _decompressed(chunk: Chunk) -> bytes:
    import zstandard

    return zstandard.decompress(chunk.data, chunk.uncompressed_size)


def _flip(data: bytes, at: int) -> bytes:
    out = bytearray(data)
    out[at] ^= 0x01
    return bytes(out)
