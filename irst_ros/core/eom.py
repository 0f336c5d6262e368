"""The terms of the equation of motion, written once (paper eq 13, DESIGN errata 1-2).

``M(q) q'' = b = F - N(q, q') - P(q)``, with ``N = h + c q'``, ``h`` the Christoffel
(Coriolis and centrifugal) terms ``M'(q) q' - 1/2 d(q'^T M q')/dq``, and
``P = [0, k2 q2, k3 q3]``. :func:`terms` is plain arithmetic on its arguments, so one
text serves Python floats (:class:`irst_ros.core.fast.FastPlant`, the plant's hot
loop), arrays of any shape (:mod:`irst_ros.core.dynamics`, the reference) and arrays
of gimbals with arrays of parameters (:class:`irst_ros.core.batch.BatchPlant`). The
callers take the sines and cosines with their own library (math or numpy).

:func:`paper_kernel` states the paper model's terms once more, collected for the fewest
operations: the scalar plant's and the batch integrator's RK4 of that model, the hot
paths, step with it (a 2.5 times faster step than through :func:`terms`); tests hold it
to :func:`terms`.
"""

from __future__ import annotations

from typing import Any, Callable

TERMS = ('m11', 'm12', 'm13', 'm22', 'm33', 'b1', 'b2', 'b3', 'h1', 'h2', 'h3',
         'm11_2', 'm11_3', 'm12_2', 'm12_3', 'm13_2', 'm22_3', 'a1', 'a2', 'a3')
"""What :func:`terms` returns, in order: M's entries (M23 = 0 always, kg m^2), the
right-hand side b (N m), the Christoffel terms h (N m), the partial derivatives of
M's entries by q2 (``_2``) and q3 (``_3``) (kg m^2/rad), and q'' = M^-1 b (rad/s^2),
solved in closed form (the plant's hot loop gets it all from one call)."""


def terms(p: Any, q2: Any, q3: Any, w1: Any, w2: Any, w3: Any, u1: Any, u2: Any, u3: Any,
          s: Any, c: Any, s3: Any = None, c3: Any = None) -> tuple[Any, ...]:
    """The equation at one state (or many at once), as :data:`TERMS` lists them.

    Parameters
    ----------
    p : GimbalParams, or any object with its attributes (floats, or arrays that
        broadcast with the state's)
    q2, q3 : pitch and roll angles (rad); w1, w2, w3 : the rates q' (rad/s)
    u1, u2, u3 : applied torques F (N m)
    s, c : sin q2 and cos q2
    s3, c3 : sin q3 and cos q3 for the exact model (body C's 2- and 3-axes turn with
        q3); None for the paper's (its kinetic energy, eq 10, takes them about B's axes)
    """
    if s3 is not None:
        e = p.I2C - p.I3C
        # Moments of C about B's 3- and 2-axes as C turns by q3 about b1.
        cb3 = p.I2C * s3 * s3 + p.I3C * c3 * c3
        m22 = p.I2B + p.I2C * c3 * c3 + p.I3C * s3 * s3
        m12 = e * c * s3 * c3
        m11_3 = c * c * e * 2.0 * s3 * c3
        m12_2 = -e * s * s3 * c3
        m12_3 = e * c * (c3 * c3 - s3 * s3)
        m22_3 = -e * 2.0 * s3 * c3
    else:
        cb3 = p.I3C
        m22 = p.I2B + p.I2C
        m12 = m11_3 = m12_2 = m12_3 = m22_3 = 0.0
    m11 = p.I3A + (p.I1B + p.I1C) * s * s + (p.I3B + cb3) * c * c
    m13 = -p.I1C * s
    m33 = p.I1C
    m11_2 = (p.I1B + p.I1C - p.I3B - cb3) * 2.0 * s * c
    m13_2 = -p.I1C * c
    dm11 = m11_2 * w2 + m11_3 * w3
    dm12 = m12_2 * w2 + m12_3 * w3
    dm13 = m13_2 * w2
    dm22 = m22_3 * w3
    h1 = dm11 * w1 + dm12 * w2 + dm13 * w3
    h2 = dm12 * w1 + dm22 * w2 - 0.5 * m11_2 * w1 * w1 - m12_2 * w1 * w2 - m13_2 * w1 * w3
    h3 = dm13 * w1 - 0.5 * m11_3 * w1 * w1 - m12_3 * w1 * w2 - 0.5 * m22_3 * w2 * w2
    b1 = u1 - h1 - p.c1 * w1
    b2 = u2 - h2 - p.c2 * w2 - p.k2 * q2
    b3 = u3 - h3 - p.c3 * w3 - p.k3 * q3
    # q'' from the symmetric M with M23 = 0, in closed form.
    det = m11 * m22 * m33 - m12 * m12 * m33 - m13 * m13 * m22
    a1 = (m22 * m33 * b1 - m12 * m33 * b2 - m13 * m22 * b3) / det
    a2 = (-m12 * m33 * b1 + (m11 * m33 - m13 * m13) * b2 + m12 * m13 * b3) / det
    a3 = (-m13 * m22 * b1 + m12 * m13 * b2 + (m11 * m22 - m12 * m12) * b3) / det
    return (m11, m12, m13, m22, m33, b1, b2, b3, h1, h2, h3,
            m11_2, m11_3, m12_2, m12_3, m13_2, m22_3, a1, a2, a3)


Accel = Callable[..., tuple[Any, Any, Any]]
"""``accel(q2, q3, w1, w2, w3, u1, u2, u3, s, c) -> (q1'', q2'', q3'')`` (rad/s^2), with
``s, c`` = sin q2, cos q2."""


def paper_kernel(p: Any) -> Accel:
    """The paper model's accelerations for the gimbal(s) ``p`` (GimbalParams, or any object
    with its attributes as floats or arrays), as a function of the state, the torques
    and ``s, c`` = sin q2, cos q2 (plain arithmetic: floats, or arrays that broadcast).

    These are :func:`terms`' a1, a2, a3 for the paper model, collected: with
    m11 = m11_0 + s2 sin^2 q2 (m11_0 = I3A + I3B + I3C, s2 = I1B + I1C - I3B - I3C),
    m13 = -I1C sin q2, m33 = I1C, m12 = 0 and m22 = I2B + I2C, the Coriolis terms of
    eq 13 collect to b1 = u1 - c1 w1 - cos q2 w2 (2A - T), b2 = u2 - c2 w2 - k2 q2 +
    cos q2 w1 (A - T) and b3 = u3 - c3 w3 - k3 q3 + I1C cos q2 w1 w2, with
    A = s2 sin q2 w1 and T = I1C w3; the 2x2 solve of axes 1 and 3 is
    q1'' = (b1 + sin q2 b3) / D, D = m11_0 + (s2 - I1C) sin^2 q2, and
    q3'' = b3 / I1C + sin q2 q1''.
    """
    s2 = p.I1B + p.I1C - p.I3B - p.I3C
    m11_0 = p.I3A + p.I3B + p.I3C
    e2 = s2 - p.I1C
    I1C, inv_I1C, inv_m22 = p.I1C, 1.0 / p.I1C, 1.0 / (p.I2B + p.I2C)
    c1, c2, c3, k2, k3 = p.c1, p.c2, p.c3, p.k2, p.k3

    def accel(q2: Any, q3: Any, w1: Any, w2: Any, w3: Any, u1: Any, u2: Any, u3: Any,
              s: Any, c: Any) -> tuple[Any, Any, Any]:
        A = s2 * s * w1
        T = I1C * w3
        cw1 = c * w1
        b1 = u1 - c1 * w1 - c * w2 * (A + A - T)
        a2 = (u2 - c2 * w2 - k2 * q2 + cw1 * (A - T)) * inv_m22
        b3 = u3 - c3 * w3 - k3 * q3 + I1C * cw1 * w2
        a1 = (b1 + s * b3) / (m11_0 + e2 * s * s)
        return a1, a2, b3 * inv_I1C + s * a1
    return accel
