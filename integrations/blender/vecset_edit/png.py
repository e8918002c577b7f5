"""Minimal PNG reading and writing (8-bit, non-interlaced) with zlib and struct only."""

import struct
import zlib

_CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}  # colour type -> channels
_TYPES = {1: 0, 2: 4, 3: 2, 4: 6}  # channels -> colour type


def _chunk(kind, data):
    body = kind + data
    return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)


def encode(width, height, channels, data):
    """PNG bytes of 8-bit pixels given row by row, top row first (len = w * h * channels)."""
    if channels not in _TYPES:
        raise ValueError("channels: expected 1, 2, 3 or 4, got %r" % (channels,))
    data = bytes(data)
    stride = width * channels
    if len(data) != stride * height:
        raise ValueError("pixel data: expected %d bytes, got %d" % (stride * height, len(data)))
    raw = b"".join(b"\x00" + data[y * stride:(y + 1) * stride] for y in range(height))
    header = struct.pack(">IIBBBBB", width, height, 8, _TYPES[channels], 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", header) +
            _chunk(b"IDAT", zlib.compress(raw, 6)) + _chunk(b"IEND", b""))


def write(path, width, height, channels, data):
    """Writes encode(...) to path."""
    with open(path, "wb") as f:
        f.write(encode(width, height, channels, data))


def _paeth(a, b, c):
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    if pa <= pb and pa <= pc:
        return a
    return b if pb <= pc else c


def decode(blob):
    """(width, height, channels, pixels) of an 8-bit PNG; pixels top row first."""
    if blob[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG file")
    pos, idat, header = 8, [], None
    while pos < len(blob):
        (length,) = struct.unpack(">I", blob[pos:pos + 4])
        kind = blob[pos + 4:pos + 8]
        data = blob[pos + 8:pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", data)
        elif kind == b"IDAT":
            idat.append(data)
        elif kind == b"IEND":
            break
    if header is None:
        raise ValueError("PNG without IHDR")
    width, height, depth, ctype, _, _, interlace = header
    if depth != 8 or ctype not in _CHANNELS or interlace:
        raise ValueError("PNG: only 8-bit non-interlaced grey/RGB(A) is read "
                         "(depth %d, colour type %d, interlace %d)" % (depth, ctype, interlace))
    ch = _CHANNELS[ctype]
    stride = width * ch
    raw = zlib.decompress(b"".join(idat))
    out = bytearray(stride * height)
    prev = bytearray(stride)
    for y in range(height):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        if f == 1:
            for i in range(ch, stride):
                line[i] = (line[i] + line[i - ch]) & 255
        elif f == 2:
            for i in range(stride):
                line[i] = (line[i] + prev[i]) & 255
        elif f == 3:
            for i in range(stride):
                left = line[i - ch] if i >= ch else 0
                line[i] = (line[i] + ((left + prev[i]) >> 1)) & 255
        elif f == 4:
            for i in range(stride):
                left = line[i - ch] if i >= ch else 0
                up_left = prev[i - ch] if i >= ch else 0
                line[i] = (line[i] + _paeth(left, prev[i], up_left)) & 255
        elif f != 0:
            raise ValueError("PNG: bad filter type %d in row %d" % (f, y))
        out[y * stride:(y + 1) * stride] = line
        prev = line
    return width, height, ch, bytes(out)


def read(path):
    """decode() of a file."""
    with open(path, "rb") as f:
        return decode(f.read())
