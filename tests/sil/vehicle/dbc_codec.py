"""The DBC's frames with the E2E header, compiled once from docs/lmpc.dbc by canmatrix into plain
bit fields (Intel layout, the only one the DBC uses): the same values as tools/vehicle-example's
Codec (which calls canmatrix per frame), fast enough for 50 Hz in the emulated test VM."""
import sys

sys.path.append("/usr/lib/python3/dist-packages")  # Debian's python3-can and python3-canmatrix
import can  # noqa: E402
import canmatrix.formats  # noqa: E402


def _crc_table():
    table = []
    for b in range(256):
        crc = b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return table


_CRC = _crc_table()


def crc8_j1850(data):
    """CRC-8 SAE J1850 (poly 0x1D, init and final XOR 0xFF), table-driven."""
    crc = 0xFF
    for b in data:
        crc = _CRC[crc ^ b]
    return crc ^ 0xFF


class FastCodec:
    def __init__(self, dbc):
        db = canmatrix.formats.loadp_flat(dbc)
        self.by_name, self.by_id = {}, {}
        for f in db.frames:
            sigs = []
            for s in f.signals:
                if not s.is_little_endian:
                    raise ValueError(f"{f.name}.{s.name}: only the Intel layout is supported")
                sigs.append((s.name, int(s.start_bit), int(s.size), bool(s.is_signed), float(s.factor),
                             float(s.offset), float(s.min), float(s.max)))
            fr = dict(name=f.name, id=f.arbitration_id.id, size=int(f.size), sigs=sigs,
                      did=int(f.attributes["LmpcE2eDataId"]))
            self.by_name[f.name], self.by_id[fr["id"]] = fr, fr
        self.counters = {}

    def encode(self, name, **phys):
        fr = self.by_name[name]
        c = self.counters.get(name, 0)
        self.counters[name] = (c + 1) % 15  # 0..14, wraps 14 -> 0
        word = 0
        for sname, start, size, signed, factor, offset, lo, hi in fr["sigs"]:
            if sname == "Counter":
                raw = c
            elif sname in phys:
                raw = round((float(phys[sname]) - offset) / factor)
                raw = min(max(raw, round((lo - offset) / factor)), round((hi - offset) / factor))
            else:
                raw = 0
            word |= (raw & ((1 << size) - 1)) << start
        data = bytearray(word.to_bytes(fr["size"], "little"))
        did = fr["did"]
        data[0] = crc8_j1850([did & 0xFF, did >> 8, *data[1:]])
        return can.Message(arbitration_id=fr["id"], data=data, is_extended_id=False)

    def decode(self, can_id, data):
        """(frame name, physical values) or (name, None) when the length or the CRC is wrong."""
        fr = self.by_id.get(can_id)
        if fr is None:
            return None, None
        did = fr["did"]
        if len(data) != fr["size"] or crc8_j1850([did & 0xFF, did >> 8, *data[1:]]) != data[0]:
            return fr["name"], None
        word = int.from_bytes(bytes(data), "little")
        out = {}
        for sname, start, size, signed, factor, offset, lo, hi in fr["sigs"]:
            raw = (word >> start) & ((1 << size) - 1)
            if signed and raw >> (size - 1):
                raw -= 1 << size
            out[sname] = raw * factor + offset
        return fr["name"], out
