"""The NBO cost of equation 6, evaluated for a batch of control sequences.

For each candidate ``u (H, 2) = [(accel_m_s2, bank_rad)]`` the UAV is flown with the paper's
kinematics (``guidance.models.uav_step``); every target's nominal belief follows equation 3:
the mean is propagated without noise (``xi_{k+1} = F xi_k``, the same for all candidates, so
it is precomputed) and the covariance is predicted (``P- = F P F' + Q``) and updated with the
information of a nominal measurement when one is expected:

* ``paper`` mode:  ``P+ = P- - K S K'`` if the nominal position is in view, else ``P+ = P-``
  (equivalent to eq. 3's information form ``[P-^-1 + H' R^-1 H]^-1``);
* ``robust`` mode: ``P+ = P- - p_vis K S K'``, ``p_vis`` the probability that the target is
  in view under the nominal position marginal ``N(xi_pos, P-_pos)``, computed on fixed
  points mapped through the Cholesky factor of ``P-_pos``.

The observation at step ``k+1`` is taken at the pose reached at the end of step ``k``: its
position and heading, with the bank ``phi_k`` held over that step (the camera frame is taken
before the next command starts). With ``frames_per_step`` > 1 identical looks the update uses
``R / frames_per_step`` (n looks of the same information).

Cost: ``J = lambda1 sum_k sum_i Tr P+(k+1, i) + lambda2 B + gamma D Tr P(q)`` with
``B = (1/H) sum_k P(V_k, |phi_k|)`` the mean power over the horizon in W (the only place the
fuel term's unit is chosen), ``q`` the target with the largest terminal trace among those
whose nominal position is in view at no step (WTP term 0 when all are seen) and ``D`` the
distance from the terminal UAV position to the nearest wings-level position that sees the
target's terminal nominal position (the footprint rectangle, terminal heading, centred on the
target).

A track of lookahead mode's ring (``guidance.tracker.ring``) comes as several rows, one per
heavy component, with weights that sum to 1 and one owner: each row's trace counts by its
weight, and the ring's spread (its components' means about the mixture's) counts for a row
by its weight times the probability that the plan has not found it yet (the product of
``1 - p_vis`` of its looks); the WTP and the tail's aim take a ring's rows as one track.
An ordinary track is one row of weight 1 and no spread, and its arithmetic is what it was.

Lookahead mode's tail (``planner.tail_steps`` of ``planner.tail_step_s`` past the horizon,
flown by the lead-pursuit law ``pursuit_control``) adds its steps' traces and power, per
second as the horizon's; the WTP stays the horizon's (seen at some step of the horizon, D
from the horizon's end), so lookahead's cost is robust's plus the tail's. Judged at the
tail's end instead, the WTP let the tail's promise to fly to a target stand for going: with
two targets at 500 m the plans lingered, and 44 % of 50 runs ended with a target unseen for
100 s, against 26 % with the horizon's WTP (README, "Beyond the paper").
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from guidance.models.camera import in_fov_cs
from guidance.models.fuel import power_w
from guidance.models.kinematics import GRAVITY_M_S2, uav_step_cs
from guidance.models.measurement import measurement_cov

# indices into the packed scalar parameter vector ``prm`` of ``batch_cost``
I_STEP_S, I_MIN_V, I_MAX_V, I_ALT, I_TAN_W, I_TAN_H = 0, 1, 2, 3, 4, 5
I_RANGE_FRAC, I_ANGLE_SIG, I_REFF_B = 6, 7, 8
I_LAMBDA1, I_LAMBDA2, I_GAMMA, I_ROBUST, I_FRAMES, I_BANKED_RAD = 9, 10, 11, 12, 13, 14
I_TURN = 15                         # k of theta' = theta + k g dt tan(phi) / V (1: the paper)
# lookahead mode's tail (0 steps: none, paper and robust): steps, their length, and the base
# law that flies it (lead pursuit: capture radius, far distance, accel and bank limits)
I_TAIL_N, I_TAIL_DT, I_CAPTURE_M, I_FAR_M, I_MAX_ACCEL, I_MAX_BANK = 16, 17, 18, 19, 20, 21
I_TAN_MAX_BANK = 22
N_PRM = 23


def pvis_unit_points(n_rings: int, per_ring: int) -> np.ndarray:
    """Fixed quadrature points (n_rings * per_ring, 2) of the 2-D standard normal.

    Ring ``j`` sits at the Rayleigh quantile ``(j + 1/2) / n_rings`` (equal probability per
    ring), its points equally spaced in angle and each ring rotated by half a spacing from the
    last; every point carries the same weight. The outermost ring is stored first: if all of
    its points are in a convex footprint, so is every inner point (the octagon test).
    """
    pts = []
    for j in reversed(range(n_rings)):
        radius = math.sqrt(-2.0 * math.log(1.0 - (j + 0.5) / n_rings))
        offset = (j % 2) * math.pi / per_ring
        for m in range(per_ring):
            ang = offset + 2.0 * math.pi * m / per_ring
            pts.append((radius * math.cos(ang), radius * math.sin(ang)))
    return np.array(pts)


@njit(cache=True)
def pvis_gaussian(mean_n, mean_e, c_nn, c_ne, c_ee, uav_n, uav_e, alt_m, roll_rad, yaw_rad,
                  tan_w, tan_h, unit_pts, n_outer, reach_m):
    """Probability (fixed points) that a target ~ N(mean, C) is in the camera's view.

    ``unit_pts`` (m, 2) from ``pvis_unit_points``; ``n_outer`` points of its first ring bound
    the rest; ``reach_m`` bounds the horizontal distance of any visible ground point.
    """
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    c_lo, c_hi = cross_bounds(alt_m, cr, sr, tan_w)
    return pvis_gaussian_cs(mean_n, mean_e, c_nn, c_ne, c_ee, uav_n, uav_e, alt_m, cr, sr,
                            math.cos(yaw_rad), math.sin(yaw_rad), tan_w, tan_h, unit_pts,
                            n_outer, reach_m, c_lo, c_hi, outer_radius(unit_pts))


@njit(cache=True)
def outer_radius(unit_pts):
    """The radius of ``pvis_unit_points``' outermost ring (its first point's)."""
    return math.sqrt(unit_pts[0, 0] ** 2 + unit_pts[0, 1] ** 2)


@njit(cache=True)
def cross_bounds(alt_m, cr, sr, tan_w):
    """The footprint's cross-track bounds at roll (cosine, sine) cr, sr, pitch 0, in the
    heading frame: ``[h tan(-a_w - phi), h tan(a_w - phi)]``."""
    tr = sr / cr
    return (alt_m * (-tan_w - tr) / (1.0 - tan_w * tr),
            alt_m * (tan_w - tr) / (1.0 + tan_w * tr))


@njit(cache=True)
def pvis_gaussian_cs(mean_n, mean_e, c_nn, c_ne, c_ee, uav_n, uav_e, alt_m, cr, sr, cy, sy,
                     tan_w, tan_h, unit_pts, n_outer, reach_m, c_lo, c_hi, r_out):
    """``pvis_gaussian`` with the roll's and yaw's cosines and sines given, and what depends
    on them and the points alone: the footprint's ``cross_bounds`` and the points'
    ``outer_radius`` (the cost kernel takes them once per step, not once per target)."""
    l11 = math.sqrt(max(c_nn, 1e-12))                # C = L L', L lower triangular
    l21 = c_ne / l11
    l22 = math.sqrt(max(c_ee - l21 * l21, 1e-12))
    spread = r_out * math.sqrt(c_nn + c_ee)          # >= radius of the point cloud
    dn, de = mean_n - uav_n, mean_e - uav_e
    if math.sqrt(dn * dn + de * de) > reach_m + spread:
        return 0.0
    # Exact bounds of the footprint at this roll (pitch 0), in the heading frame: a trapezoid
    # cross in [c_lo, c_hi], |along| <= tan_h (h cos phi - cross sin phi).
    # A cloud of radius `spread` wholly inside (outside) it has p_vis 1 (0): skip the points.
    along = cy * dn + sy * de
    cross = -sy * dn + cy * de
    z_mid = alt_m * cr - sr * cross                       # camera depth of the mean
    z_pad = abs(sr) * spread
    a_abs = abs(along)
    if (cross < c_lo - spread or cross > c_hi + spread
            or a_abs - spread > tan_h * (z_mid + z_pad)):
        return 0.0
    if (cross - spread >= c_lo and cross + spread <= c_hi
            and a_abs + spread <= tan_h * (z_mid - z_pad)):
        return 1.0
    m = unit_pts.shape[0]
    hits = 0
    for j in range(m):
        pn = dn + l11 * unit_pts[j, 0]
        pe = de + l21 * unit_pts[j, 0] + l22 * unit_pts[j, 1]
        if in_fov_cs(pn, pe, alt_m, cr, sr, 1.0, 0.0, cy, sy, tan_w, tan_h):
            hits += 1
        if j == n_outer - 1 and hits == n_outer:
            return 1.0                               # outer ring all in view: all in view
    return hits / m


@njit(cache=True)
def visible_reach_m(alt_m, max_bank_rad, tan_w, tan_h):
    """Largest horizontal distance at which any ground point can be in view (any bank)."""
    cross = alt_m * math.tan(math.atan(tan_w) + max_bank_rad)
    slant = math.sqrt(alt_m * alt_m + cross * cross)
    return math.sqrt(cross * cross + (slant * tan_h) ** 2)


@njit(cache=True, nogil=True)
def batch_cost(controls, uav0, wind_ne, nominal_pos, cov0, weights, owner, spread, q_mat,
               q_tail, prm, fuel_v, fuel_level, fuel_banked, unit_pts, n_outer, reach_m, out_cost,
               traj_out, trace_out):
    """Cost (n,) of candidate control sequences ``controls (n, H, 2)``.

    uav0 (4,) = (north_m, east_m, speed_m_s, heading_rad) at plan time (the airspeed and the
    air heading); wind_ne (2,) the wind the UAV drifts in over the horizon (m/s, where the
    air blows towards; zeros: the paper's still air, an exact zero added);
    nominal_pos (H + 1 + tail, n_t, 2) nominal target positions at steps 0..H, then at the
    tail's steps; cov0 (n_t, 4, 4) track covariances at plan time; weights (n_t,) what each
    counts (1 for a track; a ring's components their weights, summing to 1 per track: the
    cost is then the expected trace over the mixture); owner (n_t,) the track of each row, a
    ring's rows one after the other; spread (H + 1 + tail, n_t) a ring's
    spread at each step (the trace of its components' means about the mixture's; 0 for a
    track), which counts for a component until it is found: ``w_k (1 - p_found_k) spread``,
    ``p_found_k`` from the expected detections along the plan; q_mat (4, 4) process noise
    over one step, q_tail (4, 4) over one tail step;
    prm (N_PRM,) packed scalars (``I_*``); fuel_* Table I arrays;
    traj_out (n_rec, H + 1, 4) and trace_out (n_rec, H, n_t) are filled for the first
    ``n_rec`` candidates (pass zero-length arrays for none).
    """
    n, horizon = controls.shape[0], controls.shape[1]
    n_t = cov0.shape[0]
    dt = prm[I_STEP_S]
    alt = prm[I_ALT]
    tan_w, tan_h = prm[I_TAN_W], prm[I_TAN_H]
    robust = prm[I_ROBUST] > 0.5
    frames = prm[I_FRAMES]
    lam1, lam2, gamma = prm[I_LAMBDA1], prm[I_LAMBDA2], prm[I_GAMMA]
    tail_n, tail_dt = int(prm[I_TAIL_N]), prm[I_TAIL_DT]
    n_rec = traj_out.shape[0]
    r_out = outer_radius(unit_pts)
    p = np.empty((n_t, 4, 4))
    pm = np.empty((4, 4))
    seen = np.empty(n_t, dtype=np.bool_)
    unfound = np.empty(n_t)                # a ring component's probability of no detection yet
    trace_h = np.empty(n_t)                # each row's trace and seen at the horizon's end
    seen_h = np.empty(n_t, dtype=np.bool_)
    for c in range(n):
        un, ue, uv, uh = uav0[0], uav0[1], uav0[2], uav0[3]
        ch, sh = math.cos(uh), math.sin(uh)  # the heading's, carried from look to next step
        if c < n_rec:
            traj_out[c, 0, 0], traj_out[c, 0, 1] = un, ue
            traj_out[c, 0, 2], traj_out[c, 0, 3] = uv, uh
        for t in range(n_t):
            seen[t] = False
            unfound[t] = 1.0
            for a in range(4):
                for b in range(4):
                    p[t, a, b] = cov0[t, a, b]
        trace_sum = 0.0                    # the horizon's weighted traces (and spreads)
        power_sum = 0.0
        tail_trace, tail_power = 0.0, 0.0  # lookahead's tail: the same, past the horizon
        wn, we, wh = un, ue, uh            # the UAV at the horizon's end, for the WTP
        for k in range(horizon + tail_n):
            if k < horizon:                # the candidate's controls
                step, q = dt, q_mat
                accel, bank = controls[c, k, 0], controls[c, k, 1]
                power_sum += power_w(uv, abs(bank), fuel_v, fuel_level, fuel_banked,
                                     prm[I_BANKED_RAD])
            else:                          # the tail: the base law flies on (cost-to-go)
                step, q = tail_dt, q_tail
                j = k - horizon
                q_idx = aim_row(p, weights, owner, unfound, spread[k])
                ia = horizon + min(j + 2, tail_n)
                accel, bank = pursuit_control(un, ue, uv, ch, sh, nominal_pos[ia, q_idx, 0],
                                              nominal_pos[ia, q_idx, 1], wind_ne[0],
                                              wind_ne[1], tail_dt, prm)
                tail_power += power_w(uv, abs(bank), fuel_v, fuel_level, fuel_banked,
                                      prm[I_BANKED_RAD])
            un, ue, uv, uh = uav_step_cs(un, ue, uv, uh, ch, sh, accel, bank, step,
                                         prm[I_MIN_V], prm[I_MAX_V], wind_ne[0], wind_ne[1],
                                         prm[I_TURN])
            if c < n_rec and k < horizon:
                traj_out[c, k + 1, 0], traj_out[c, k + 1, 1] = un, ue
                traj_out[c, k + 1, 2], traj_out[c, k + 1, 3] = uv, uh
            cb, sb = math.cos(bank), math.sin(bank)          # the camera's attitude at k + 1
            c_lo, c_hi = cross_bounds(alt, cb, sb, tan_w)
            ch, sh = math.cos(uh), math.sin(uh)
            for t in range(n_t):
                # the look at k + 1, written out here rather than called: a compiled call per
                # look (numba's inlining too) made the kernel 1.4-1.6 times slower
                # P- = F P F' + Q for F = [[I, dt I], [0, I]], blockwise
                for a in range(2):
                    for b in range(2):
                        pm[a, b] = (p[t, a, b] + step * (p[t, a, b + 2] + p[t, a + 2, b])
                                    + step * step * p[t, a + 2, b + 2])
                        pm[a, b + 2] = p[t, a, b + 2] + step * p[t, a + 2, b + 2]
                        pm[a + 2, b] = p[t, a + 2, b] + step * p[t, a + 2, b + 2]
                        pm[a + 2, b + 2] = p[t, a + 2, b + 2]
                for a in range(4):
                    for b in range(4):
                        pm[a, b] += q[a, b]
                mn, me = nominal_pos[k + 1, t, 0], nominal_pos[k + 1, t, 1]
                dn, de = mn - un, me - ue
                # seen: the WTP's, the horizon's only (and, in paper mode, the update's)
                vis = (k < horizon or not robust) and in_fov_cs(dn, de, alt, cb, sb, 1.0, 0.0,
                                                                ch, sh, tan_w, tan_h)
                if vis:
                    seen[t] = True
                if robust:                 # the expected detection, p_vis (paper: 0 or 1)
                    w = pvis_gaussian_cs(mn, me, pm[0, 0], pm[0, 1], pm[1, 1], un, ue, alt,
                                         cb, sb, ch, sh, tan_w, tan_h, unit_pts, n_outer,
                                         reach_m, c_lo, c_hi, r_out)
                else:
                    w = 1.0 if vis else 0.0
                if w > 0.0:
                    r_nn, r_ne, r_ee = measurement_cov(dn, de, prm[I_RANGE_FRAC],
                                                       prm[I_ANGLE_SIG], prm[I_REFF_B])
                    s_nn = pm[0, 0] + r_nn / frames            # S = H P- H' + R / frames
                    s_ne = pm[0, 1] + r_ne / frames
                    s_ee = pm[1, 1] + r_ee / frames
                    det = s_nn * s_ee - s_ne * s_ne
                    i_nn, i_ne, i_ee = s_ee / det, -s_ne / det, s_nn / det   # S^-1
                    # P+ = P- - w P- H' S^-1 H P-   (= P- - w K S K')
                    for a in range(4):
                        g0 = pm[a, 0] * i_nn + pm[a, 1] * i_ne
                        g1 = pm[a, 0] * i_ne + pm[a, 1] * i_ee
                        for b in range(4):
                            p[t, a, b] = pm[a, b] - w * (g0 * pm[0, b] + g1 * pm[1, b])
                else:
                    for a in range(4):
                        for b in range(4):
                            p[t, a, b] = pm[a, b]
                tr = p[t, 0, 0] + p[t, 1, 1] + p[t, 2, 2] + p[t, 3, 3]
                if k == horizon - 1:
                    trace_h[t], seen_h[t] = tr, seen[t]
                if k < horizon:
                    trace_sum += weights[t] * tr
                    if c < n_rec:
                        trace_out[c, k, t] = tr
                else:
                    tail_trace += weights[t] * tr
                if spread[k + 1, t] > 0.0:             # a ring's spread, until it is found
                    unfound[t] *= 1.0 - w
                    if k < horizon:
                        trace_sum += weights[t] * unfound[t] * spread[k + 1, t]
                    else:
                        tail_trace += weights[t] * unfound[t] * spread[k + 1, t]
            if k == horizon - 1:           # the WTP is the horizon's (a tail does not change it)
                wn, we, wh = un, ue, uh
        if tail_n > 0:
            # per second as the horizon's steps: traces every dt, the power over H dt
            trace_sum += tail_trace * (tail_dt / dt)
            power_sum += tail_power * (tail_dt / dt)
        # weighted trace penalty on the worst never-seen target, at the horizon's end (a
        # ring's rows are one: seen if any row is, its trace the mixture's, its D to the
        # nearest row)
        wtp = 0.0
        worst, worst_d = -1.0, 0.0
        ch, sh = math.cos(wh), math.sin(wh)
        t = 0
        while t < n_t:
            last = t
            while last + 1 < n_t and owner[last + 1] == owner[t]:
                last += 1
            any_seen, tr, dist = False, 0.0, np.inf
            for r in range(t, last + 1):
                any_seen = any_seen or seen_h[r]
                tr += weights[r] * trace_h[r]
                dist = min(dist, _mdo(nominal_pos[horizon, r, 0] - wn,
                                      nominal_pos[horizon, r, 1] - we, ch, sh, alt * tan_h,
                                      alt * tan_w))
            if last > t:
                tr += spread[horizon, t]
            if not any_seen and tr > worst:
                worst, worst_d = tr, dist
            t = last + 1
        if worst >= 0.0:
            wtp = gamma * worst_d * worst
        out_cost[c] = lam1 * trace_sum + lam2 * power_sum / horizon + wtp


@njit(cache=True)
def aim_row(p, weights, owner, unfound, spread):
    """The tail's aim: the most uncertain track (a ring's trace the mixture's: its rows'
    weighted traces and their unfound spread), and of a ring its row most worth finding."""
    n_t = p.shape[0]
    worst, q_idx = -1.0, 0
    t = 0
    while t < n_t:
        last = t
        while last + 1 < n_t and owner[last + 1] == owner[t]:
            last += 1
        total, best, row = 0.0, -1.0, t
        for r in range(t, last + 1):
            tr = weights[r] * (p[r, 0, 0] + p[r, 1, 1] + p[r, 2, 2] + p[r, 3, 3]
                               + unfound[r] * spread[r])
            total += tr
            if tr > best:
                best, row = tr, r
        if total > worst:
            worst, q_idx = total, row
        t = last + 1
    return q_idx


@njit(cache=True)
def _mdo(dn, de, ch, sh, half_along, half_cross):
    """D of the WTP: from the UAV to the nearest wings-level pose (its heading's cosine and
    sine ch, sh) that sees a ground point (dn, de) away, the footprint's half sides given."""
    along = abs(ch * dn + sh * de) - half_along
    cross = abs(-sh * dn + ch * de) - half_cross
    return math.sqrt(max(along, 0.0) ** 2 + max(cross, 0.0) ** 2)


@njit(cache=True)
def pursuit_control(un, ue, uv, ch, sh, aim_n, aim_e, wind_n, wind_e, dt, prm):
    """The lead-pursuit law of ``guidance.planner.baselines`` (the lookahead tail's base law):
    (accel, bank) that point the next step's ground track from the end of this step at the
    aim; wings level within the capture radius; the minimum speed, the maximum when the aim
    is farther than the far distance; the deadbeat bank, clipped. ``ch, sh`` are the
    heading's cosine and sine; the turn is the angle from the heading to the wanted air
    velocity (one arctangent, no wrap), and a bank past the limit takes no arctangent."""
    n1 = un + uv * dt * ch + wind_n * dt
    e1 = ue + uv * dt * sh + wind_e * dt
    gn, ge = aim_n - n1, aim_e - e1
    dist = math.sqrt(gn * gn + ge * ge)
    want = prm[I_MAX_V] if dist > prm[I_FAR_M] else prm[I_MIN_V]
    max_a = prm[I_MAX_ACCEL]
    accel = min(max_a, max(-max_a, (want - uv) / dt))
    if dist <= prm[I_CAPTURE_M]:
        return accel, 0.0
    gn, ge = gn / dist, ge / dist
    gu = -(gn * wind_n + ge * wind_e)                   # u = -w: the aim taken as still
    s = -gu + math.sqrt(max(0.0, gu * gu - (wind_n * wind_n + wind_e * wind_e) + uv * uv))
    an, ae = -wind_n + s * gn, -wind_e + s * ge         # the air velocity wanted
    turn = math.atan2(ch * ae - sh * an, ch * an + sh * ae)          # in [-pi, pi]
    tan_bank = uv * (turn / dt) / (prm[I_TURN] * GRAVITY_M_S2)
    if tan_bank >= prm[I_TAN_MAX_BANK]:
        return accel, prm[I_MAX_BANK]
    if tan_bank <= -prm[I_TAN_MAX_BANK]:
        return accel, -prm[I_MAX_BANK]
    return accel, math.atan(tan_bank)
