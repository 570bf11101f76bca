# Copyright 2026 The orthosis_ntsm authors
# SPDX-License-Identifier: Apache-2.0
"""
exp, cos and sin as branch-free polynomial kernels, so a compiled loop over runs vectorises.

The compiled plant (``batch_kernel``) evaluates 16 torques per control period and run, each
a cosine and, for a wearer, three exponentials. Called from the C library they cannot go
into SIMD lanes (numba's LLVM here has no vector math library), so these are written out:
a Cody-Waite range reduction and fdlibm's polynomials (Sun Microsystems' freely
distributable fdlibm: ``e_exp.c``, ``k_sin.c``, ``k_cos.c``), with the integer parts done
on the float's bits (the 1.5 * 2**52 shift) instead of conversions, and the quadrant and
the power of two applied by bit operations: no calls, no branches.

Accuracy (test_fastmath): within 1 ulp of ``math.exp`` and ``math.cos`` (the C library's,
correctly rounded nearly everywhere), so about 2e-16 relative, on ``|x| <= EXP_LIMIT`` and
``|x| <= COS_LIMIT``; the knee angle stays within 0-2.1 rad and the passive knee's
exponents within +-20, far inside. Outside, :func:`exp` and :func:`cos` take the C library
(the kernels alone would be wrong there). No fast-math flags: the operations are done as
written, so a lane gives the same bits whichever batch it is in and on the scalar path.

Without numba the same functions run as plain Python (for the tests); nothing else uses
them then.

fdlibm's notice, kept as it asks for the polynomials and constants taken from it:
Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved. Developed at SunSoft, a
Sun Microsystems, Inc. business. Permission to use, copy, modify, and distribute this
software is freely granted, provided that this notice is preserved.
"""

from __future__ import annotations

import math
import struct

try:
    import numba
    from numba import types
    from numba.extending import intrinsic
except ImportError:
    numba = None

EXP_LIMIT = 700.0
"""|x| up to which :func:`exp_kernel` holds (2**k stays a normal number)."""
COS_LIMIT = 1.0e5
"""|x| up to which :func:`cos_kernel`'s three-part pi/2 reduction holds to the ulp."""

_SHIFT = 6755399441055744.0
"""1.5 * 2**52: x + _SHIFT rounds x to an integer held in the low bits of the mantissa."""
_INV_LN2 = 1.44269504088896338700e+00
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_P1 = 1.66666666666666019037e-01
_P2 = -2.77777777770155933842e-03
_P3 = 6.61375632143793436117e-05
_P4 = -1.65339022054652515390e-06
_P5 = 4.13813679705723846039e-08

_TWO_OVER_PI = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e+00
"""pi/2 in three parts of 33 bits each (fdlibm's pio2_1, pio2_2, pio2_3): n * part is exact."""
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11

if numba is not None:
    @intrinsic
    def _bits(typingctx, x):
        """Return the bits of float64 ``x`` as an int64 (a bitcast: free, vectorises)."""
        def codegen(context, builder, signature, args):
            return builder.bitcast(args[0], context.get_value_type(types.int64))
        return types.int64(types.float64), codegen

    @intrinsic
    def _float(typingctx, i):
        """Return the float64 whose bits are int64 ``i``."""
        def codegen(context, builder, signature, args):
            return builder.bitcast(args[0], context.get_value_type(types.float64))
        return types.float64(types.int64), codegen

    def _jit(function):
        return numba.njit(cache=True, nogil=True, error_model='numpy',
                          inline='always')(function)
else:
    def _bits(x):
        return struct.unpack('<q', struct.pack('<d', x))[0]

    def _float(i):
        return struct.unpack('<d', struct.pack('<Q', i & 0xFFFFFFFFFFFFFFFF))[0]

    def _jit(function):
        return function

_SHIFT_BITS = 0x4338000000000000
"""The bits of ``_SHIFT``."""


@_jit
def exp_kernel(x):
    """Return e**x for |x| <= EXP_LIMIT, branch-free (fdlibm's e_exp.c without its cases)."""
    t = x * _INV_LN2 + _SHIFT
    k = t - _SHIFT
    hi = x - k * _LN2_HI
    lo = k * _LN2_LO
    r = hi - lo
    z = r * r
    c = r - z * (_P1 + z * (_P2 + z * (_P3 + z * (_P4 + z * _P5))))
    y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)
    return y * _float((_bits(t) - _SHIFT_BITS + 1023) << 52)


@_jit
def _quadrant(x):
    """Return (sin y, cos y, n) with x = n pi/2 + y, |y| <= pi/4 (fdlibm's kernels)."""
    t = x * _TWO_OVER_PI + _SHIFT
    n = t - _SHIFT
    y = ((x - n * _PIO2_1) - n * _PIO2_2) - n * _PIO2_3
    z = y * y
    sin = y + (z * y) * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    r = z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    cos = w + (((1.0 - w) - hz) + z * r)
    return sin, cos, _bits(t)


@_jit
def cos_kernel(x):
    """Return cos(x) for |x| <= COS_LIMIT, branch-free (fdlibm's k_sin.c and k_cos.c)."""
    sin, cos, q = _quadrant(x)
    value = sin if q & 1 else cos
    # quadrants 1 and 2 negate: bit 1 of q + 1 is their sign
    return _float(_bits(value) ^ (((q + 1) & 2) << 62))


@_jit
def sin_kernel(x):
    """Return sin(x) for |x| <= COS_LIMIT, branch-free."""
    sin, cos, q = _quadrant(x)
    value = cos if q & 1 else sin
    # quadrants 2 and 3 negate: bit 1 of q is their sign
    return _float(_bits(value) ^ ((q & 2) << 62))


@_jit
def exp(x):
    """Return e**x: :func:`exp_kernel` within its range, the C library's outside."""
    if abs(x) <= EXP_LIMIT:
        return exp_kernel(x)
    return math.exp(x)


@_jit
def cos(x):
    """Return the cosine of x: :func:`cos_kernel` within its range, else the C library's."""
    if abs(x) <= COS_LIMIT:
        return cos_kernel(x)
    return math.cos(x)


@_jit
def sin(x):
    """Return the sine of x: :func:`sin_kernel` within its range, else the C library's."""
    if abs(x) <= COS_LIMIT:
        return sin_kernel(x)
    return math.sin(x)
