"""Co-located arrays in the graph smoother: which streams form the array, the fused
virtual IMU, the joint gyro-trust-limit flags and the per-member report.

``array_mode="fused"`` calibrates the members onto the array mean, leaves out a
member far noisier than its peers (:data:`~footnav.estimators.graph.unit_noise.DROP_RATIO`)
and smooths one virtual IMU (:func:`~footnav.estimators.graph.unit_noise.fuse_units`);
``array_mode="units"`` keeps one chain per member, calibrated here once over the walk.
Either way co-located units clip together: a member whose scale factor keeps it just
under the trust limit still saw the same foot swing, and left tight it would overrule
the loosened members with the rotation the clipping lost. So the trust-limit masks of
the members are joined (:func:`joint_masks`: the OR of every member's mask, carried
into each member's axes by the mountings), and the stance pipeline's per-stream masks
then loosen the intervals as for one unit
(:func:`~footnav.estimators.graph.gyro_limit.loosen_flagged`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from footnav.data.model import Recording, Trajectory
from footnav.estimators.graph.unit_noise import DROP_RATIO, calibrate_units, fuse_units
from footnav.rotations import quat_to_matrix

#: a fused array's member takes part in the gyro-trust-limit decision when its gyro
#: weight is at least this fraction of the largest (a unit 5x noisier has 1/25)
LIMIT_MEMBER_WEIGHT = 0.2

#: an array's members are loosened together beyond the gyro trust limit
#: (:func:`joint_masks`; benchmarks/semireal_arrays.py --checks measures both)
ARRAY_JOINT_LIMIT = True


def colocated(recording: Recording) -> tuple[Recording, list[str]]:
    """Only the streams on the primary's body part form the array (two feet are not
    co-located units): the recording without the others, and their names."""
    prim = recording.primary
    keep = [s for s in recording.streams if s.placement == prim.placement]
    ignored = [s.name for s in recording.streams if s.placement != prim.placement]
    return (recording if len(keep) == len(recording.streams) else recording.with_streams(keep)), ignored


def ignored_note(ignored: list[str]) -> list[str]:
    """The note for streams :func:`colocated` left out."""
    if not ignored:
        return []
    return [f"streams {', '.join(ignored)} are on another body part than the primary "
            "(not co-located units of one array): left out"]


def fuse_array(streams, recording: Recording):
    """``array_mode="fused"``: the members (on the primary's time base) calibrated onto
    the array mean and fused into one virtual IMU. Returns ``(streams, recording,
    info)``: the virtual IMU as the only stream, the recording holding it (truth kept)
    and the fusion's record (members, calibration, weights, σ, the members as given
    that count, all members and which were kept) for :func:`fused_trust_mask` and
    :func:`unit_extras`; ``info`` is None when the walk is too short to calibrate
    (the primary alone is smoothed)."""
    members, cal = calibrate_units(streams)
    if cal is None:
        return streams[:1], recording.with_streams(streams[:1]), None
    virtual, weights, sigma = fuse_units(members, cal)
    # a member far noisier than its peers (either sensor) is left out, as in the
    # per-unit model (DROP_RATIO): at 1/k² weight it would still bring its own
    # large scale factor and clipping into the calibration and the fused peaks
    ratio = np.max(sigma / np.sort(sigma, axis=0)[(len(streams) - 1) // 2], axis=1)
    keep = ratio <= DROP_RATIO
    all_sigma = sigma
    if not keep.all() and keep.sum() >= 2:
        kept = [s for s, k in zip(streams, keep) if k]
        members, cal = calibrate_units(kept)
        virtual, weights, sigma = fuse_units(members, cal)
    elif not keep.all():
        members, cal, weights, sigma = None, None, None, None
        virtual = dataclasses.replace(streams[int(np.argmax(keep))], name="fused")
    info = {"members": members, "calibration": cal, "weights": weights, "sigma": sigma,
            "raw": [s for s, k in zip(streams, keep) if k], "all": list(streams), "kept": keep,
            "all_sigma": all_sigma}
    return [virtual], dataclasses.replace(recording.with_streams([virtual]), truth=recording.truth), info


def joint_masks(masks: list, rotations: list) -> list:
    """Per member, (N, 3) bool: a sample flagged on that sensor axis *in any member*
    (each member's axes carried into the others' frames by the mountings
    ``rotations``, sensor → body, to the nearest axis). ``masks``: the members' own
    trust masks (same time base); returned unchanged when any is None (no limit)."""
    if any(m is None for m in masks) or len(masks) < 2:
        return list(masks)
    out = []
    for Ru in rotations:
        acc = np.zeros_like(np.asarray(masks[0], bool))
        for Rv, m in zip(rotations, masks):
            M = np.abs(np.asarray(Ru).T @ np.asarray(Rv))  # v's sensor axes in u's sensor frame
            to = np.argmax(M, axis=0)  # v axis j → u axis to[j]
            for j in range(3):
                acc[:, to[j]] |= np.asarray(m, bool)[:, j]
        out.append(acc)
    return out


def fused_trust_mask(info: dict, trust_mask, own):
    """The virtual IMU's trust mask: the joint mask, in the first counting member's
    frame (the virtual IMU's), of the members that count in the fusion (gyro weight
    at least :data:`LIMIT_MEMBER_WEIGHT` of the largest: a unit weighted down for its
    noise, with its own large scale error, would loosen the others' swings); the fused
    rate of partly clipped members can stay below the limit. ``trust_mask(gyro)``:
    the stance pipeline's; ``own``: the virtual IMU's own mask, returned without the
    joint rule or a limit."""
    if not ARRAY_JOINT_LIMIT or own is None:
        return own
    raw = info["raw"]
    if info["weights"] is not None:
        wg = info["weights"][:, 0]
        raw = [s for s, w in zip(raw, wg) if w >= LIMIT_MEMBER_WEIGHT * wg.max()]
    return joint_masks([trust_mask(s.gyro) for s in raw], [quat_to_matrix(s.mounting) for s in raw])[0]


def units_trust_masks(streams, trust_mask) -> list:
    """``array_mode="units"``: each member's trust mask, joined across the members
    (:func:`joint_masks`) unless :data:`ARRAY_JOINT_LIMIT` is off."""
    masks = [trust_mask(s.gyro) for s in streams]
    if not ARRAY_JOINT_LIMIT:
        return masks
    return joint_masks(masks, [quat_to_matrix(s.mounting) for s in streams])


def unit_extras(traj: Trajectory, info: dict) -> Trajectory:
    """Per-member extras of a fused array: weight, noise scale, calibration and bias
    (the virtual IMU's bias minus the member's relative offset, with the virtual
    IMU's bias sigma, axes carried into the member's frame); a member left out gets
    weight 0 and its noise scale against all members."""
    members, cal, w = info["members"], info["calibration"], info["weights"]
    ex = dict(traj.extras)
    asig = info["all_sigma"]
    aref = np.sort(asig, axis=0)[(len(asig) - 1) // 2]
    for s, k, sg in zip(info["all"], info["kept"], asig):
        if not k:  # left out: no weight, its noise scale against all members
            ex[f"unit_weight/{s.name}"] = np.zeros(1)
            ex[f"noise_scale/{s.name}"] = np.array([sg[1] / aref[1], sg[0] / aref[0]])
    if members is None:
        return dataclasses.replace(traj, extras=ex)
    R0 = quat_to_matrix(members[0].mounting)
    sigma = info["sigma"]
    ref = np.sort(sigma, axis=0)[(len(members) - 1) // 2]
    for i, s in enumerate(members):
        Ri = quat_to_matrix(s.mounting)
        ex[f"unit_weight/{s.name}"] = np.array([0.5 * (w[i, 0] + w[i, 1])])
        ex[f"noise_scale/{s.name}"] = np.array([sigma[i, 1] / ref[1], sigma[i, 0] / ref[0]])
        ex[f"accel_calibration/{s.name}"] = cal.accel[i]
        ex[f"gyro_calibration/{s.name}"] = cal.gyro[i]
        for kind, off in (("accel", cal.accel_offset), ("gyro", cal.gyro_offset)):
            fb = traj.extras.get(f"{kind}_bias/fused")
            if fb is not None:
                ex[f"{kind}_bias/{s.name}"] = (fb @ R0.T - off[i]) @ Ri  # body, then the member's frame
                ex[f"bias_t/{s.name}"] = traj.extras["bias_t/fused"]
            sig = traj.extras.get(f"{kind}_bias_sigma/fused")
            if sig is not None:  # the array bias's; the relative offset is far better known
                ex[f"{kind}_bias_sigma/{s.name}"] = np.abs(sig @ R0.T @ Ri)
    return dataclasses.replace(traj, extras=ex)


__all__ = ["ARRAY_JOINT_LIMIT", "LIMIT_MEMBER_WEIGHT", "colocated", "fuse_array", "fused_trust_mask",
           "ignored_note", "joint_masks", "units_trust_masks", "unit_extras"]
