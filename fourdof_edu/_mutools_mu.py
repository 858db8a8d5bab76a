"""mu-Tools ``mu``, ``unwrapd`` and ``musynfit`` (thesis Appendix A, 4.4).

The three commands of the DK-iteration in thesis Appendix B, with their
mu-Tools names and argument orders, as thin calls into
:func:`fourdof_edu.mu.mussv` and :func:`fourdof_edu.dscale.fit_dscale_info`::

    mu-Tools                                   Python
    -----------------------------------------  ----------------------------------------
    [bnds, dvec, sens, pvec] = mu(matin, blk)  bnds, dvec, sens, pvec = mu(matin, blk)
    [dleft, dright] = unwrapd(dvec, blk)       dleft, dright = unwrapd(dvec, blk)
    [dsysL, dsysR] = musynfit('first', dvec, sens, blk, nmeas, ncon)
                                               dsysL, dsysR = musynfit('first', dvec, sens,
                                                                       blk, nmeas, ncon, order=4)
    muic = mmult(dsysL, System, minv(dsysR))   muic = mmult(dsysL, System, minv(dsysR))

Objects follow the porting layer :mod:`fourdof_edu.mutools`: a VARYING
matrix is a ``control.FrequencyResponseData`` (``.frdata`` of shape
``(p, m, N)``), a CONSTANT matrix a numpy array, and each function returns
the kind it was given.

``blk`` is the mu-Tools block structure of the whole closed loop
``w -> z``: the uncertainty blocks and, in the last row, the performance
block (Appendix B: ``blk = [1 1; 4 4]``). A row ``[r, c]`` is a full
complex r-by-c block, ``[k, 0]`` a repeated complex scalar and ``[-k, 0]``
a repeated real scalar (see :func:`fourdof_edu.mu.mussv`).
"""

from __future__ import annotations

import numpy as np
import control

from ._validate import (as_matrix, as_statespace, check_blk, check_count, describe,
                        freqresp)
from .dk import check_orders
from .dscale import fit_dscale_info
from .lti import daug
from .mu import mussv

__all__ = ["mu", "unwrapd", "musynfit"]

_FRD = control.FrequencyResponseData


# ----------------------------------------------------------------------------
# dvec: the D-scales in compact ("vector") form
# ----------------------------------------------------------------------------
#
# mu-Tools stores the D-scales as a row vector per frequency, because the
# full dleft, dright are mostly zeros. Here the row holds, block by block of
# blk: one number d_i for a full block (d_i I on each side), and the k*k
# entries (row by row) of the Hermitian matrix D_i for a repeated scalar
# block (D_i on both sides). unwrapd inflates it back.

def _dvec_width(blocks):
    return sum(1 if b.kind == "full" else b.c * b.c for b in blocks)


def _pack(dl, blocks):
    """(N, n, n) left D-scales -> (N, nd) compact form."""
    cols, row = [], 0
    for b in blocks:
        sub = dl[:, row:row + b.c, row:row + b.c]
        if b.kind == "full":
            cols.append(sub[:, 0, :1])
        else:
            cols.append(sub.reshape(sub.shape[0], -1))
        row += b.c
    return np.concatenate(cols, axis=1)


def _unpack(rows, blocks):
    """(N, nd) compact form -> dleft (N, n, n), dright (N, m, m)."""
    N = rows.shape[0]
    n, m = sum(b.c for b in blocks), sum(b.r for b in blocks)
    dl = np.zeros((N, n, n), dtype=complex)
    dr = np.zeros((N, m, m), dtype=complex)
    i = j = k = 0
    for b in blocks:
        if b.kind == "full":
            d = rows[:, k]
            dl[:, i:i + b.c, i:i + b.c] = d[:, None, None] * np.eye(b.c)
            dr[:, j:j + b.r, j:j + b.r] = d[:, None, None] * np.eye(b.r)
            k += 1
        else:
            D = rows[:, k:k + b.c * b.c].reshape(N, b.c, b.c)
            dl[:, i:i + b.c, i:i + b.c] = D
            dr[:, j:j + b.r, j:j + b.r] = D
            k += b.c * b.c
        i, j = i + b.c, j + b.r
    return dl, dr


def _varying(matin, name):
    """(stack (N, p, m), omega or None, is_varying) of a CONSTANT or VARYING."""
    if isinstance(matin, _FRD):
        data = np.asarray(matin.frdata)
        return np.moveaxis(data, -1, 0), np.asarray(matin.omega, dtype=float), True
    if isinstance(matin, (control.StateSpace, control.TransferFunction)):
        raise TypeError(
            f"Parameter {name} is a SYSTEM ({describe(matin)}), but mu-Tools "
            f"{'mu' if name == 'matin' else 'musynfit'} works on a VARYING "
            "matrix: evaluate it on a grid first, e.g. "
            "mu(frsp(Gnew, omega), blk) as in thesis Appendix B.")
    try:
        arr = np.asarray(matin, dtype=complex)
    except (TypeError, ValueError):
        raise TypeError(f"Parameter {name} should be a FrequencyResponseData "
                        f"(VARYING) or a matrix (CONSTANT), but got "
                        f"{describe(matin)}.") from None
    if arr.ndim != 2:
        raise ValueError(f"Parameter {name} has shape {arr.shape} but a "
                         "CONSTANT matrix must be 2-D; for a frequency grid "
                         "pass a FrequencyResponseData (frsp).")
    return as_matrix(arr, name)[None], None, False     # NaN/inf: as_matrix's sentence


def _out(stack, omega, varying):
    """A (N, p, m) stack back as VARYING (FRD) or CONSTANT (array)."""
    if varying:
        return _FRD(np.moveaxis(stack, 0, -1), omega)
    return stack[0]


def _sensitivity(stack, dl, dr, blocks):
    """Curvature of the bound in the log of each block's scale, (N, nb).

    The optimal scales minimise ``s = sigma_max(dl M dr^-1)``; an error e in
    ``log d_i`` raises it by about ``c_i e^2 / 2``, c_i the second derivative
    (by central differences). ``sqrt(c_i)`` is returned: the natural weight
    of a least-squares fit of ``log d_i``. The performance block (last) is
    the reference and gets 0.
    """
    h = 1e-2
    N = stack.shape[0]
    sens = np.zeros((N, len(blocks)))

    def bound(scale_l, scale_r):
        Mt = (scale_l[:, :, None] * (dl @ stack @ np.linalg.inv(dr))
              / scale_r[:, None, :])
        return np.linalg.svd(Mt, compute_uv=False)[:, 0]

    n, m = stack.shape[1], stack.shape[2]
    one_l, one_r = np.ones((N, n)), np.ones((N, m))
    s0 = bound(one_l, one_r)
    i = j = 0
    for k, b in enumerate(blocks):
        if k < len(blocks) - 1:
            vals = []
            for sign in (1, -1):
                fl, fr = one_l.copy(), one_r.copy()
                fl[:, i:i + b.c] = np.exp(sign * h)
                fr[:, j:j + b.r] = np.exp(sign * h)
                vals.append(bound(fl, fr))
            curv = (vals[0] - 2 * s0 + vals[1]) / h ** 2
            sens[:, k] = np.sqrt(np.maximum(curv, 0.0))
        i, j = i + b.c, j + b.r
    return sens


# ----------------------------------------------------------------------------
# public functions
# ----------------------------------------------------------------------------

def mu(matin, blk, options=None):
    """Bounds on the structured singular value (mu-Tools ``mu``).

    ``[bnds, dvec, sens, pvec] = mu(matin, blk, options)`` of thesis
    Appendix A, as a call into :func:`fourdof_edu.mu.mussv`.

    Parameters
    ----------
    matin : control.FrequencyResponseData or array_like (n, m)
        VARYING matrix (e.g. ``frsp(Gnew, omega)``) or CONSTANT matrix.
    blk : array_like (nblocks, 2)
        mu-Tools block structure of the whole matrix: ``[r, c]`` full,
        ``[k, 0]`` repeated complex scalar, ``[-k, 0]`` repeated real scalar.
    options : str, optional
        mu-Tools' method options (``'c'``, ``'f'``, ``'w'``, ...). Accepted
        for porting and ignored: :func:`~fourdof_edu.mu.mussv` always
        computes both bounds with its own (optimal D, G) method.

    Returns
    -------
    bnds : FrequencyResponseData (1, 2, N) or ndarray (1, 2)
        ``[upper, lower]`` at each frequency (``bnds.frdata[0, 0]`` is the
        upper bound, ``bnds.frdata[0, 1]`` the lower one; real numbers).
    dvec : FrequencyResponseData (1, nd, N) or ndarray (1, nd)
        The D-scales of the upper bound in compact form: one ``d_i`` per
        full block, the ``k*k`` entries of ``D_i`` per repeated scalar
        block; inflate them with :func:`unwrapd`. Normalised so that the
        last full block has ``d = 1``.
    sens : FrequencyResponseData (1, nblocks, N) or ndarray (1, nblocks)
        Sensitivity of the upper bound to each block's scale: the square root
        of the curvature of ``sigma_max(dl M dr^-1)`` in ``log d_i`` at the
        optimum (0 for the last block), the weight :func:`musynfit` gives
        the log-magnitude error. (mu-Tools defines its own measure; the
        thesis does not give it.)
    pvec : FrequencyResponseData (m, n, N) or ndarray (m, n)
        A structured perturbation with ``det(I - matin pvec) = 0`` and
        ``sigma_max(pvec) = 1 / lower``.

    Examples
    --------
    >>> import numpy as np
    >>> M = np.array([[1.0, 10.0], [0.0, 1.0]])
    >>> bnds, dvec, sens, pvec = mu(M, [[1, 1], [1, 1]])
    >>> np.round(bnds, 6)
    array([[1., 1.]])
    >>> bool(abs(np.linalg.det(np.eye(2) - M @ pvec)) < 1e-9)
    True
    """
    if options is not None and not isinstance(options, str):
        raise TypeError(f"Parameter options should be a mu-Tools option string "
                        f"or None, but got {describe(options)}.")
    blocks = check_blk(blk)
    stack, omega, varying = _varying(matin, "matin")
    res = mussv(stack, blk)
    upper, lower = np.atleast_1d(res.upper), np.atleast_1d(res.lower)
    dl, dr = np.asarray(res.dl), np.asarray(res.dr)
    bnds = np.stack([upper, lower], axis=-1)[:, None, :].astype(complex)
    dvec = _pack(dl, blocks)[:, None, :]
    sens = _sensitivity(stack, dl, dr, blocks)[:, None, :].astype(complex)
    pvec = np.asarray(res.delta)
    if not varying:
        return bnds[0].real, dvec[0], sens[0].real, pvec[0]
    return (_out(bnds, omega, True), _out(dvec, omega, True),
            _out(sens, omega, True), _out(pvec, omega, True))


def unwrapd(dvec, blk):
    """Inflate compact D-scales to ``dleft``, ``dright`` (mu-Tools ``unwrapd``).

    Parameters
    ----------
    dvec : FrequencyResponseData or array_like (1, nd)
        The ``dvec`` of :func:`mu`.
    blk : array_like (nblocks, 2)
        The block structure that ``dvec`` was computed for.

    Returns
    -------
    dleft, dright : FrequencyResponseData or ndarray
        Block-diagonal scales, ``dleft`` (n, n) and ``dright`` (m, m) for a
        matrix ``M`` of size (n, m): the upper bound of :func:`mu` is
        ``sigma_max(dleft M dright^-1)`` (for complex blocks).

    Examples
    --------
    >>> import numpy as np
    >>> M = np.array([[1.0, 10.0], [0.0, 1.0]])
    >>> bnds, dvec, sens, pvec = mu(M, [[1, 1], [1, 1]])
    >>> dl, dr = unwrapd(dvec, [[1, 1], [1, 1]])
    >>> round(float(np.linalg.norm(dl @ M @ np.linalg.inv(dr), 2)), 6)
    1.0
    """
    blocks = check_blk(blk)
    stack, omega, varying = _varying(dvec, "dvec")
    width = _dvec_width(blocks)
    if stack.shape[1:] != (1, width):
        raise ValueError(
            f"Parameter dvec has {stack.shape[1]} row(s) and {stack.shape[2]} "
            f"entries per frequency, but blk needs a single row of {width} "
            "(one per full block, k*k per repeated scalar block). Pass the "
            "dvec that mu returned for this blk.")
    dl, dr = _unpack(stack[:, 0, :], blocks)
    return _out(dl, omega, varying), _out(dr, omega, varying)


def _block_magnitudes(dvec, blocks):
    """|d_i(j w)| per block relative to the last block: (nb, N), omega."""
    stack, omega, varying = _varying(dvec, "dvec")
    if not varying:
        raise TypeError("Parameter dvec should be the VARYING dvec of mu "
                        "(mu of frsp(...)): a D-scale is fitted over frequency.")
    dl, _ = _unpack(stack[:, 0, :], blocks)
    mags, row = [], 0
    for b in blocks:
        sub = dl[:, row:row + b.c, row:row + b.c]
        if b.kind == "full":
            mags.append(np.abs(sub[:, 0, 0]))
        else:   # scalar d I with d = |det D|^(1/k), as in dkiter
            mags.append(np.abs(np.linalg.det(sub)) ** (1.0 / b.c))
        row += b.c
    mags = np.array(mags)
    return mags / mags[-1], omega


def musynfit(pre_dsysL, dvec, sens, blk, nmeas, ncon, order=4, *,
             method="log-ls"):
    """Fit D-scales by stable, minimum-phase systems (mu-Tools ``musynfit``).

    ``[dsysL, dsysR] = musynfit(pre_dsysL, dvec, sens, blk, nmeas, ncon)`` of
    thesis Appendix A. Each block's D-scale magnitude from :func:`mu` (taken
    relative to the last block, the performance block, whose scale is 1) is
    fitted by :func:`fourdof_edu.dscale.fit_dscale_info`, weighted by ``sens``.
    The results are put together as Appendix B uses them::

        muic = mmult(dsysL, System, minv(dsysR))

    with ``dsysL = diag(d_1 I_c1, ..., I_c_last, I_nmeas)`` and
    ``dsysR = diag(d_1 I_r1, ..., I_r_last, I_ncon)``: identity on the
    performance block and on the measurement and control channels.

    Parameters
    ----------
    pre_dsysL : 'first' or control.StateSpace
        ``'first'`` in the first iteration; later the previous ``dsysL``.
        Then ``dvec`` belongs to the closed loop of the already scaled plant,
        and the fitted scale is the product of the previous one and the new
        data (as in mu-Tools), so ``dsysL`` scales the ORIGINAL System.
    dvec, sens : FrequencyResponseData
        From :func:`mu` of a VARYING matrix.
    blk : array_like (nblocks, 2)
        The block structure given to :func:`mu`, performance block last.
    nmeas, ncon : int
        Numbers of measurements and controls of the interconnection.
    order : int or sequence of int, optional
        Order (0 to 8) of every D-scale, or one per block but the last.
        mu-Tools asks for it interactively; default 4.
    method : {'log-ls', 'log-chebyshev'}, optional
        Fit criterion, see :func:`fourdof_edu.dscale.fit_dscale_info`.

    Returns
    -------
    dsysL, dsysR : control.StateSpace
        Square, stable, minimum phase, with stable inverses.

    Examples
    --------
    >>> import numpy as np, control
    >>> from fourdof_edu.mutools import frsp
    >>> M = control.ss([[-1.0]], [[1.0, 1.0]], [[2.0], [1.0]], [[0.0, 0.0], [0.0, 0.5]])
    >>> bnds, dvec, sens, pvec = mu(frsp(M, np.logspace(-2, 2, 20)), [[1, 1], [1, 1]])
    >>> dsysL, dsysR = musynfit('first', dvec, sens, [[1, 1], [1, 1]], 1, 1, order=1)
    >>> dsysL.noutputs, dsysR.ninputs      # 2 + nmeas and 2 + ncon
    (3, 3)
    """
    blocks = check_blk(blk)
    # mu-Tools allows an interconnection without measurements or controls
    nmeas = check_count(nmeas, "nmeas", "the measurements, the last outputs of "
                        "the interconnection", low=0)
    ncon = check_count(ncon, "ncon", "the controls, the last inputs of the "
                       "interconnection", low=0)
    orders = check_orders(order, len(blocks) - 1)
    mags, omega = _block_magnitudes(dvec, blocks)
    wstack, womega, wvarying = _varying(sens, "sens")
    if not wvarying or wstack.shape[0] != omega.size or wstack.shape[1:] != (1, len(blocks)):
        raise ValueError(
            f"Parameter sens should be the VARYING sens of mu, one row of "
            f"{len(blocks)} entries per frequency on dvec's {omega.size} "
            f"frequencies, but got {describe(sens)}.")
    weights = np.abs(wstack[:, 0, :]).T
    n_left = sum(b.c for b in blocks)
    if isinstance(pre_dsysL, str):
        if pre_dsysL != "first":
            raise ValueError(f"Parameter pre_dsysL is {pre_dsysL!r}: use 'first' "
                             "in the first iteration, else the previous dsysL.")
    else:
        prev = as_statespace(pre_dsysL, "pre_dsysL", allow_static=True)
        if prev.noutputs != n_left + nmeas or prev.ninputs != n_left + nmeas:
            raise ValueError(
                f"Parameter pre_dsysL has {prev.noutputs} outputs and "
                f"{prev.ninputs} inputs, but a dsysL for this blk and nmeas is "
                f"{n_left + nmeas}-by-{n_left + nmeas}.")
        row = 0
        for i, b in enumerate(blocks[:-1]):
            # the previous scale of block i, on its first diagonal entry
            resp = freqresp(prev[row, row], omega, "pre_dsysL")[:, 0, 0]
            mags[i] = mags[i] * np.abs(resp)
            row += b.c
    left, right = [], []
    for i, (b, n) in enumerate(zip(blocks[:-1], orders)):
        wts = weights[i] if np.any(weights[i] > 0) else None
        if wts is not None and np.count_nonzero(wts > 0) < 2 * n + 2:
            wts = None           # too few sensitive points: fit evenly
        d = fit_dscale_info(omega, mags[i], n, weights=wts, method=method).system
        left += [d] * b.c
        right += [d] * b.r
    last = blocks[-1]
    dsysL = daug(*left, np.eye(last.c + nmeas))
    dsysR = daug(*right, np.eye(last.r + ncon))
    return dsysL, dsysR
