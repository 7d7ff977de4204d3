#!/usr/bin/env python3
"""Memory use of a linked Teensy 4.x ELF, printed the way PJRC's teensy_size does.

PlatformIO's teensy platform runs ``teensy_size firmware.elf`` after every
Teensy 4 link; the Teensyduino tools ship it as a binary, which an offline
package set (tools/pio_offline.py) does not have. This is our own
implementation of the same arithmetic, standard library only: it reads the
section sizes from the ELF's section headers and the model from the linker
script's ``_teensy_model_identifier`` symbol.

Teensy 4 memory (imxrt1062_t41.ld): RAM1 is 512 KB of tightly coupled memory
shared in 32 KB blocks between ITCM (code run from RAM: ``.text.itcm`` and
``.ARM.exidx``) and DTCM (``.data`` + ``.bss``); the stack grows down from the
top of DTCM, so RAM1's "free for local variables" is the stack's headroom.
RAM2 (OCRAM, 512 KB) holds ``.bss.dma`` and the heap.

Usage: ``teensy_size.py FILE.elf`` (exit 1 when the image does not fit, as
the original) or ``--json`` for the numbers as one JSON object.
"""

from __future__ import annotations

import json
import struct
import sys
from pathlib import Path

KB = 1024
RAM1_BYTES = 512 * KB
RAM2_BYTES = 512 * KB
ITCM_BLOCK = 32 * KB
# Flash for the program, by model id (0x24 Teensy 4.0, 0x25 4.1, 0x26 MicroMod).
FLASH_BYTES = {0x24: 1984 * KB, 0x25: 7936 * KB, 0x26: 16128 * KB}
MODEL_NAMES = {0x24: "Teensy 4.0", 0x25: "Teensy 4.1", 0x26: "Teensy MicroMod"}
MODEL_SYMBOL = b"_teensy_model_identifier"
SHT_SYMTAB = 2
PREFIX = "teensy_size: "


class ElfError(ValueError):
    """Not a 32-bit little-endian ELF, or no Teensy model symbol in it."""


def _sections(data: bytes) -> dict[str, tuple[int, int, int, int]]:
    """Section name -> (type, offset, size, entsize) of an ELF32 LE file."""
    if data[:4] != b"\x7fELF" or data[4] != 1 or data[5] != 1:
        raise ElfError("not a 32-bit little-endian ELF file")
    shoff, = struct.unpack_from("<I", data, 0x20)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", data, 0x2E)
    headers = [struct.unpack_from("<IIIIIIIIII", data, shoff + i * shentsize) for i in range(shnum)]
    names_off = headers[shstrndx][4]
    out = {}
    for name, sh_type, _flags, _addr, offset, size, _link, _info, _align, entsize in headers:
        end = data.index(b"\0", names_off + name)
        out[data[names_off + name:end].decode()] = (sh_type, offset, size, entsize)
    return out


def _model(data: bytes, sections: dict[str, tuple[int, int, int, int]]) -> int:
    symtab = next((s for s in sections.values() if s[0] == SHT_SYMTAB), None)
    strtab = sections.get(".strtab")
    if symtab is None or strtab is None:
        raise ElfError("no symbol table: cannot tell the Teensy model")
    _, offset, size, entsize = symtab
    for i in range(size // entsize):
        name, value = struct.unpack_from("<II", data, offset + i * entsize)
        start = strtab[1] + name
        if data[start:start + len(MODEL_SYMBOL) + 1] == MODEL_SYMBOL + b"\0":
            return value
    raise ElfError("no _teensy_model_identifier symbol: not a Teensy 4 image")


def memory_usage(elf: Path) -> dict[str, int | str]:
    """Bytes per region of a linked Teensy 4 image, as teensy_size adds them up."""
    data = elf.read_bytes()
    sections = _sections(data)
    model = _model(data, sections)
    if model not in FLASH_BYTES:
        raise ElfError(f"model id 0x{model:02X} is not a Teensy 4")

    def size(name: str) -> int:
        return sections[name][2] if name in sections else 0

    itcm = size(".text.itcm") + size(".ARM.exidx")
    itcm_total = -(-itcm // ITCM_BLOCK) * ITCM_BLOCK  # whole 32 KB blocks
    dtcm = size(".data") + size(".bss")
    flash_total = (size(".text.headers") + size(".text.code") + size(".text.progmem") + itcm
                   + size(".data") + size(".text.csf"))
    return {
        "model": MODEL_NAMES[model],
        "flash_code": size(".text.code") + itcm,
        "flash_data": size(".text.progmem") + size(".data"),
        "flash_headers": size(".text.headers") + size(".text.csf"),
        "flash_free": FLASH_BYTES[model] - flash_total,
        "ram1_code": itcm_total,
        "ram1_code_used": itcm,
        "ram1_variables": dtcm,
        "ram1_free": RAM1_BYTES - itcm_total - dtcm,
        "ram2_variables": size(".bss.dma"),
        "ram2_free": RAM2_BYTES - size(".bss.dma"),
        "extram_variables": size(".bss.extram"),
    }


def report(u: dict[str, int | str]) -> tuple[list[str], bool]:
    """teensy_size's lines, and whether the image fits."""
    fits = int(u["flash_free"]) >= 0 and int(u["ram1_free"]) > 0 and int(u["ram2_free"]) >= 0
    lines = [
        f"{PREFIX}Memory Usage on {u['model']}:",
        f"{PREFIX}  FLASH: code:{u['flash_code']}, data:{u['flash_data']}, "
        f"headers:{u['flash_headers']}   free for files:{u['flash_free']}",
        f"{PREFIX}   RAM1: code:{u['ram1_code']}, variables:{u['ram1_variables']}   "
        f"free for local variables:{u['ram1_free']}",
        f"{PREFIX}   RAM2: variables:{u['ram2_variables']}  free for malloc/new:{u['ram2_free']}",
    ]
    if int(u["extram_variables"]) > 0:
        lines.append(f"{PREFIX} EXTRAM: variables:{u['extram_variables']}")
    if not fits:
        lines.append("Error program exceeds memory space")
    return lines, fits


def main(argv: list[str]) -> int:
    args = [a for a in argv if a != "--json"]
    if len(args) != 1:
        print("usage: teensy_size [--json] FILE.elf", file=sys.stderr)
        return 2
    try:
        usage = memory_usage(Path(args[0]))
    except (OSError, ElfError, struct.error) as exc:
        print(f"{PREFIX}{args[0]}: {exc}", file=sys.stderr)
        return 1
    if "--json" in argv:
        print(json.dumps(usage))
        return 0
    lines, fits = report(usage)
    print("\n".join(lines), file=sys.stderr)  # stderr, like the original
    return 0 if fits else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
