"""Rebuilding a complete log from a torn one: :func:`recover_log`.

A writer killed mid-run (SIGKILL, power loss, a full disk) leaves an MCAP file without
its summary; every chunk it finished is on disk (the writer writes through after each).
:func:`salvage_records` streams the complete records of such a file and stops quietly at
the torn tail; :func:`recover_log` writes them to a new, complete file that every reader
opens (``robustness recover``).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from .reader import MAGIC, LogReadError, mcap_errors
from .writer import DEFAULT_CHUNK_SIZE, LIBRARY


@dataclass
class RecoverReport:
    path: Path            # the rebuilt file
    chunks: int           # complete chunks recovered
    messages: int
    dropped_bytes: int    # bytes after the last readable record (the lost tail)
    was_complete: bool    # the input already had a footer


def recover_log(path: str | os.PathLike, out: str | os.PathLike | None = None) -> RecoverReport:
    """Rebuild a complete MCAP file (summary, indexes) from the readable part of a truncated
    one, e.g. a log whose writer was killed. Every complete chunk is kept; the torn tail is
    dropped. ``out`` defaults to ``<name>.recovered.mcap`` next to the input; ``out == path``
    replaces the input (through a temporary file). Raises :class:`~.reader.LogReadError`
    when the input is not MCAP or the output cannot be written."""
    path = Path(path)
    out = Path(out) if out is not None else path.with_name(path.stem + ".recovered.mcap")
    stats: dict = {}
    records = salvage_records(path, stats)  # checks the input before anything is written
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
        os.close(fd)
        tmp = Path(tmp_name)
        try:
            with open(tmp, "wb") as fh:
                kept = _rewrite(records, fh)
            os.replace(tmp, out)
        finally:
            if tmp.exists():
                tmp.unlink()
    except OSError as exc:
        raise LogReadError(f"{out}: cannot write the recovered log: {exc.strerror or exc}") from None
    return RecoverReport(out, stats["chunks"], kept, stats["dropped_bytes"], stats["complete"])


def _rewrite(records: Iterator, fh) -> int:
    """Write salvaged records as a complete MCAP file to ``fh``; returns the messages kept."""
    writer = McapWriter(fh, chunk_size=DEFAULT_CHUNK_SIZE, compression=CompressionType.ZSTD)
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    started = False
    kept = 0
    for r in records:  # streamed: schemas and channels come before their messages
        if isinstance(r, Header):
            if not started:
                writer.start(profile=r.profile, library=r.library or LIBRARY)
                started = True
        elif isinstance(r, Schema):
            if r.id not in schema_ids:
                schema_ids[r.id] = writer.register_schema(r.name, r.encoding, r.data)
        elif isinstance(r, Channel):
            if r.id not in channel_ids:
                channel_ids[r.id] = writer.register_channel(
                    r.topic, r.message_encoding, schema_ids.get(r.schema_id, 0), dict(r.metadata))
        elif isinstance(r, Message):
            if r.channel_id in channel_ids:
                writer.add_message(channel_ids[r.channel_id], r.log_time, r.data, r.publish_time, r.sequence)
                kept += 1
        elif isinstance(r, Metadata):
            writer.add_metadata(r.name, dict(r.metadata))
    writer.finish()
    return kept


def salvage_records(path: str | os.PathLike, stats: dict | None = None) -> Iterator:
    """Stream every complete record of a possibly truncated MCAP file, in file order.

    Yields ``Header``, ``Schema``, ``Channel``, ``Message`` and ``Metadata`` records (those
    inside chunks unpacked), stopping quietly at the torn tail or at the first damaged
    chunk. ``stats``, when given, is filled with ``chunks`` (complete chunks read),
    ``dropped_bytes`` (after the last good record) and ``complete`` (the file had its
    footer). Raises :class:`~.reader.LogReadError` at once when the file is missing or not MCAP."""
    path = Path(path)
    if not path.exists():
        raise LogReadError(f"{path}: no such file")
    if path.is_dir():
        raise LogReadError(f"{path}: is a directory, not an MCAP log file")
    size = path.stat().st_size
    with path.open("rb") as fh:
        head = fh.read(len(MAGIC))
        if head != MAGIC:
            what = "it is empty" if size == 0 else f"it starts with {head[:8]!r}"
            raise LogReadError(f"{path}: not an MCAP file ({what}), nothing to recover")
    stats = {} if stats is None else stats
    stats.update(chunks=0, dropped_bytes=0, complete=False)
    return _salvage(path, size, stats)


def _salvage(path: Path, size: int, stats: dict) -> Iterator:
    errors = mcap_errors()
    with path.open("rb") as fh:
        records = StreamReader(fh, emit_chunks=True, record_size_limit=size).records
        good_end = len(MAGIC)
        seen_header = False
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except errors:  # the torn tail
                break
            if isinstance(record, Header):
                seen_header = True
                yield record
            elif isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except errors:
                    break  # a damaged chunk: keep what came before it
                stats["chunks"] += 1
                yield from (r for r in inner if isinstance(r, (Schema, Channel, Message)))
            elif isinstance(record, (Schema, Channel, Message, Metadata)):
                yield record
            elif isinstance(record, DataEnd):
                good_end = fh.tell()
                tail_ok = size >= good_end + len(MAGIC)
                fh.seek(size - len(MAGIC))
                stats["complete"] = tail_ok and fh.read(len(MAGIC)) == MAGIC
                if stats["complete"]:
                    good_end = size
                break  # the summary only repeats what the data section had
            elif isinstance(record, Footer):
                stats["complete"] = True
                good_end = size
                break
            good_end = fh.tell()
        if not seen_header:
            raise LogReadError(f"{path}: MCAP file without a readable header, nothing to recover")
        stats["dropped_bytes"] = max(0, size - good_end)
