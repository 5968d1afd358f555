"""Plain OBJ text read fast: a numba scan that checks the face lines, and the vertex numbers
parsed exactly as Python's float() parses them (stage 1, :func:`forcerig.io.model.load`)."""

from __future__ import annotations

import math
import os

import numba
import numpy as np


@numba.njit(cache=True)
def obj_faces_clean(text):
    """Whether every face of OBJ text (bytes) is sound, in one pass: three or more corners,
    each ``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn`` of ASCII integers, none 0, a negative
    (relative) index within the lines before it, a positive one within the file's count, and
    at least one vertex line. False for anything else or unusual (then
    :func:`forcerig.io.formats.check_obj` reads the lines in Python, to name the fault), where
    the Python check took seconds on a file of 268k faces.
    """
    n = text.shape[0]
    counts = np.zeros(3, dtype=np.int64)  # v, vt, vn lines so far
    largest = np.zeros(3, dtype=np.int64)
    i = 0
    while i < n:
        j = i
        while j < n and text[j] != 10:
            j += 1
        if j - i >= 2 and text[i] == 118:  # v
            c = text[i + 1]
            if c == 32 or c == 9:
                counts[0] += 1
            elif j - i >= 3 and (text[i + 2] == 32 or text[i + 2] == 9):
                if c == 116:
                    counts[1] += 1
                elif c == 110:
                    counts[2] += 1
        elif j - i >= 2 and text[i] == 102 and (text[i + 1] == 32 or text[i + 1] == 9):
            corners = 0
            at = i + 2
            while at < j:
                c = text[at]
                if c == 35:  # a comment ends the face
                    break
                if c == 32 or c == 9 or c == 13 or c == 11 or c == 12:
                    at += 1
                    continue
                slot = 0
                while True:  # one corner: up to three slots split by '/'
                    negative = False
                    if at < j and text[at] == 45:
                        negative = True
                        at += 1
                    digits = 0
                    value = 0
                    while at < j and 48 <= text[at] <= 57:
                        if digits > 15:
                            return False
                        value = value * 10 + (text[at] - 48)
                        digits += 1
                        at += 1
                    if digits == 0:
                        if negative or slot == 0:
                            return False
                    elif value == 0:
                        return False
                    elif negative:
                        if value > counts[slot]:
                            return False
                    elif value > largest[slot]:
                        largest[slot] = value
                    if at < j and text[at] == 47:
                        slot += 1
                        if slot > 2:
                            return False
                        at += 1
                        continue
                    break
                if at < j:
                    c = text[at]
                    if not (c == 32 or c == 9 or c == 13 or c == 11 or c == 12 or c == 35):
                        return False
                corners += 1
            if corners < 3:
                return False
        i = j + 1
    if counts[0] == 0:
        return False
    for k in range(3):
        if largest[k] > counts[k]:
            return False
    return True


#: Plain OBJ files bigger than this go to trimesh (the fast reader holds all lines at once).
PLAIN_OBJ_MAX_BYTES = 1 << 30


# np.fromstring reads the coordinates of a smaller file in under 10 ms, which the kernels would
# save less of than compiling them costs a first run (about a second): they read larger ones.
_KERNEL_COORDINATES_MIN_BYTES = 1 << 20


def _read_plain_obj(path: str):
    """Vertices and faces of an OBJ file that holds nothing but ``v x y z`` lines followed by
    ``f a b c`` lines (positive 1-based indices), comments and blank lines; None otherwise.

    Such a file has no materials, texture coordinates, normals, groups or polygons, so what
    trimesh makes of it is just these arrays (and a visual without colours, which nothing
    uses): reading them directly gives the same arrays, bit for bit (both parse the floats
    with C's correctly rounded ``strtod``), without importing trimesh, which is a good part of
    a command-line run's start-up. Anything else is left to trimesh.
    """
    if os.path.getsize(path) > PLAIN_OBJ_MAX_BYTES:
        return None
    with open(path, "rb") as handle:
        return plain_obj_arrays(handle.read())


def plain_obj_arrays(data: bytes):
    """:func:`_read_plain_obj` of the file's bytes."""
    import re
    import warnings

    if b"#" in data:
        data = re.sub(rb"#[^\n]*", b"", data)
    n_v, n_f, split = _plain_obj_layout(np.frombuffer(data, dtype=np.uint8))
    if n_v <= 0 or n_f <= 0:
        return None  # other kinds of line, or vertices after faces: trimesh's job
    vertex_text, face_text = data[:split], data[split:]
    if not face_text.translate(None, b"f \r\n").isdigit():
        return None  # "a/b/c" corners, signs: trimesh's job
    vertices = None
    if len(vertex_text) >= _KERNEL_COORDINATES_MIN_BYTES:
        vertices = _parse_coordinates(vertex_text, 3 * n_v)
    if vertices is None:  # a small file, or a number off the kernels' paths ("nan")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # older numpy warns and stops short: counted
                vertices = np.fromstring(vertex_text.replace(b"v", b" ").decode("ascii"),
                                         sep=" ")
        except ValueError:  # unparsable text (numpy 2 raises), or not ASCII
            return None
    # The indices are digits only (checked above): a kernel reads them in a fraction of
    # np.fromstring's time.
    faces = _parse_indices(np.frombuffer(face_text, dtype=np.uint8), 3 * n_f)
    if len(vertices) != 3 * n_v or len(faces) != 3 * n_f:
        return None
    vertices = vertices.reshape(-1, 3)
    faces = faces.reshape(-1, 3) - 1
    if faces.min() < 0 or faces.max() >= len(vertices):
        return None  # let trimesh decide what a file with bad indices means
    return vertices, faces


@numba.njit(cache=True)
def _plain_obj_layout(text):
    """``(n_v, n_f, split)`` of OBJ text made of ``v x y z`` lines, then ``f a b c`` lines:
    their counts and the offset of the first ``f`` line; ``n_v = -1`` for anything else.

    Every line with content must start with its one-letter marker at its first byte and hold
    four whitespace-separated tokens (a line of 3 or 5 is another kind of file); blank lines
    may only be empty, ``\\r`` ended. One pass over the bytes, where splitting the text into
    tokens first made a Python object of every number.
    """
    n = text.shape[0]
    n_v = 0
    n_f = 0
    split = -1
    i = 0
    while i < n:
        j = i
        while j < n and text[j] != 10:
            j += 1
        tokens = 0
        in_token = False
        for at in range(i, j):
            c = text[at]
            if c == 32 or c == 9 or c == 11 or c == 12 or c == 13:
                in_token = False
            elif not in_token:
                tokens += 1
                in_token = True
        first = text[i] if i < j else 10
        if tokens == 0:
            if first != 10 and first != 13:
                return -1, 0, 0  # a line of blanks
        else:
            second = text[i + 1] if i + 1 < j else 10
            marker_alone = second == 32 or second == 9 or second == 11 or second == 12
            if tokens != 4 or not marker_alone:
                return -1, 0, 0
            if first == 118 and n_f == 0:
                n_v += 1
            elif first == 102:
                if n_f == 0:
                    split = i
                n_f += 1
            else:
                return -1, 0, 0  # another marker, or a vertex after the faces
        i = j + 1
    return n_v, n_f, split


# Powers of ten that float64 holds exactly (10**22 is the largest), and 10**k and 5**k as
# 128-bit integers (high and low 64 bits) for the exact comparisons of _nearest_quotients.
_EXACT_POWERS_OF_TEN = np.array([10.0 ** k for k in range(23)])


_MAX_QUOTIENT_POWER = 30


_POWERS_OF_TEN_HIGH = np.array([10 ** k >> 64 for k in range(23)], dtype=np.uint64)


_POWERS_OF_TEN_LOW = np.array([10 ** k & (2 ** 64 - 1) for k in range(23)], dtype=np.uint64)


_POWERS_OF_FIVE_HIGH = np.array([5 ** k >> 64 for k in range(_MAX_QUOTIENT_POWER + 1)],
                                dtype=np.uint64)


_POWERS_OF_FIVE_LOW = np.array([5 ** k & (2 ** 64 - 1) for k in range(_MAX_QUOTIENT_POWER + 1)],
                               dtype=np.uint64)


def _parse_coordinates(text: bytes, count: int):
    """The ``count`` numbers of OBJ ``v`` lines as float64, each as C's ``strtod`` rounds it,
    or None when one is off both kernels' paths (the caller then uses ``np.fromstring``)."""
    values, slow, mantissas, powers, exact = _parse_decimals(
        np.frombuffer(text, dtype=np.uint8), count)
    if not exact:
        return None
    if len(slow):  # 16 to 18 digits, as repr prints them: a kernel compiled only when needed
        quotients, exact = _nearest_quotients(mantissas, powers)
        if not exact:
            return None
        values[slow] = np.copysign(quotients, values[slow])
    return values


@numba.njit(cache=True)
def _parse_decimals(text, count):
    """Decimal numbers separated by ``v`` and whitespace, each correctly rounded or left to
    :func:`_nearest_quotients`.

    A number ``[-+]digits[.digits][(e|E)[-+]digits]`` whose digits make an integer ``m`` below
    2**53 and whose decimal exponent ``k`` is within 22 of zero is ``m * 10**k`` or
    ``m / 10**-k`` of two exact float64 values, which one IEEE operation rounds correctly,
    so it equals C's ``strtod`` (Clinger's fast path). One of 16 to 18 digits, or with ``k``
    down to -30, is returned as ``(m, -k)`` with its position (its value there is 1 or -1,
    for the sign). Any other token (more digits, larger exponents, ``nan``, a stray letter),
    or a count other than ``count``, gives ``exact = False``.

    Returns
    -------
    values : (count,) float64
    slow : (s,) int64
        Positions of the numbers left to :func:`_nearest_quotients`,
    mantissas : (s,) uint64
    powers : (s,) int64
        and their ``m`` and ``-k``.
    exact : bool
    """
    out = np.empty(count, dtype=np.float64)
    slow = np.empty(count, dtype=np.int64)
    mantissas = np.empty(count, dtype=np.uint64)
    powers = np.empty(count, dtype=np.int64)
    n = 0
    n_slow = 0
    i = 0
    size = text.shape[0]
    exact = True
    while i < size:
        c = text[i]
        if c == 118 or c == 32 or c == 9 or c == 10 or c == 13:  # v, space, tab, \n, \r
            i += 1
            continue
        negative = c == 45
        if c == 45 or c == 43:  # - +
            i += 1
        mantissa = 0
        digits = 0  # significant digits
        exponent = 0
        seen = False
        for fraction in range(2):
            while i < size and 48 <= text[i] <= 57:
                if mantissa or text[i] != 48:
                    digits += 1
                if digits <= 18:
                    mantissa = mantissa * 10 + (text[i] - 48)
                    exponent -= fraction
                seen = True
                i += 1
            if fraction == 1 or i >= size or text[i] != 46:  # .
                break
            i += 1
        if i < size and (text[i] == 101 or text[i] == 69):  # e E
            i += 1
            sign = 1
            if i < size and (text[i] == 45 or text[i] == 43):
                sign = -1 if text[i] == 45 else 1
                i += 1
            power = 0
            start = i
            while i < size and 48 <= text[i] <= 57 and i - start < 6:
                power = power * 10 + (text[i] - 48)
                i += 1
            seen = seen and i > start
            exponent += sign * power
        if (not seen or digits > 18 or n >= count
                or (i < size and not (text[i] == 32 or text[i] == 9 or text[i] == 10
                                      or text[i] == 13))):
            exact = False
            break
        if (digits <= 15 or mantissa == 0) and -22 <= exponent <= 22:
            value = float(mantissa)
            if exponent >= 0:
                value = value * _EXACT_POWERS_OF_TEN[exponent]
            else:
                value = value / _EXACT_POWERS_OF_TEN[-exponent]
        elif -_MAX_QUOTIENT_POWER <= exponent < 0:
            value = 1.0
            slow[n_slow] = n
            mantissas[n_slow] = mantissa
            powers[n_slow] = -exponent
            n_slow += 1
        else:
            exact = False
            break
        out[n] = -value if negative else value
        n += 1
    return out, slow[:n_slow], mantissas[:n_slow], powers[:n_slow], exact and n == count


@numba.njit(cache=True)
def _nearest_quotients(mantissas, powers):
    """``m / 10**p`` correctly rounded (ties to even) for each ``0 < m < 2**60`` and
    ``0 < p <= 30``, and whether every exact comparison fitted in 128 bits.

    A first guess, a few units in the last place away at most, is moved one place at a time
    until the exact quotient lies between the midpoints to its neighbours. ``m / 10**p``
    against a midpoint ``(2M + 1) 2**(E - 1)`` is ``m 2**(1 - E)`` against ``(2M + 1) 10**p``,
    two integers below ``10**22 2**54 < 2**128``; beyond ``p = 22``, ``m 2**(1 - E - p)``
    against ``(2M + 1) 5**p``. The integers are (high, low) pairs of uint64, multiplied in
    32-bit halves.
    """
    out = np.empty(len(mantissas))
    mask = np.uint64(0xFFFFFFFF)
    thirty_two = np.uint64(32)
    for t in range(len(mantissas)):
        m = mantissas[t]
        p = powers[t]
        if p <= 22:
            guess = float(m) / _EXACT_POWERS_OF_TEN[p]
            ten_high, ten_low, scale = _POWERS_OF_TEN_HIGH[p], _POWERS_OF_TEN_LOW[p], 0
        else:
            guess = float(m) / 10.0 ** p
            ten_high, ten_low, scale = _POWERS_OF_FIVE_HIGH[p], _POWERS_OF_FIVE_LOW[p], p
        bits = 0
        while (m >> np.uint64(bits)) != 0:
            bits += 1
        settled = False
        for _ in range(8):
            fraction, exponent = math.frexp(guess)
            mantissa = np.uint64(fraction * 9007199254740992.0)  # guess = M 2**(exponent - 53)
            ulp = math.ldexp(1.0, exponent - 53)
            power_of_two = mantissa == np.uint64(4503599627370496)
            shift = 54 - exponent - scale  # 1 - E (- p); one more for (4M - 1) below 2**k
            if shift < 1 or bits + shift + (1 if power_of_two else 0) > 128:
                return out, False
            # The sign of m 2**shift - factor 10**p, for the upper midpoint (factor 2M + 1,
            # side 0) and the lower one (2M - 1, or 4M - 1 with one more shift, side 1).
            above, below = 0, 0
            for side in range(2):
                if side == 0:
                    factor, s = np.uint64(2) * mantissa + np.uint64(1), shift
                elif power_of_two:
                    factor, s = np.uint64(4) * mantissa - np.uint64(1), shift + 1
                else:
                    factor, s = np.uint64(2) * mantissa - np.uint64(1), shift
                if s >= 64:
                    m_high, m_low = m << np.uint64(s - 64), np.uint64(0)
                else:
                    m_high, m_low = m >> np.uint64(64 - s), m << np.uint64(s)
                # factor * (ten_high 2**64 + ten_low): the low product in 32-bit halves.
                a_lo, a_hi = factor & mask, factor >> thirty_two
                b_lo, b_hi = ten_low & mask, ten_low >> thirty_two
                lo_lo = a_lo * b_lo
                hi_lo = a_hi * b_lo
                middle = (lo_lo >> thirty_two) + (hi_lo & mask) + a_lo * b_hi
                low = (middle << thirty_two) | (lo_lo & mask)
                high = a_hi * b_hi + (hi_lo >> thirty_two) + (middle >> thirty_two) \
                    + factor * ten_high
                sign = 0
                if m_high != high:
                    sign = 1 if m_high > high else -1
                elif m_low != low:
                    sign = 1 if m_low > low else -1
                if side == 0:
                    above = sign
                else:
                    below = sign
            odd = (mantissa & np.uint64(1)) == np.uint64(1)
            if above > 0 or (above == 0 and odd):
                guess += ulp
            elif below < 0 or (below == 0 and odd):
                guess -= 0.5 * ulp if power_of_two else ulp
            else:
                settled = True
                break
        if not settled:
            return out, False
        out[t] = guess
    return out, True


@numba.njit(cache=True)
def _parse_indices(text, count):
    """The runs of ASCII digits of ``text`` as int64, or an empty array if there are not
    ``count`` of them or one is too large for int64 (then no vertex has that index anyway)."""
    out = np.empty(count, dtype=np.int64)
    n = 0
    value = 0
    in_run = False
    largest = (np.iinfo(np.int64).max - 9) // 10
    for i in range(text.shape[0] + 1):
        c = text[i] if i < text.shape[0] else 32
        if 48 <= c <= 57:
            if value > largest:
                return np.empty(0, dtype=np.int64)
            value = value * 10 + (c - 48)
            in_run = True
        elif in_run:
            if n == count:
                return np.empty(0, dtype=np.int64)
            out[n] = value
            n += 1
            value = 0
            in_run = False
    if n != count:
        return np.empty(0, dtype=np.int64)
    return out
