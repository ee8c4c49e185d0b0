"""The simulator's plumbing to Chipmunk: each space's bodies read and written as rows of one numpy array, each
space's contacts read as arrays, and the C setters called directly.  No physics here: :mod:`sim` says what is
simulated, :mod:`world_batch` when these are called.

pymunk's ``Space.step``, property setters and ``pymunk.batch`` helpers each wrap a C call in Python work (checks,
a fresh set-up per call) that costs more than the call itself at this size, and they run after every substep of
every world; so the C functions are called here directly, with set-ups built once.
"""

from __future__ import annotations

import numpy as np
import pymunk
import pymunk.batch
from pymunk._chipmunk_cffi import lib as _cp

_ffi, _lib = pymunk.batch.ffi, pymunk.batch.lib

# pymunk's DampedSpring.rest_length property costs ~0.7 us (a Python frame around this C setter), the C call
# ~0.15 us; an env step sets every actuated spring, every point's friction and every object surface segment.
set_rest_length = _cp.cpDampedSpringSetRestLength
set_friction = _cp.cpShapeSetFriction
set_endpoints = _cp.cpSegmentShapeSetEndpoints
# Space.step's Python wrapper (body checks, post-step callbacks: none used here) costs more than a small step;
# a space is stepped once through pymunk when it is built (its checks), then with this.
space_step = _cp.cpSpaceStep

STATE_FIELDS = pymunk.batch.BodyFields.POSITION | pymunk.batch.BodyFields.VELOCITY   # x, y, vx, vy per body


class StateRows:
    """The bodies of a list of spaces as rows x, y, vx, vy of one numpy array that the caller owns: the spaces one
    after the other, each with a row per body (dynamic bodies first, in the order they were added, then the
    others).  All spaces are read in one pass, a space is written from its rows, each space with one C call.

    pymunk.batch iterates a space into a float array of its own kind, appending; here that array is made over the
    caller's memory, with a capacity above what the spaces fill, so that pymunk never grows (reallocates) it: a
    read of every space one after the other writes all the rows in place, a write reads one space's from there.
    """

    _get = _ffi.addressof(_lib, 'pmSpaceBodyGetIteratorFuncBatched')
    _set = _ffi.addressof(_lib, 'pmSpaceBodySetIteratorFuncBatched')

    def __init__(self, rows: np.ndarray):
        if rows.dtype != np.float64 or rows.ndim != 2 or rows.shape[1] != 4 or not rows.flags.c_contiguous:
            raise ValueError('StateRows needs a C-contiguous float64 (n, 4) array')
        self._memory = _ffi.from_buffer('cpFloat[]', rows)    # keeps ``rows`` exported while in use
        self._floats = _ffi.new('pmFloatArray *')             # cffi's memory, never freed by pymunk
        self._floats.arr, self._floats.max = self._memory, rows.size + 2    # pymunk grows at num >= max - 2
        self._data = _ffi.new('pmBatchedData *')
        self._data.fields, self._data.floatArray = STATE_FIELDS.value, self._floats
        self.count = rows.shape[0]

    def read(self, spaces: list) -> None:
        """Every body of ``spaces`` (Chipmunk space pointers: ``pymunk.Space._space``), in order, into the rows."""
        floats, each, get, data = self._floats, _cp.cpSpaceEachBody, self._get, self._data
        floats.num = 0
        for space in spaces:
            each(space, get, data)

    def check(self, spaces: list) -> None:
        """Raise unless ``spaces`` have exactly as many bodies as there are rows."""
        self.read(spaces)
        if self._floats.num != 4 * self.count:
            raise RuntimeError(f'the spaces have {self._floats.num // 4} bodies, the rows {self.count}')

    def write(self, space, first_row: int) -> None:
        """Set every body of ``space`` (a Chipmunk space pointer) from the rows from ``first_row`` on."""
        self._floats.num = 4 * first_row                      # the set iterator reads from there
        _cp.cpSpaceEachBody(space, self._set, self._data)


def count_bodies(space: pymunk.Space) -> int:
    """How many rows :class:`StateRows` gives ``space`` (every body it iterates, statics included)."""
    buffer = pymunk.batch.Buffer()
    pymunk.batch.get_space_bodies(space, STATE_FIELDS, buffer)
    return len(buffer.float_buf()) // (4 * 8)


class ContactRows:
    """Every contact of a list of spaces' last step, space after space: its two bodies' ids (:attr:`pymunk.Body.id`,
    unique in the process) and its total impulse x, y and normal x, y, through pymunk.batch, as numpy views of a
    buffer that keeps its memory across calls (a view of all of it is made again only when the memory moved; each
    call's rows are a slice of it, overwritten by the next call)."""

    FIELDS = pymunk.batch.ArbiterFields.BODY_A_ID | pymunk.batch.ArbiterFields.BODY_B_ID | \
        pymunk.batch.ArbiterFields.TOTAL_IMPULSE | pymunk.batch.ArbiterFields.NORMAL
    _get = _ffi.addressof(_lib, 'pmSpaceArbiterIteratorFuncBatched')

    def __init__(self):
        layout = pymunk.batch.get_arbiter_layout(self.FIELDS)
        if (layout.fields[pymunk.batch.ArbiterFields.TOTAL_IMPULSE] != (0, 2)
                or layout.fields[pymunk.batch.ArbiterFields.NORMAL] != (2, 2)):
            raise RuntimeError(f'pymunk.batch packs a contact otherwise than ContactRows reads it: {layout.fields}')
        self._buf = pymunk.batch.Buffer()
        self._data = _ffi.new('pmBatchedData *')
        self._data.fields = self.FIELDS.value
        self._floats, self._ints = self._buf._float_arr, self._buf._int_arr
        self._data.floatArray, self._data.intArray = self._floats, self._ints
        self._float_rows = _BufferRows(self._floats, 4, np.float64)
        self._int_rows = _BufferRows(self._ints, 2, np.int64)
        self._starts = np.zeros(1, dtype=np.int64)          # where each space's contacts start, then the end

    def read(self, spaces: list) -> tuple:
        """(ids (C, 2), impulses and normals (C, 4), starts): the contacts of ``spaces`` (Chipmunk space pointers),
        those of space k from row ``starts[k]`` to ``starts[k + 1]``."""
        ints, each, get, data = self._ints, _cp.cpSpaceEachCachedArbiter, self._get, self._data
        self._floats.num = ints.num = 0
        if len(self._starts) < len(spaces) + 1:
            self._starts = np.zeros(len(spaces) + 1, dtype=np.int64)
        starts = self._starts
        for k, space in enumerate(spaces, 1):
            each(space, get, data)
            starts[k] = ints.num >> 1
        return self._int_rows(), self._float_rows(), starts[:len(spaces) + 1]


class _BufferRows:
    """This call's rows of one of a pymunk.batch buffer's arrays, (n, width), as a view of its memory."""

    def __init__(self, array, width: int, dtype):
        self.array, self.width, self.dtype = array, width, dtype
        self.memory, self.capacity, self.view = None, 0, None

    def __call__(self) -> np.ndarray:
        array = self.array
        if array.arr != self.memory or array.max != self.capacity:
            self.memory, self.capacity = array.arr, array.max
            memory = _ffi.buffer(self.memory, 8 * self.capacity)     # cpFloat, uintptr_t: 8 bytes
            whole = np.frombuffer(memory, dtype=self.dtype)
            self.view = whole[:self.capacity - self.capacity % self.width].reshape(-1, self.width)
        return self.view[:array.num // self.width]
