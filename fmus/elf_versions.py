"""The glibc / libstdc++ symbol versions an ELF shared object needs (its ``.gnu.version_r``).

A binary built against a newer C library records, per library it links (``libc.so.6``,
``libstdc++.so.6``, ...), the symbol versions it needs (``GLIBC_2.35``, ``GLIBCXX_3.4.30``);
the dynamic linker refuses it on a system whose library lacks one. :func:`needed_versions`
reads them from the file itself (no binutils needed), :func:`needed_libraries` the libraries
it links (DT_NEEDED), :func:`floor` takes the highest version of each family over many
binaries: the platform floor of a portable FMU.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from .errors import ElfError

SHT_GNU_VERNEED = 0x6FFFFFFE
SHT_DYNAMIC = 6
DT_NULL, DT_NEEDED = 0, 1
FAMILIES = ("GLIBC", "GLIBCXX", "CXXABI", "GCC")  # version-name prefixes the floor reports

# The glibc of each Debian release and Ubuntu LTS release (their published package versions).
DEBIAN_GLIBC = (((2, 28), "Debian 10"), ((2, 31), "Debian 11"), ((2, 36), "Debian 12"),
                ((2, 41), "Debian 13"))
UBUNTU_LTS_GLIBC = (((2, 27), "Ubuntu 18.04"), ((2, 31), "Ubuntu 20.04"),
                    ((2, 35), "Ubuntu 22.04"), ((2, 39), "Ubuntu 24.04"))


def _sections(data: bytes, where: str) -> list[tuple[int, ...]]:
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        raise ElfError(f"{where}: not a 64-bit little-endian ELF file")
    try:
        shoff, = struct.unpack_from("<Q", data, 0x28)
        shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
        return [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize)
                for i in range(shnum)]
    except struct.error as e:
        raise ElfError(f"{where}: malformed ELF file ({e})") from e


def _string(data: bytes, table: int, at: int) -> str:
    end = data.index(b"\0", table + at)
    return data[table + at:end].decode("ascii", "replace")


def needed_versions(elf: Path | bytes, where: str = "") -> dict[str, set[str]]:
    """{linked library: symbol versions needed from it} of an ELF file (a path or its
    bytes); empty for a file that needs no versioned symbol."""
    data = Path(elf).read_bytes() if isinstance(elf, Path) else elf
    where = where or str(elf if isinstance(elf, Path) else "ELF data")
    sections = _sections(data, where)
    out: dict[str, set[str]] = {}
    try:
        for _name, kind, _fl, _addr, offset, _size, link, info, _al, _es in sections:
            if kind != SHT_GNU_VERNEED:
                continue
            strtab = sections[link][4]
            pos = offset
            for _ in range(info):  # Elf64_Verneed entries
                _ver, cnt, file_at, aux, nxt = struct.unpack_from("<HHIII", data, pos)
                names = out.setdefault(_string(data, strtab, file_at), set())
                apos = pos + aux
                for _ in range(cnt):  # Elf64_Vernaux entries
                    _hash, _flags, _other, name_at, anext = struct.unpack_from(
                        "<IHHII", data, apos)
                    names.add(_string(data, strtab, name_at))
                    apos += anext
                pos += nxt
    except (struct.error, IndexError, ValueError) as e:
        raise ElfError(f"{where}: malformed version section ({e})") from e
    return out


def needed_libraries(elf: Path | bytes, where: str = "") -> list[str]:
    """The DT_NEEDED entries (sonames the dynamic linker loads with it) of an ELF file."""
    data = Path(elf).read_bytes() if isinstance(elf, Path) else elf
    where = where or str(elf if isinstance(elf, Path) else "ELF data")
    out = []
    try:
        for _name, kind, _fl, _addr, offset, size, link, _info, _al, _es in _sections(data,
                                                                                    where):
            if kind != SHT_DYNAMIC:
                continue
            strtab = _sections(data, where)[link][4]
            for pos in range(offset, offset + size, 16):
                tag, value = struct.unpack_from("<qQ", data, pos)
                if tag == DT_NULL:
                    break
                if tag == DT_NEEDED:
                    out.append(_string(data, strtab, value))
    except (struct.error, IndexError, ValueError) as e:
        raise ElfError(f"{where}: malformed dynamic section ({e})") from e
    return out


def is_elf(data: bytes) -> bool:
    return data[:4] == b"\x7fELF"


def _key(version: str) -> tuple[int, ...]:
    return tuple(int(p) for p in version.split("_", 1)[1].split(".") if p.isdigit())


@dataclass(frozen=True)
class Floor:
    """The highest needed version of each family over a set of binaries, and which binary
    needs it (the one that bounds the floor)."""

    highest: dict[str, str] = field(default_factory=dict)  # family -> e.g. "GLIBC_2.35"
    bounded_by: dict[str, list[str]] = field(default_factory=dict)  # family -> binaries

    def glibc(self) -> str:
        """e.g. "2.35" (or "" if no binary needs a versioned glibc symbol)."""
        return self.highest.get("GLIBC", "").partition("_")[2]

    def distributions(self) -> str:
        """"Debian N, Ubuntu M and later": the first release of each whose glibc is at
        least the floor."""
        v = _key(self.highest.get("GLIBC", "GLIBC_0"))
        first = [next((name for glibc, name in releases if glibc >= v), None)
                 for releases in (DEBIAN_GLIBC, UBUNTU_LTS_GLIBC)]
        if None in first:
            return f"distributions with glibc >= {self.glibc()}"
        return f"{first[0]}, {first[1]} and later"

    def union(self, other: Floor) -> Floor:
        """The floor of both sets of binaries."""
        highest, bounded = dict(self.highest), {k: list(v) for k, v in self.bounded_by.items()}
        for family, top in other.highest.items():
            if family not in highest or _key(top) > _key(highest[family]):
                highest[family], bounded[family] = top, list(other.bounded_by[family])
            elif top == highest[family]:
                bounded[family] += [b for b in other.bounded_by[family]
                                    if b not in bounded[family]]
        return Floor(highest, bounded)


def floor(binaries: Iterable[tuple[str, Path | bytes]]) -> Floor:
    """The :class:`Floor` over ``(name, ELF file path or bytes)`` pairs."""
    highest: dict[str, str] = {}
    bounded: dict[str, list[str]] = {}
    for name, elf in binaries:
        for versions in needed_versions(elf, name).values():
            for family in FAMILIES:
                mine = [v for v in versions if v.startswith(family + "_") and _key(v)]
                if not mine:
                    continue
                top = max(mine, key=_key)
                if family not in highest or _key(top) > _key(highest[family]):
                    highest[family], bounded[family] = top, [name]
                elif top == highest[family] and name not in bounded[family]:
                    bounded[family].append(name)
    return Floor(highest, bounded)
