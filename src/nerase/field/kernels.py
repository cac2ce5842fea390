"""CPU kernels of the voxel radiance field (numba): ray marching, compositing, analytic backward.

Why custom kernels: on a 2-core CPU, PyTorch's ``grid_sample`` backward and dense optimiser
steps over a 128^3 grid cost about a second per step. Here one pass marches each
ray through the grid, skips empty cells with an occupancy bitfield (inside the unit cube the rest
of an empty cell's march steps at once: the samples kept are exactly those of a step-by-step
march), stops at low transmittance, and the
backward pass replays the same march and scatters analytic gradients to the touched
voxels only. Each worker thread owns a slice of the rays and its own gradient buffer, so there
are no write races; the optimiser then visits only the voxels some ray touched.

Field (per grid vertex, C = 1 + 3 * B channels): channel 0 is the raw density, then B
spherical-harmonics coefficients for each of R, G, B. At a sample point the channels are
interpolated trilinearly, then ``sigma = softplus(raw + shift)`` and
``rgb = sigmoid(sum_b sh_b * Y_b(dir))``. Space is contracted (mip-NeRF 360, L-inf norm): a
point x with r = max|x_i| > 1 maps to (2 - 1/r) x / r, so the grid over [-2, 2]^3 covers all of
space; the step along the ray grows as r^2 outside the unit box so the step in contracted space
stays constant. Samples sit at the middle of each step; ``delta`` is the step length.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

SH_C0 = 0.28209479177387814
SH_C1 = 0.4886025119029199
SH_C2 = (1.0925484305920792, -1.0925484305920792, 0.31539156525252005, -1.0925484305920792, 0.5462742152960396)


@nb.njit(cache=True, inline="always")
def _sh_basis(dx, dy, dz, nb_basis, out):
    out[0] = SH_C0
    if nb_basis > 1:
        out[1] = -SH_C1 * dy
        out[2] = SH_C1 * dz
        out[3] = -SH_C1 * dx
    if nb_basis > 4:
        out[4] = SH_C2[0] * dx * dy
        out[5] = SH_C2[1] * dy * dz
        out[6] = SH_C2[2] * (2.0 * dz * dz - dx * dx - dy * dy)
        out[7] = SH_C2[3] * dx * dz
        out[8] = SH_C2[4] * (dx * dx - dy * dy)


@nb.njit(cache=True, inline="always")
def _contract(x, y, z):
    r = max(abs(x), abs(y), abs(z))
    if r <= 1.0:
        return x, y, z, r
    s = (2.0 - 1.0 / r) / r
    return x * s, y * s, z * s, r


@nb.njit(cache=True, inline="always")
def _softplus(v):
    if v > 20.0:
        return v
    return math.log1p(math.exp(v))


@nb.njit(cache=True, inline="always")
def _sigmoid(v):
    if v >= 0:
        return 1.0 / (1.0 + math.exp(-v))
    e = math.exp(v)
    return e / (1.0 + e)


@nb.njit(cache=True, inline="always")
def _corner_setup(xc, yc, zc, n):
    """Lower corner index and fractional offsets of a contracted point in an n^3 vertex grid."""
    s = (n - 1) / 4.0
    gx = min(max((xc + 2.0) * s, 0.0), n - 1.000001)
    gy = min(max((yc + 2.0) * s, 0.0), n - 1.000001)
    gz = min(max((zc + 2.0) * s, 0.0), n - 1.000001)
    ix, iy, iz = int(gx), int(gy), int(gz)
    return ix, iy, iz, gx - ix, gy - iy, gz - iz


@nb.njit(cache=True, inline="always")
def _trilinear_gather(grid, n, nch, ix, iy, iz, fx, fy, fz, feats):
    """``feats`` = the channels interpolated trilinearly from the 8 vertices around the point."""
    for c in range(nch):
        feats[c] = 0.0
    for corner in range(8):
        ax = corner & 1
        ay = (corner >> 1) & 1
        az = (corner >> 2) & 1
        w = (fx if ax else 1.0 - fx) * (fy if ay else 1.0 - fy) * (fz if az else 1.0 - fz)
        base = (((ix + ax) * n + (iy + ay)) * n + (iz + az)) * nch
        for c in range(nch):
            feats[c] += w * grid[base + c]


@nb.njit(cache=True, inline="always")
def _trilinear_scatter(gbuf, touched, n, nch, ix, iy, iz, fx, fy, fz, gout):
    """The transpose of :func:`_trilinear_gather`: add ``gout`` times each vertex's weight to
    ``gbuf`` and flag the vertices in ``touched``."""
    for corner in range(8):
        ax = corner & 1
        ay = (corner >> 1) & 1
        az = (corner >> 2) & 1
        w = (fx if ax else 1.0 - fx) * (fy if ay else 1.0 - fy) * (fz if az else 1.0 - fz)
        vidx = ((ix + ax) * n + (iy + ay)) * n + (iz + az)
        touched[vidx] = 1
        base = vidx * nch
        for c in range(nch):
            gbuf[base + c] += w * gout[c]


@nb.njit(cache=True, inline="always")
def _trilinear_point_grad(grid, n, nch, ix, iy, iz, fx, fy, fz, gout):
    """dL/d(the contracted point) of a sample whose channels have the gradient ``gout``: the
    derivative of :func:`_trilinear_gather` with respect to the point (inside a cell)."""
    gx = 0.0
    gy = 0.0
    gz = 0.0
    for corner in range(8):
        ax = corner & 1
        ay = (corner >> 1) & 1
        az = (corner >> 2) & 1
        wx = fx if ax else 1.0 - fx
        wy = fy if ay else 1.0 - fy
        wz = fz if az else 1.0 - fz
        base = (((ix + ax) * n + (iy + ay)) * n + (iz + az)) * nch
        dot = 0.0
        for c in range(nch):
            dot += gout[c] * grid[base + c]
        gx += (1.0 if ax else -1.0) * wy * wz * dot
        gy += wx * (1.0 if ay else -1.0) * wz * dot
        gz += wx * wy * (1.0 if az else -1.0) * dot
    s = (n - 1) / 4.0
    return gx * s, gy * s, gz * s


@nb.njit(cache=True, inline="always")
def _contract_vjp(x, y, z, gx, gy, gz):
    """dL/d(the point) from dL/d(its contraction): the transposed Jacobian of :func:`_contract`."""
    ax, ay, az = abs(x), abs(y), abs(z)
    r = max(ax, ay, az)
    if r <= 1.0:
        return gx, gy, gz
    s = (2.0 - 1.0 / r) / r
    ds = (2.0 / r - 2.0) / (r * r)  # d s / d r
    dot = ds * (x * gx + y * gy + z * gz)
    ox, oy, oz = s * gx, s * gy, s * gz
    if ax >= ay and ax >= az:
        ox += dot * (1.0 if x >= 0 else -1.0)
    elif ay >= az:
        oy += dot * (1.0 if y >= 0 else -1.0)
    else:
        oz += dot * (1.0 if z >= 0 else -1.0)
    return ox, oy, oz


@nb.njit(cache=True, inline="always")
def _sh_basis_vjp(dx, dy, dz, nb_basis, gb):
    """dL/d(direction) from dL/d(the SH basis) ``gb`` (the transposed Jacobian of :func:`_sh_basis`)."""
    gx = 0.0
    gy = 0.0
    gz = 0.0
    if nb_basis > 1:
        gy -= SH_C1 * gb[1]
        gz += SH_C1 * gb[2]
        gx -= SH_C1 * gb[3]
    if nb_basis > 4:
        gx += SH_C2[0] * dy * gb[4]
        gy += SH_C2[0] * dx * gb[4]
        gy += SH_C2[1] * dz * gb[5]
        gz += SH_C2[1] * dy * gb[5]
        gx += SH_C2[2] * -2.0 * dx * gb[6]
        gy += SH_C2[2] * -2.0 * dy * gb[6]
        gz += SH_C2[2] * 4.0 * dz * gb[6]
        gx += SH_C2[3] * dz * gb[7]
        gz += SH_C2[3] * dx * gb[7]
        gx += SH_C2[4] * 2.0 * dx * gb[8]
        gy += SH_C2[4] * -2.0 * dy * gb[8]
    return gx, gy, gz


@nb.njit(cache=True, inline="always")
def _sh_colour(feats, basis, nb_basis):
    """RGB of a sample: the sigmoid of each channel's SH coefficients dotted with the basis."""
    col0 = 0.0
    col1 = 0.0
    col2 = 0.0
    for b in range(nb_basis):
        col0 += feats[1 + b] * basis[b]
        col1 += feats[1 + nb_basis + b] * basis[b]
        col2 += feats[1 + 2 * nb_basis + b] * basis[b]
    return _sigmoid(col0), _sigmoid(col1), _sigmoid(col2)


@nb.njit(cache=True, inline="always")
def _sample_grad(
    gout, basis, nb_basis, grad_rgb, grad_depth, grad_acc, totals, cr, cg, cb, cd, trans_next, wgt,
    col0, col1, col2, tm, dt, raw, tau, g_tau,
):
    """``gout`` = dL/d(the sample's interpolated channels), from the accumulations up to and
    including the sample (``cr cg cb cd``) and the forward totals; ``g_tau``: a further dL/d(the
    sample's optical depth) (the distortion loss's, :func:`_march_ray`)."""
    # dL/dsigma = delta * sum_k g_k (T_{i+1} v_ik - (V_k - V_k<=i)), V including background
    rem_r = totals[0] - cr
    rem_g = totals[1] - cg
    rem_b = totals[2] - cb
    rem_d = totals[3] - cd
    gs = grad_rgb[0] * (trans_next * col0 - rem_r)
    gs += grad_rgb[1] * (trans_next * col1 - rem_g)
    gs += grad_rgb[2] * (trans_next * col2 - rem_b)
    gs += grad_depth * (trans_next * tm - rem_d)
    gs += grad_acc * totals[4]
    gs += g_tau
    g_raw = gs * dt * _sigmoid(raw)
    if tau > 1e4:
        g_raw = 0.0
    gout[0] = g_raw
    k0 = grad_rgb[0] * wgt * col0 * (1.0 - col0)
    k1 = grad_rgb[1] * wgt * col1 * (1.0 - col1)
    k2 = grad_rgb[2] * wgt * col2 * (1.0 - col2)
    for b in range(nb_basis):
        gout[1 + b] = k0 * basis[b]
        gout[1 + nb_basis + b] = k1 * basis[b]
        gout[1 + 2 * nb_basis + b] = k2 * basis[b]


@nb.njit(cache=True, inline="always")
def _axis_exit(p, d, c, w):
    """Distance along a ray at ``p`` (direction component ``d``) to where it leaves cell ``c`` of
    width ``w`` over [-2, 2] on this axis; -1 where the cell reaches outside [-1, 1]."""
    lo = c * w - 2.0
    hi = lo + w
    if lo < -1.0 - 1e-9 or hi > 1.0 + 1e-9:
        return -1.0
    if d > 1e-12:
        return (hi - p) / d
    if d < -1e-12:
        return (lo - p) / d
    return 1e30


@nb.njit(cache=True, inline="always")
def _steps_in_cell(px, py, pz, dx, dy, dz, cx, cy, cz, m, step):
    """How many more march steps of length ``step`` past the sample at (px, py, pz) (grid units,
    inside the unit cube) still fall in its occupancy cell (cx, cy, cz) of ``m`` per axis over
    [-2, 2]: an empty cell's samples need not be visited one by one (the samples kept are those a
    step-by-step march takes). 0 where the cell reaches outside the unit cube (the contraction
    bends the ray's path there). A sample within 1e-6 of the cell's exit is not skipped."""
    w = 4.0 / m
    ex = _axis_exit(px, dx, cx, w)
    ey = _axis_exit(py, dy, cy, w)
    ez = _axis_exit(pz, dz, cz, w)
    if ex < 0.0 or ey < 0.0 or ez < 0.0:
        return 0
    t_exit = min(ex, ey, ez)
    # the samples at p + j * step, j = 1 .. skip, lie before the exit
    skip = int(math.ceil((t_exit - 1e-6) / step)) - 1
    return max(skip, 0)


@nb.njit(cache=True)
def _march_ray(
    r, ox, oy, oz, dx, dy, dz, near, far, grid, n, nch, occ, m, shift, step, r_max, t_stop, max_samples,
    nb_basis, bg, feats, basis, want_grad, gout, gbuf, touched, grad_rgb, grad_depth, grad_acc, totals, wbuf,
    want_ray, rgrad, grad_dist,
):
    """March one ray. Forward: return (rgb, depth, acc, T, count, distortion, sum w s). Backward
    (want_grad): scatter, and raise each sampled occupancy cell's entry of ``wbuf`` to the sample's
    weight; with ``want_ray`` also dL/d(origin) and dL/d(direction) into ``rgrad[0:3]``,
    ``rgrad[3:6]`` (the sample distances held fixed; ``rgrad[6:15]`` is scratch).

    The distortion (mip-NeRF 360's loss: sum_ij w_i w_j |s_i - s_j| + 1/3 sum_i w_i^2 ds_i) is
    measured in the march's own parameter ``s``, which grows by ``dt / max(1, r^2)`` per march
    step, i.e. by ``step`` (but on a last step clipped at ``far``), in empty cells too: uniform in
    the contracted space, as mip-NeRF 360's normalized distance, so the far background's long
    steps do not dominate it. It is in grid units: when training refits the grid's frame to the
    content, the same ``distortion_weight`` weighs a scene distance by the new frame's scale. Its gradient,
    scaled by ``grad_dist``, needs the forward's totals ``totals[5]`` (sum w s), ``totals[6]``
    (twice the distortion) and ``totals[7]`` (the ray's acc, sum w); in the forward a non-zero
    ``grad_dist`` asks for the distortion. With W, S the sums of w, w s over the samples before
    (<k) or after (>k) sample k:

        g_k = dL/dw_k = 2 (s_k W_<k - S_<k) + 2 (S_>k - s_k W_>k) + 2/3 w_k ds_k
        dL/dtau_k = T_k+1 g_k - sum_{i>k} g_i w_i

    and sum_i g_i w_i is twice the distortion (which is quadratic in the weights)."""
    _sh_basis(dx, dy, dz, nb_basis, basis)
    if want_ray:
        for k in range(15):
            rgrad[k] = 0.0
    t = near
    trans = 1.0
    cr = 0.0
    cg = 0.0
    cb = 0.0
    cd = 0.0
    ca = 0.0
    count = 0
    s = 0.0  # the distortion's distance: the march parameter (see above)
    cs = 0.0  # sum of w s so far
    dist = 0.0
    q_le = 0.0  # sum of g_i w_i so far (backward)
    g_tau = 0.0
    ms = m / 4.0
    while t < far and count < max_samples:
        px = ox + t * dx
        py = oy + t * dy
        pz = oz + t * dz
        rr = max(abs(px), abs(py), abs(pz))
        if rr > r_max:
            break
        dt = step * max(1.0, rr * rr)
        if t + dt > far:
            dt = far - t
        ds = dt / max(1.0, rr * rr)
        sm = s + 0.5 * ds
        s += ds
        tm = t + 0.5 * dt
        px = ox + tm * dx
        py = oy + tm * dy
        pz = oz + tm * dz
        xc, yc, zc, _ = _contract(px, py, pz)
        cx = min(int((xc + 2.0) * ms), m - 1)
        cy = min(int((yc + 2.0) * ms), m - 1)
        cz = min(int((zc + 2.0) * ms), m - 1)
        t += dt
        if occ[cx, cy, cz] == 0:
            if rr <= 1.0:  # inside the unit cube (no contraction): skip the empty cell's other samples
                skip = _steps_in_cell(px, py, pz, dx, dy, dz, cx, cy, cz, m, step)
                t += skip * step
                s += skip * step
            continue
        ix, iy, iz, fx, fy, fz = _corner_setup(xc, yc, zc, n)
        _trilinear_gather(grid, n, nch, ix, iy, iz, fx, fy, fz, feats)
        raw = feats[0] + shift
        sigma = _softplus(raw)
        tau = sigma * dt
        alpha = -math.expm1(-tau)
        wgt = trans * alpha
        col0, col1, col2 = _sh_colour(feats, basis, nb_basis)
        trans_next = trans * math.exp(-tau)
        if grad_dist != 0.0:  # before this sample's weight joins the sums: those are the i < k terms
            if want_grad:
                w_after = totals[7] - ca - wgt
                s_after = totals[5] - cs - wgt * sm
                g_k = 2.0 * (sm * ca - cs) + 2.0 * (s_after - sm * w_after) + (2.0 / 3.0) * wgt * ds
                q_le += g_k * wgt
                g_tau = grad_dist * (trans_next * g_k - (totals[6] - q_le))
            else:
                dist += 2.0 * wgt * (sm * ca - cs) + wgt * wgt * ds / 3.0
        cs += wgt * sm
        cr += wgt * col0
        cg += wgt * col1
        cb += wgt * col2
        cd += wgt * tm
        ca += wgt
        count += 1
        if want_grad:
            ci = (cx * m + cy) * m + cz
            if wgt > wbuf[ci]:
                wbuf[ci] = wgt
            _sample_grad(
                gout, basis, nb_basis, grad_rgb, grad_depth, grad_acc, totals, cr, cg, cb, cd, trans_next, wgt,
                col0, col1, col2, tm, dt, raw, tau, g_tau,
            )
            _trilinear_scatter(gbuf, touched, n, nch, ix, iy, iz, fx, fy, fz, gout)
            if want_ray:
                gx, gy, gz = _trilinear_point_grad(grid, n, nch, ix, iy, iz, fx, fy, fz, gout)
                gx, gy, gz = _contract_vjp(px, py, pz, gx, gy, gz)
                rgrad[0] += gx
                rgrad[1] += gy
                rgrad[2] += gz
                rgrad[3] += tm * gx
                rgrad[4] += tm * gy
                rgrad[5] += tm * gz
                # the colour's direction: dL/d(basis b) = sum_k dL/d(logit_k) coef_kb, where
                # gout[1 + k B] = dL/d(logit_k) * basis[0] and basis[0] is the constant SH_C0
                for b in range(nb_basis):
                    acc_b = 0.0
                    for k in range(3):
                        acc_b += gout[1 + k * nb_basis] * feats[1 + k * nb_basis + b]
                    rgrad[6 + b] += acc_b / SH_C0
        trans = trans_next
        if trans < t_stop:
            break
    if want_ray:
        gx, gy, gz = _sh_basis_vjp(dx, dy, dz, nb_basis, rgrad[6:])
        rgrad[3] += gx
        rgrad[4] += gy
        rgrad[5] += gz
    return cr + trans * bg[0], cg + trans * bg[1], cb + trans * bg[2], cd, ca, trans, count, dist, cs


@nb.njit(cache=True, parallel=True)
def render_forward(
    origins, dirs, near, far, grid, n, nch, occ, shift, step, r_max, t_stop, max_samples, nb_basis, bg, nthreads,
    want_dist=False,
):
    """Render rays. Returns rgb [R,3] (background included), depth [R] (sum w t, ray distance),
    acc [R] (sum of weights = 1 - final transmittance), samples [R] (shaded samples), and the
    distortion [R] (0 unless ``want_dist``) and sum w s [R] the backward of the distortion loss
    needs (:func:`_march_ray`)."""
    nr = origins.shape[0]
    rgb = np.empty((nr, 3), np.float32)
    depth = np.empty(nr, np.float32)
    acc = np.empty(nr, np.float32)
    cnt = np.empty(nr, np.int32)
    dist = np.empty(nr, np.float32)
    ssum = np.empty(nr, np.float32)
    gd = 1.0 if want_dist else 0.0
    m = occ.shape[0]
    chunk = (nr + nthreads - 1) // nthreads
    dummy_f = np.zeros(1, np.float32)
    dummy_u = np.zeros(1, np.uint8)
    dummy_r = np.zeros(15, np.float64)
    for th in nb.prange(nthreads):
        feats = np.empty(nch, np.float64)
        basis = np.empty(9, np.float64)
        gout = np.empty(nch, np.float64)
        zero3 = np.zeros(3, np.float64)
        totals = np.zeros(8, np.float64)
        for r in range(th * chunk, min(nr, (th + 1) * chunk)):
            res = _march_ray(
                r, origins[r, 0], origins[r, 1], origins[r, 2], dirs[r, 0], dirs[r, 1], dirs[r, 2], near[r], far[r],
                grid, n, nch, occ, m, shift, step, r_max, t_stop, max_samples, nb_basis, bg, feats, basis,
                False, gout, dummy_f, dummy_u, zero3, 0.0, 0.0, totals, dummy_f, False, dummy_r, gd,
            )
            rgb[r, 0] = res[0]
            rgb[r, 1] = res[1]
            rgb[r, 2] = res[2]
            depth[r] = res[3]
            acc[r] = res[4]
            cnt[r] = res[6]
            dist[r] = res[7]
            ssum[r] = res[8]
    return rgb, depth, acc, cnt, dist, ssum


@nb.njit(cache=True, parallel=True)
def render_backward(
    origins, dirs, near, far, grid, n, nch, occ, shift, step, r_max, t_stop, max_samples, nb_basis, bg,
    rgb, depth, acc, grad_rgb, grad_depth, grad_acc, gbufs, touched, wmax, ray_grad, dist, ssum, grad_dist,
):
    """Scatter dL/dgrid for the rays into ``gbufs[thread]`` and flag ``touched[thread]`` voxels;
    ``wmax[thread]`` (one entry per occupancy cell) keeps the largest sample weight seen there;
    ``ray_grad`` [R, 6] (or [0, 6]: not wanted) gets each ray's dL/d(origin), dL/d(direction).

    ``rgb``, ``depth``, ``acc``, ``dist``, ``ssum``: the forward outputs (the last two with
    ``want_dist``); ``grad_*``: dL/d of those outputs (``grad_dist`` [R], or [0]: no distortion loss).
    """
    nr = origins.shape[0]
    nthreads = gbufs.shape[0]
    m = occ.shape[0]
    chunk = (nr + nthreads - 1) // nthreads
    for th in nb.prange(nthreads):
        feats = np.empty(nch, np.float64)
        basis = np.empty(9, np.float64)
        gout = np.empty(nch, np.float64)
        g3 = np.empty(3, np.float64)
        totals = np.empty(8, np.float64)
        gb = gbufs[th]
        tb = touched[th]
        wb = wmax[th]
        rg = np.zeros(15, np.float64)
        want_ray = ray_grad.shape[0] > 0
        want_dist = grad_dist.shape[0] > 0
        for r in range(th * chunk, min(nr, (th + 1) * chunk)):
            totals[0] = rgb[r, 0]
            totals[1] = rgb[r, 1]
            totals[2] = rgb[r, 2]
            totals[3] = depth[r]
            totals[4] = 1.0 - acc[r]
            gdr = 0.0
            if want_dist:
                gdr = grad_dist[r]
                totals[5] = ssum[r]
                totals[6] = 2.0 * dist[r]
                totals[7] = acc[r]
            g3[0] = grad_rgb[r, 0]
            g3[1] = grad_rgb[r, 1]
            g3[2] = grad_rgb[r, 2]
            _march_ray(
                r, origins[r, 0], origins[r, 1], origins[r, 2], dirs[r, 0], dirs[r, 1], dirs[r, 2], near[r], far[r],
                grid, n, nch, occ, m, shift, step, r_max, t_stop, max_samples, nb_basis, bg, feats, basis,
                True, gout, gb, tb, g3, grad_depth[r], grad_acc[r], totals, wb, want_ray, rg, gdr,
            )
            if want_ray:
                for k in range(6):
                    ray_grad[r, k] = rg[k]


@nb.njit(cache=True, parallel=True)
def adam_step(
    params, m1, m2, gbufs, touched, n_vox, nch, n, lr_density, lr_color, beta1, beta2, eps, step,
    tv_density, tv_color,
):
    """Lazy Adam over the voxels some ray touched; sums and clears the per-thread gradients.

    A smoothness (squared-difference) penalty on the touched voxels' 6 neighbours is added to the
    gradient with weights ``tv_density`` (channel 0) and ``tv_color`` (the others).
    Returns the number of voxels updated.
    """
    nthreads = gbufs.shape[0]
    bc1 = 1.0 - beta1**step
    bc2 = 1.0 - beta2**step
    updated = 0
    for v in nb.prange(n_vox):
        hit = False
        for th in range(nthreads):
            if touched[th, v]:
                hit = True
        if not hit:
            continue
        updated += 1
        ix = v // (n * n)
        iy = (v // n) % n
        iz = v % n
        base = v * nch
        for c in range(nch):
            g = 0.0
            for th in range(nthreads):
                g += gbufs[th, base + c]
                gbufs[th, base + c] = 0.0
            lam = tv_density if c == 0 else tv_color
            if lam > 0.0:
                p = params[base + c]
                lap = 0.0
                if ix > 0:
                    lap += p - params[base - n * n * nch + c]
                if ix < n - 1:
                    lap += p - params[base + n * n * nch + c]
                if iy > 0:
                    lap += p - params[base - n * nch + c]
                if iy < n - 1:
                    lap += p - params[base + n * nch + c]
                if iz > 0:
                    lap += p - params[base - nch + c]
                if iz < n - 1:
                    lap += p - params[base + nch + c]
                g += lam * lap
            mm = beta1 * m1[base + c] + (1.0 - beta1) * g
            vv = beta2 * m2[base + c] + (1.0 - beta2) * g * g
            m1[base + c] = mm
            m2[base + c] = vv
            lr = lr_density if c == 0 else lr_color
            params[base + c] -= lr * (mm / bc1) / (math.sqrt(vv / bc2) + eps)
        for th in range(nthreads):
            touched[th, v] = 0
    return updated


@nb.njit(cache=True, inline="always")
def _voxel_cells(i, m, nv):
    """The first and last of the ``m`` occupancy cells along an axis that voxel ``i`` of ``nv`` overlaps."""
    return (i * m) // nv, min(((i + 1) * m) // nv, m - 1)


@nb.njit(cache=True, parallel=True)
def occupancy_from_grid(grid, n, nch, shift, m, step, r_max, tau_min):
    """Occupancy bitfield [m, m, m] over contracted space: a cell is occupied when some voxel
    overlapping it may reach an optical depth ``tau_min`` over one march step (the step grows
    as r^2 outside the unit box, so far cells get a proportionally lower density threshold)."""
    occ = np.zeros((m, m, m), np.uint8)
    nv = n - 1
    for i in nb.prange(nv):
        for j in range(nv):
            for k in range(nv):
                smax = -1e30
                for corner in range(8):
                    a = i + (corner & 1)
                    b = j + ((corner >> 1) & 1)
                    c = k + ((corner >> 2) & 1)
                    raw = grid[((a * n + b) * n + c) * nch]
                    if raw > smax:
                        smax = raw
                sigma = _softplus(smax + shift)
                # outer edge of the voxel in contracted coordinates -> largest world radius
                rc = 0.0
                for q in range(2):
                    rc = max(rc, abs(-2.0 + 4.0 * (i + q) / nv))
                    rc = max(rc, abs(-2.0 + 4.0 * (j + q) / nv))
                    rc = max(rc, abs(-2.0 + 4.0 * (k + q) / nv))
                r = 1.0 if rc <= 1.0 else 1.0 / max(2.0 - rc, 1.0 / r_max)
                if sigma * step * max(1.0, r * r) < tau_min:
                    continue
                i0, i1 = _voxel_cells(i, m, nv)
                j0, j1 = _voxel_cells(j, m, nv)
                k0, k1 = _voxel_cells(k, m, nv)
                for a in range(i0, i1 + 1):
                    for b in range(j0, j1 + 1):
                        for c in range(k0, k1 + 1):
                            occ[a, b, c] = 1
    return occ


#: the raw density (shift included) :func:`floor_empty_density` sets: softplus(-12) = 6e-6, below
#: any occupancy threshold even at the contracted edge, yet with a gradient Adam can climb from
FLOOR_RAW = -12.0


@nb.njit(cache=True, inline="always")
def _voxel_empty(empty, i, j, k, m, nv):
    """Whether every occupancy cell voxel (i, j, k) overlaps is in ``empty``."""
    i0, i1 = _voxel_cells(i, m, nv)
    j0, j1 = _voxel_cells(j, m, nv)
    k0, k1 = _voxel_cells(k, m, nv)
    for x in range(i0, i1 + 1):
        for y in range(j0, j1 + 1):
            for z in range(k0, k1 + 1):
                if empty[x, y, z] == 0:
                    return False
    return True


@nb.njit(cache=True, parallel=True)
def floor_empty_density(grid, n, nch, empty, shift):
    """Set the raw density of every vertex whose voxels all lie in ``empty`` occupancy cells
    ([m, m, m], cells as :func:`occupancy_from_grid` maps voxels) to at most ``FLOOR_RAW - shift``."""
    m = empty.shape[0]
    nv = n - 1
    floor = FLOOR_RAW - shift
    for a in nb.prange(n):
        for b in range(n):
            for c in range(n):
                ok = True
                for corner in range(8):  # the up to 8 voxels the vertex is a corner of
                    i = a - (corner & 1)
                    j = b - ((corner >> 1) & 1)
                    k = c - ((corner >> 2) & 1)
                    if 0 <= i < nv and 0 <= j < nv and 0 <= k < nv and not _voxel_empty(empty, i, j, k, m, nv):
                        ok = False
                        break
                if ok:
                    base = ((a * n + b) * n + c) * nch
                    if grid[base] > floor:
                        grid[base] = floor
