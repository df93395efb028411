#!/usr/bin/python3
"""make_io_vectors.py — golden .npy / .safetensors files for tests/test_io.c.

Writes tiny files under tests/data/io/ with numpy (the oracle for .npy) and a
hand-written safetensors layout (struct + json, as the safetensors package
does it: u64 LE header length, compact JSON, header padded with spaces to a
multiple of 8, data packed in header order).  Values are simple formulas
(i / 7 rounded to float32, ...) that the C test recomputes independently.

Run from the repository root:  /usr/bin/python3 tools/make_io_vectors.py
"""
import io
import json
import os
import struct
import zlib

import numpy as np

OUT = "tests/data/io"


def save(name, arr, version=None):
    path = os.path.join(OUT, name)
    with open(path, "wb") as f:
        if version is None:
            np.save(f, arr)
        else:
            np.lib.format.write_array(f, arr, version=version)


def f32_seq(n, scale=7.0):
    # i / scale, rounded once from double to float32 (C: (float)(i / scale))
    return (np.arange(n, dtype=np.float64) / scale - 1.0).astype(np.float32)


def main():
    os.makedirs(OUT, exist_ok=True)
    # readers and byte-identical writer checks: np.save, version 1.0
    save("f32_1d.npy", f32_seq(3))
    save("f32_2d.npy", f32_seq(6).reshape(2, 3))
    save("f32_3d.npy", f32_seq(24).reshape(2, 3, 4))
    save("f32_scalar.npy", np.float32(-2.5))
    save("f32_empty.npy", np.zeros((0, 4), np.float32))
    save("f32_col.npy", f32_seq(1000).reshape(1000, 1))
    save("f64_1d.npy", np.arange(5, dtype=np.float64) / 3.0)
    save("i8_2d.npy", (np.arange(6) * 50 - 128).astype(np.int8).reshape(3, 2))
    save("u8_1d.npy", (np.arange(7) * 40).astype(np.uint8))
    save("i16_1d.npy", (np.arange(4) * 20000 - 30000).astype(np.int16))
    save("i32_1d.npy", (np.arange(4) * 1000000007 - 2000000000).astype(np.int32))
    save("i64_1d.npy", np.array([-(2**62), -1, 0, 2**62 + 12345], dtype=np.int64))
    # other header versions numpy can write
    save("f32_v2.npy", f32_seq(6).reshape(2, 3), version=(2, 0))
    save("f32_v3.npy", f32_seq(6).reshape(2, 3), version=(3, 0))
    # rejections made by numpy itself
    save("bad_fortran.npy", np.asfortranarray(f32_seq(6).reshape(2, 3)))
    save("bad_bigendian.npy", f32_seq(3).astype(">f4"))
    save("bad_f16.npy", np.zeros(3, np.float16))
    save("bad_nan.npy", np.array([1.0, np.nan, 2.0], np.float32))
    save("bad_inf.npy", np.array([1.0, 2.0, -np.inf], np.float32))
    save("bad_object.npy", np.array([1.0, 2.0], dtype=[("a", "<f4")]))

    # safetensors, laid out as st_writer_save writes it
    tensors = [
        ("w", np.float32, f32_seq(6).reshape(2, 3)),
        ("q", np.int8, (np.arange(4) * 60 - 100).astype(np.int8).reshape(4)),
        ("step", np.int64, np.array(123456789012, dtype=np.int64).reshape(())),
        ("empty", np.float32, np.zeros((0, 2), np.float32)),
        ("b", np.float64, np.arange(3, dtype=np.float64) / 3.0),
    ]
    names = {np.float32: "F32", np.int8: "I8", np.int64: "I64", np.float64: "F64"}
    header = {"__metadata__": {"format": "mola", "note": "tab\there \"quoted\""}}
    data = b""
    for name, dt, arr in tensors:
        raw = np.ascontiguousarray(arr, dtype=np.dtype(dt).newbyteorder("<")).tobytes()
        header[name] = {"dtype": names[dt], "shape": list(arr.shape),
                        "data_offsets": [len(data), len(data) + len(raw)]}
        data += raw
    # the integrity entry st_writer_save writes last in the metadata (ref/io/safetensors.c
    # st_check_crc): zlib's CRC-32 of the data section
    header["__metadata__"]["mola_crc32"] = "%08x" % zlib.crc32(data)
    h = json.dumps(header, separators=(",", ":")).encode()
    h += b" " * (-len(h) % 8)
    with open(os.path.join(OUT, "small.safetensors"), "wb") as f:
        f.write(struct.pack("<Q", len(h)) + h + data)


if __name__ == "__main__":
    main()
