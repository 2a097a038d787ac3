"""An image file's format and pixel size read from its header, without decoding it.

Covers every format the runtime's OpenCV reads: PNG, JPEG, BMP, TIFF (and BigTIFF),
WebP, GIF, AVIF, JPEG 2000 (JP2 and raw codestreams), PNM/PAM/PFM, Sun raster and
Radiance HDR. Used to refuse images above a pixel cap before any memory is spent on them
and to tell images from other files.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import BinaryIO

#: Bytes read from the start of a file to identify it and, for most formats, size it.
HEAD_BYTES = 512
_SCAN_BYTES = 1 << 16  # how far AVIF/JP2 headers are searched for their size box


@dataclass(frozen=True)
class ImageHeader:
    """What a header says: ``format`` name and ``width`` x ``height`` px."""

    format: str
    width: int
    height: int

    @property
    def pixels(self) -> int:
        return self.width * self.height


def _u16(data: bytes, offset: int, order: str = ">") -> int:
    return struct.unpack_from(order + "H", data, offset)[0]


def _u32(data: bytes, offset: int, order: str = ">") -> int:
    return struct.unpack_from(order + "I", data, offset)[0]


def _png(head: bytes, file: BinaryIO) -> tuple[int, int]:
    return _u32(head, 16), _u32(head, 20)


def _gif(head: bytes, file: BinaryIO) -> tuple[int, int]:
    return _u16(head, 6, "<"), _u16(head, 8, "<")


def _bmp(head: bytes, file: BinaryIO) -> tuple[int, int]:
    if _u32(head, 14, "<") == 12:  # BITMAPCOREHEADER: 16-bit sizes
        return _u16(head, 18, "<"), _u16(head, 20, "<")
    width, height = struct.unpack_from("<ii", head, 18)
    return abs(width), abs(height)


def _sun_raster(head: bytes, file: BinaryIO) -> tuple[int, int]:
    return _u32(head, 4), _u32(head, 8)


def _webp(head: bytes, file: BinaryIO) -> tuple[int, int]:
    chunk = head[12:16]
    if chunk == b"VP8X":  # 24-bit canvas width - 1, height - 1
        return 1 + int.from_bytes(head[24:27], "little"), 1 + int.from_bytes(head[27:30], "little")
    if chunk == b"VP8L":  # 14-bit width - 1, height - 1 after the 0x2f signature byte
        bits = _u32(head, 21, "<")
        return 1 + (bits & 0x3FFF), 1 + ((bits >> 14) & 0x3FFF)
    if chunk == b"VP8 ":  # key frame: start code at 23, then 14-bit sizes
        return _u16(head, 26, "<") & 0x3FFF, _u16(head, 28, "<") & 0x3FFF
    raise ValueError("unknown WebP chunk")


_MAX_JPEG_SEGMENTS = 4096
_JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def _jpeg(head: bytes, file: BinaryIO) -> tuple[int, int]:
    """Walk the marker segments from SOI to the first start-of-frame (SOFn)."""
    offset = 2
    for _ in range(_MAX_JPEG_SEGMENTS):
        file.seek(offset)
        marker = file.read(4)
        if len(marker) < 4 or marker[0] != 0xFF:
            raise ValueError("no JPEG frame header")
        if marker[1] == 0xFF:  # fill byte
            offset += 1
            continue
        if marker[1] in _JPEG_SOF:
            frame = file.read(5)  # precision, height, width
            return _u16(frame, 3), _u16(frame, 1)
        if marker[1] == 0x01 or 0xD0 <= marker[1] <= 0xD8:  # markers without a length
            offset += 2
            continue
        offset += 2 + _u16(marker, 2)
    raise ValueError("no JPEG frame header in the first segments")


def _tiff(head: bytes, file: BinaryIO) -> tuple[int, int]:
    """Width and length tags of the first image file directory (classic or BigTIFF)."""
    order = "<" if head[:2] == b"II" else ">"
    big = _u16(head, 2, order) == 43
    offset_format, count_format, entry_size = ("Q", "Q", 20) if big else ("I", "H", 12)
    ifd = struct.unpack_from(order + offset_format, head, 8 if big else 4)[0]
    file.seek(ifd)
    count_size = struct.calcsize(count_format)
    count = struct.unpack(order + count_format, file.read(count_size))[0]
    entries = file.read(min(count, 4096) * entry_size)
    sizes = {}
    for start in range(0, len(entries) - entry_size + 1, entry_size):
        tag, kind = struct.unpack_from(order + "HH", entries, start)
        if tag in (256, 257):  # ImageWidth, ImageLength: SHORT, LONG or LONG8
            value_at = start + (12 if big else 8)
            value_format = {3: "H", 4: "I", 16: "Q"}[kind]
            sizes[tag] = struct.unpack_from(order + value_format, entries, value_at)[0]
    return sizes[256], sizes[257]


def _scan(file: BinaryIO, name: bytes) -> tuple[list[int], bytes]:
    """Offsets just after each box type ``name`` in the file's first bytes, and those bytes."""
    file.seek(0)
    data = file.read(_SCAN_BYTES)
    return [m.end() for m in re.finditer(re.escape(name), data)], data


def _avif(head: bytes, file: BinaryIO) -> tuple[int, int]:
    """The largest 'ispe' (image spatial extents) box: the primary image or its grid."""
    ends, data = _scan(file, b"ispe")
    sizes = [(_u32(data, end + 4), _u32(data, end + 8)) for end in ends if end + 12 <= len(data)]
    return max(sizes, key=lambda s: s[0] * s[1])


def _jp2(head: bytes, file: BinaryIO) -> tuple[int, int]:
    """The 'ihdr' box of a JP2 file: height then width."""
    ends, data = _scan(file, b"ihdr")
    height, width = _u32(data, ends[0]), _u32(data, ends[0] + 4)
    return width, height


def _j2k(head: bytes, file: BinaryIO) -> tuple[int, int]:
    """The SIZ marker of a JPEG 2000 codestream: grid size minus image offset."""
    xsiz, ysiz, xosiz, yosiz = struct.unpack_from(">IIII", head, 8)
    return xsiz - xosiz, ysiz - yosiz


def _text_numbers(head: bytes, count: int) -> list[int]:
    """The first ``count`` integers of a PNM-style header (``#`` comments skipped)."""
    text = re.sub(rb"#[^\n]*", b" ", head[2:])
    return [int(v) for v in text.split()[:count]]


def _pnm(head: bytes, file: BinaryIO) -> tuple[int, int]:
    if head[:2] == b"P7":  # PAM: WIDTH and HEIGHT lines
        fields = dict(re.findall(rb"^(WIDTH|HEIGHT)\s+(\d+)", head, re.MULTILINE))
        return int(fields[b"WIDTH"]), int(fields[b"HEIGHT"])
    width, height = _text_numbers(head, 2)
    return width, height


def _hdr(head: bytes, file: BinaryIO) -> tuple[int, int]:
    """Radiance: the resolution line after the blank line, e.g. ``-Y 480 +X 640``."""
    match = re.search(rb"\n\n([-+])([XY]) (\d+) ([-+])([XY]) (\d+)", head)
    if match is None:
        raise ValueError("no Radiance resolution line")
    sizes = {match[2]: int(match[3]), match[5]: int(match[6])}
    return sizes[b"X"], sizes[b"Y"]


_Parser = Callable[[bytes, BinaryIO], tuple[int, int]]
_SIGNATURES: list[tuple[str, re.Pattern[bytes], _Parser]] = [
    ("PNG", re.compile(rb"\x89PNG\r\n\x1a\n"), _png),
    ("JPEG", re.compile(rb"\xff\xd8\xff"), _jpeg),
    ("GIF", re.compile(rb"GIF8[79]a"), _gif),
    ("BMP", re.compile(rb"BM.{12}(?:\x0c|\x28|\x38|\x40|\x6c|\x7c)\x00\x00\x00", re.DOTALL), _bmp),
    ("TIFF", re.compile(rb"II\*\x00|MM\x00\*|II\+\x00|MM\x00\+"), _tiff),
    ("WebP", re.compile(rb"RIFF.{4}WEBP", re.DOTALL), _webp),
    ("AVIF", re.compile(rb".{4}ftyp(?:avif|avis|mif1|msf1)", re.DOTALL), _avif),
    ("JPEG 2000", re.compile(rb"\x00\x00\x00\x0cjP  \r\n\x87\n"), _jp2),
    ("JPEG 2000", re.compile(rb"\xff\x4f\xff\x51"), _j2k),
    ("PNM", re.compile(rb"P[1-7]\s"), _pnm),
    ("PFM", re.compile(rb"P[Ff]\s"), _pnm),
    ("Sun raster", re.compile(rb"\x59\xa6\x6a\x95"), _sun_raster),
    ("Radiance HDR", re.compile(rb"#\?(?:RADIANCE|RGBE)"), _hdr),
]


def image_format(head: bytes) -> str | None:
    """The image format whose signature starts ``head`` (the first bytes of a file), or None."""
    for name, signature, _ in _SIGNATURES:
        if signature.match(head):
            return name
    return None


def read_header(file: BinaryIO) -> ImageHeader | None:
    """Format and size from an open binary file, or None when not a known image header.

    A header whose format is recognised but whose size fields are missing or truncated
    also gives None (the decoder then decides).
    """
    head = file.read(HEAD_BYTES)
    for name, signature, parse in _SIGNATURES:
        if signature.match(head):
            try:
                width, height = parse(head, file)
            except (struct.error, ValueError, KeyError, IndexError):
                return None
            return ImageHeader(name, int(width), int(height))
    return None
