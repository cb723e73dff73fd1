"""A lossless JPEG (ITU T.81 process 14) encoder written from the standard for the tests: no
library writes JPEG lossless with predictors other than 1 (SV1), so DICOM's transfer syntax
1.2.840.10008.1.2.4.57 is written here and read back through Volumina's decoders."""
import numpy as np


def _predict(img: np.ndarray, k: int, precision: int) -> np.ndarray:
    """T.81 Table H.1 predictions for every sample: the first row from the left, the first
    column from above, the first sample 2^(P-1), the rest by predictor ``k``."""
    x = img.astype(np.int64)
    ra = np.zeros_like(x)
    rb = np.zeros_like(x)
    rc = np.zeros_like(x)
    ra[:, 1:], rb[1:, :], rc[1:, 1:] = x[:, :-1], x[:-1, :], x[:-1, :-1]
    p = {1: ra, 2: rb, 3: rc, 4: ra + rb - rc, 5: ra + ((rb - rc) >> 1), 6: rb + ((ra - rc) >> 1),
         7: (ra + rb) >> 1}[k].copy()
    p[0, 1:] = x[0, :-1]          # first row: the sample on the left
    p[1:, 0] = x[:-1, 0]          # first column: the sample above
    p[0, 0] = 1 << (precision - 1)
    return p


def encode(img: np.ndarray, predictor: int = 7, precision: int = 16) -> bytes:
    """One-component lossless JPEG of ``img`` (unsigned, ``precision`` bits)."""
    h, w = img.shape
    diff = (img.astype(np.int64) - _predict(img, predictor, precision)) % 65536
    diff = np.where(diff >= 32768, diff - 65536, diff)          # the difference modulo 2^16, signed
    # Huffman table: the 17 categories, all 5-bit codes 0..16 (none all ones)
    lengths = [0, 0, 0, 0, 17] + [0] * 11
    bits_out = []
    for d in diff.ravel().tolist():
        ssss = 0 if d == 0 else int(abs(d)).bit_length()
        bits_out.append(format(ssss, "05b"))
        if 0 < ssss < 16:
            extra = d if d > 0 else d - 1
            bits_out.append(format(extra & ((1 << ssss) - 1), f"0{ssss}b"))
    stream = "".join(bits_out)
    stream += "1" * (-len(stream) % 8)                            # pad with ones
    data = bytearray()
    for i in range(0, len(stream), 8):
        byte = int(stream[i:i + 8], 2)
        data.append(byte)
        if byte == 0xFF:
            data.append(0x00)                                      # byte stuffing
    out = bytearray(b"\xff\xd8")
    sof = bytes([precision]) + h.to_bytes(2, "big") + w.to_bytes(2, "big") + bytes([1, 1, 0x11, 0])
    out += b"\xff\xc3" + (len(sof) + 2).to_bytes(2, "big") + sof
    dht = bytes([0x00]) + bytes(lengths) + bytes(range(17))
    out += b"\xff\xc4" + (len(dht) + 2).to_bytes(2, "big") + dht
    sos = bytes([1, 1, 0x00, predictor, 0, 0])
    out += b"\xff\xda" + (len(sos) + 2).to_bytes(2, "big") + sos
    out += data + b"\xff\xd9"
    return bytes(out)
