"""Seeds and mutations for fuzzing every mesh reader (``worker.repair.io``), shared by the short CI
test (tests/repair/test_fuzz_readers.py) and the long run (bench/fuzz_readers.py).

Seeds: small files of ``../shared/corpus`` (one directory up from the repository) when it is
there, else generated meshes in every format. A case is a seed mutated by hypothesis (bytes
flipped, cut, repeated, spliced, numbers made huge or NaN) or raw bytes; the property is that
``read_mesh`` returns a mesh or raises one of our InvalidMeshError codes, nothing else, and
answers within a second.
"""

from __future__ import annotations

import io
import time
import warnings
import zipfile
from pathlib import Path

import numpy as np
from hypothesis import strategies as st

from tests.meshes import ascii_stl, cube, obj_bytes, stl_bytes, threemf_bytes
from worker.repair.errors import InvalidMeshError
from worker.repair.io.formats import read_mesh

CORPUS = Path(__file__).resolve().parents[3] / "shared" / "corpus"
FORMATS = ("stl", "obj", "ply", "off", "3mf")
MAX_SEED_BYTES = 48 * 1024
SECOND = 1.0


def _ply(v: np.ndarray, f: np.ndarray) -> bytes:
    head = (f"ply\nformat ascii 1.0\nelement vertex {len(v)}\nproperty float x\nproperty float y\n"
            f"property float z\nelement face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n")
    return (head + "".join(f"{x} {y} {z}\n" for x, y, z in v) + "".join(f"3 {a} {b} {c}\n" for a, b, c in f)).encode()


def _off(v: np.ndarray, f: np.ndarray) -> bytes:
    return (f"OFF\n{len(v)} {len(f)} 0\n" + "".join(f"{x} {y} {z}\n" for x, y, z in v)
            + "".join(f"3 {a} {b} {c}\n" for a, b, c in f)).encode()


def generated_seeds() -> list[tuple[str, bytes]]:
    v, f = cube()
    return [("stl", stl_bytes(v, f)), ("stl", ascii_stl(v, f)), ("obj", obj_bytes(v, f)), ("ply", _ply(v, f)),
            ("off", _off(v, f)), ("3mf", threemf_bytes(v, f))]


def corpus_seeds(corpus: Path = CORPUS, limit_per_format: int = 6) -> list[tuple[str, bytes]]:
    seeds: list[tuple[str, bytes]] = []
    if not corpus.is_dir():
        return seeds
    for fmt in FORMATS:
        files = sorted(p for p in corpus.rglob(f"*.{fmt}") if p.is_file() and p.stat().st_size <= MAX_SEED_BYTES)
        seeds += [(fmt, p.read_bytes()) for p in files[:limit_per_format]]
    return seeds


def seeds() -> list[tuple[str, bytes]]:
    return corpus_seeds() + generated_seeds()


_NUMBERS = [b"nan", b"inf", b"-inf", b"1e309", b"-0", b"99999999999999999999", b"4294967295", b"-1", b"0"]


@st.composite
def mutated(draw: st.DrawFn, pool: list[tuple[str, bytes]]) -> tuple[str, bytes]:
    fmt, data = draw(st.sampled_from(pool))
    buf = bytearray(data)
    for _ in range(draw(st.integers(0, 6))):
        op = draw(st.sampled_from(["flip", "cut", "insert", "repeat", "number", "zip_entry"]))
        at = draw(st.integers(0, max(0, len(buf) - 1)))
        if op == "flip" and buf:
            buf[at] ^= 1 << draw(st.integers(0, 7))
        elif op == "cut":
            del buf[at:at + draw(st.integers(1, max(1, len(buf) // 2)))]
        elif op == "insert":
            buf[at:at] = draw(st.binary(min_size=1, max_size=64))
        elif op == "repeat":
            buf[at:at] = bytes(buf[at:at + 64]) * draw(st.integers(1, 50))
        elif op == "number":
            buf[at:at] = b" " + draw(st.sampled_from(_NUMBERS)) + b" "
        elif op == "zip_entry" and fmt == "3mf":
            buf = bytearray(_mutate_model_part(bytes(buf), draw(st.binary(max_size=256))))
    if draw(st.booleans()) and draw(st.integers(0, 9)) == 0:
        return fmt, draw(st.binary(max_size=4096))
    return fmt, bytes(buf)


def _mutate_model_part(data: bytes, junk: bytes) -> bytes:
    """Splice junk into the 3MF's model XML (so lib3mf parses broken XML, not only broken zips)."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            parts = {name: zf.read(name) for name in zf.namelist()}
    except Exception:  # a mutation broke the zip itself: leave it to the reader
        return data
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as zf:
        for name, body in parts.items():
            if name.lower().endswith(".model") and body:
                cut = len(body) // 2
                body = body[:cut] + junk + body[cut:]
            zf.writestr(name, body)
    return out.getvalue()


def warm_up() -> None:
    """Read one file of each format untimed: the first read imports the loaders (trimesh, lib3mf)."""
    for fmt, data in generated_seeds():
        try:
            read_mesh(data, filename_hint=f"warm.{fmt}")
        except InvalidMeshError:
            pass


def check_one(fmt: str, data: bytes) -> str:
    """Read ``data``: "mesh" or the error code; raises AssertionError on anything else or > 1 s."""
    started = time.perf_counter()
    try:
        with warnings.catch_warnings():  # numpy/trimesh RuntimeWarnings on absurd values are not failures
            warnings.simplefilter("ignore")
            result = read_mesh(data, filename_hint=f"fuzz.{fmt}")
        outcome = "mesh"
        assert result.vertices.ndim == 2 and result.faces.ndim == 2
    except InvalidMeshError as exc:
        outcome = exc.code
    elapsed = time.perf_counter() - started
    assert elapsed < SECOND, f"{fmt}: {elapsed:.2f} s for {len(data)} bytes"
    return outcome
